//! The config's defaults (SPEC 2), its parsing and validation, and the bounds that keep
//! every size, radius and output finite.

use super::*;

#[test]
fn defaults_are_spec_section_2() {
    let c = Config::default();
    assert_eq!((c.world_width, c.world_height), (33, 33));
    assert_eq!((c.diff_de, c.decay_de, c.leak_de, c.de_cap), (0.2, 0.02, 0.01, 25.0));
    assert_eq!((c.diff_hz, c.decay_hz, c.hz_source), (0.05, 0.01, 12.0));
    assert_eq!((c.s0, c.alpha, c.u_growth, c.u_max, c.beacon_bonus), (1.0, 0.3, 0.05, 10.0, 4.0));
    assert_eq!((c.kappa, c.crowd_penalty, c.tie_noise), (0.5, 0.15, 0.01));
    assert_eq!((c.separation_radius, c.sidestep_deg, c.wander_prob), (0.8, 30.0, 0.1));
    assert_eq!((c.service_rate, c.service_radius), (1.0, 2.0));
    assert_eq!((c.required_time_base, c.required_time_spread, c.miss_cutoff), (60, 60, 700));
    assert_eq!((c.num_carriers, c.p_new_de, c.max_active_des, c.initial_des), (25, 0.03, 30, 2));
    assert_eq!((c.hazard, c.initial_hazard_share, c.p_hazard_change, c.hazard_gap_share), (0.2, 0.6, 0.02, 0.05));
    assert_eq!((c.max_ticks, c.de_quota), (5000, 300));
    assert_eq!(c.diffusion, Diffusion::Moore8);
    assert_eq!(c.run_end, RunEnd::Report);
}

fn err_of(over: &str) -> String {
    let t: toml::Table = over.parse().unwrap();
    Config::from_table(t).unwrap_err().to_string()
}

#[test]
fn unknown_key_is_named() {
    let e = err_of("kapa = 1.0");
    assert!(e.contains("`kapa`") && e.contains("did you mean `kappa`?"), "{e}");
    assert!(!e.contains("world_width"), "lists every key instead of the nearest: {e}");
    let e = err_of("[reward]\nteem = true");
    assert!(e.contains("reward.teem") || e.contains("`teem`"), "{e}");
    assert!(e.contains("did you mean `reward.team`?"), "{e}");
}

#[test]
fn wrong_type_names_key() {
    let e = err_of("kappa = \"high\"");
    assert!(e.contains("kappa") && e.contains("a number") && !e.contains("f64"), "{e}");
}

#[test]
fn out_of_range_names_key_value_and_range() {
    let e = err_of("p_new_de = 1.5");
    assert!(e.contains("p_new_de") && e.contains("1.5") && e.contains("[0, 1]"), "{e}");
    assert!(err_of("world_width = 2").contains("world_width"));
    assert!(err_of("service_radius = -1.0").contains("service_radius"));
    assert!(err_of("num_carriers = 5000").contains("num_carriers"));
    assert!(err_of("[reward]\nteam = 3").contains("reward.team"));
    assert!(err_of("required_time_base = 4294967295").contains("required_time_spread"));
}

#[test]
fn overrides_parse_values_and_dotted_keys() {
    let (k, v) = parse_override("kappa=1.2").unwrap();
    assert_eq!((k.as_str(), v.as_float()), ("kappa", Some(1.2)));
    let (_, v) = parse_override("diffusion=vonneumann4").unwrap();
    assert_eq!(v.as_str(), Some("vonneumann4"));
    let t = overrides_table([parse_override("reward.team=true").unwrap()]).unwrap();
    let c = Config::from_table(t).unwrap();
    assert!(c.reward.team);
    // Tables given twice merge; later values win.
    let items = ["reward.team=true", "reward={work=2.0}", "kappa=1", "kappa=2"].map(|o| parse_override(o).unwrap());
    let c = Config::from_table(overrides_table(items).unwrap()).unwrap();
    assert!(c.reward.team && c.reward.work == 2.0 && c.kappa == 2.0);
    // A key set to a value and given keys of its own, in either order (found by fuzzing
    // the binding: it was a panic, which aborts the Python caller).
    for pair in [["reward=5", "reward.team=true"], ["reward.team=true", "reward=5"]] {
        let e = overrides_table(pair.map(|o| parse_override(o).unwrap())).unwrap_err().to_string();
        assert!(e.contains("`reward` is given both a value and keys of its own"), "{e}");
    }
    assert!(parse_override("kappa").is_err());
}

#[test]
fn toml_round_trip() {
    let c = Config::default();
    let t: toml::Table = c.to_toml().parse().unwrap();
    assert_eq!(Config::from_table(t).unwrap(), c);
}

#[test]
fn sizes_and_radii_are_bounded_by_the_world() {
    let e = err_of("service_radius = 3e9");
    assert!(e.contains("service_radius") && e.contains("diagonal") && e.contains("3e9"), "{e}");
    assert!(err_of("separation_radius = 1e300").contains("1e300"));
    assert!(err_of("max_active_des = 4294967295").contains("number of patches"));
    assert!(err_of("initial_des = 1000\nmax_active_des = 1000").contains("initial_des"));
    // The world's diagonal itself is allowed and must not break the spatial lookup.
    let c = Config::from_table("service_radius = 46.0\nseparation_radius = 46.0".parse().unwrap()).unwrap();
    let mut sim = crate::Simulation::new(c, 1, false).unwrap();
    for _ in 0..20 {
        sim.step();
    }
}

#[test]
fn outputs_that_cannot_be_finite_float32_are_refused() {
    assert!(err_of("[reward]\nwork = 1e39").contains("reward.work"));
    assert!(err_of("[observation]\nfield_noise = 1e300").contains("observation.field_noise"));
    // `[sensing]` noise reaches the observations too (found by fuzzing: it was unbounded).
    assert!(err_of("[sensing]\nnoise = 1e200").contains("key `sensing.noise`"));
    assert!(err_of("hz_source = 1e300").contains("hz_source"));
    assert!(err_of("s0 = 1e37").contains("phi_de"));
    // The key named is the one that makes the bound too large, not always s0 or the weight.
    for (text, named) in [
        ("alpha = 1e308", "key `alpha` = 1e308 (times u_max = 10): too large; phi_de"),
        ("beacon_bonus = 1e300", "key `beacon_bonus` = 1e300: too large; phi_de"),
        ("service_rate = 1e308", "key `reward.work` = 0.1 with service_rate = 1e308: too large; rewards"),
        ("sidestep_deg = 1e308", "key `sidestep_deg` = 1e308: expected degrees in [0, 180]"),
    ] {
        let e = err_of(text);
        assert!(e.contains(named), "{text}: {e}");
    }
    // Placed beacons too strong are named, not the source they add to.
    let e = err_of("[beacons]\nplaced = [{ x = 0, y = 0, strength = 1e308 }]");
    assert!(e.contains("key `beacons.placed`") && e.contains("float32") && !e.contains("s0"), "{e}");
    let e = err_of("s0 = 0.0\nalpha = 0.0\nbeacon_bonus = 0.0\n[observation]\nscale = \"normalized\"");
    assert!(e.contains("observation.scale") && e.contains("divided"), "{e}");
    // The paper's defaults are far inside every bound.
    let c = Config::default();
    assert!(c.phi_de_bound() < 1e5 && c.validate().is_ok());
}

/// A bad value is blamed where it is: the file is named when the file holds it, and not
/// when the file holds by itself and an override (`--set`) brings it.
#[test]
fn a_bad_value_names_the_file_only_when_the_file_holds_it() {
    let dir = tempfile::tempdir().unwrap();
    let (good, bad) = (dir.path().join("good.toml"), dir.path().join("bad.toml"));
    std::fs::write(&good, "kappa = 1.2\n").unwrap();
    std::fs::write(&bad, "max_ticks = -3\n").unwrap();
    let over = |text: &str| -> toml::Table { text.parse().unwrap() };
    let e = Config::load(Some(&good), over("max_ticks = -1")).unwrap_err().to_string();
    assert!(e.starts_with("config error: key `max_ticks`") && e.contains("-1"), "{e}");
    for o in ["", "kappa = 1.0"] {
        let e = Config::load(Some(&bad), over(o)).unwrap_err().to_string();
        assert!(e.contains(&format!("{}: key `max_ticks`", bad.display())) && e.contains("-3"), "{e}");
    }
}

/// A number or boolean where a choice of words belongs is answered with the words.
#[test]
fn a_choice_given_a_number_names_the_words() {
    for (text, key, words) in [
        ("diffusion = 3", "diffusion", "`moore8` or `vonneumann4`"),
        ("run_end = true", "run_end", "`report` or `mark_missed`"),
        ("[env]\nturns = 1.5", "env.turns", "`simultaneous` or `sequential`"),
        ("[observation]\nscale = 3", "observation.scale", "`raw` or `normalized`"),
    ] {
        let e = err_of(text);
        assert!(e.contains(&format!("key `{key}`")) && e.contains(words) && !e.contains("unit variant"), "{e}");
    }
}

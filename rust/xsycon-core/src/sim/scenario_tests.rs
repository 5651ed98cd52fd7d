//! The scenario rules (docs/scenarios.md) on tiny hand-made worlds with known answers,
//! and the check that each table, set to do nothing, leaves SPEC's run unchanged.

use super::*;
use crate::torus::Torus;

fn config(extra: &str) -> Config {
    Config::from_table(extra.parse().unwrap()).unwrap_or_else(|e| panic!("{e}\n{extra}"))
}

/// A world with no hazards, demands or arrivals, plus `extra` (TOML).
fn quiet(carriers: u32, extra: &str) -> Simulation {
    let mut table: toml::Table = format!(
        "num_carriers = {carriers}\nhazard = 0.0\ninitial_des = 0\np_new_de = 0.0\np_hazard_change = 0.0\ntie_noise = 0.0\n"
    )
    .parse()
    .unwrap();
    crate::config::merge_tables(&mut table, extra.parse().unwrap());
    Simulation::new(Config::from_table(table).unwrap_or_else(|e| panic!("{e}")), 7, false).unwrap()
}

fn run_summary(cfg: Config, seed: u64) -> (Summary, Vec<(f64, f64)>) {
    let mut sim = Simulation::new(cfg, seed, false).unwrap();
    let s = sim.run();
    (s, sim.carriers().iter().map(|c| (c.x, c.y)).collect())
}

#[test]
fn neutral_tables_leave_the_spec_run_unchanged() {
    // Each table present but set to do nothing: the same run, bit for bit, so the rule's
    // code path and its own random stream do not disturb SPEC's dynamics.
    let base = "num_carriers = 25\nhazard = 0.15\nkappa = 1.2\nmax_ticks = 1500\n";
    let free_rows: String = (0..33).map(|_| format!("\"{}\",", ".".repeat(33))).collect();
    let neutral = [
        "[wind]\nspeed = 0.0\ngust_speed = 0.0".to_string(),
        format!("[map]\nrows = [{free_rows}]"),
        "[beacons]\nperiod = 1\nfire_prob = 1.0".to_string(),
        "[failures]\np_fail = 0.0\np_repair = 0.0".to_string(),
        "[sensing]\nnoise = 0.0\ndropout = 0.0\nocclusion_hz = 0.0".to_string(),
    ];
    for seed in [1, 2] {
        let (spec, spec_pos) = run_summary(config(base), seed);
        for table in &neutral {
            let (s, pos) = run_summary(config(&format!("{base}{table}")), seed);
            assert_eq!(s, spec, "{table}");
            assert_eq!(pos, spec_pos, "{table}");
        }
    }
}

#[test]
fn advection_moves_a_blob_by_speed_times_ticks() {
    // No diffusion or decay: a unit of phi_de at x = 0 is carried east at 0.25 cells per
    // tick; after 40 ticks its centre of mass is at x = 10 and its mass is unchanged.
    let sim = quiet(1, "world_width = 81\nworld_height = 5\ndiff_de = 0.0\ndecay_de = 0.0\nleak_de = 0.0\ndiff_hz = 0.0\n[wind]\nspeed = 0.25\ndirection = 90.0");
    let t = Torus::new(81, 5);
    let mut f = crate::fields::Fields::new(t.num_patches());
    f.de[t.index(0, 0)] = 1.0;
    for tick in 0..40 {
        f.update(sim.config(), &t, tick, None, &vec![false; t.num_patches()], &[], |_| {}, false);
    }
    let mass: f64 = f.de.iter().sum();
    let centre: f64 = (0..t.num_patches()).map(|p| t.coords(p).0 as f64 * f.de[p]).sum::<f64>() / mass;
    assert!((mass - 1.0).abs() < 1e-12, "mass {mass}");
    assert!((centre - 10.0).abs() < 1e-9, "centre {centre}");
    assert!(f.de.iter().all(|&v| v >= 0.0));
    // Upwind diffuses numerically: the spread is the binomial's, sd = sqrt(n u (1 - u)).
    let var: f64 = (0..t.num_patches()).map(|p| (t.coords(p).0 as f64 - centre).powi(2) * f.de[p]).sum::<f64>();
    assert!((var - 40.0 * 0.25 * 0.75).abs() < 1e-9, "variance {var}");
}

#[test]
fn unstable_wind_is_refused_naming_the_key() {
    let e = Config::from_table("[wind]\nspeed = 0.9\ndirection = 0.0".parse().unwrap()).unwrap_err().to_string();
    assert!(e.contains("wind.speed") && e.contains("<= 1"), "{e}");
    // A diagonal wind moves sqrt(2) times more out of a patch than an axial one.
    assert!(Config::from_table("[wind]\nspeed = 0.6\ndirection = 45.0".parse().unwrap()).is_err());
    assert!(Config::from_table("[wind]\nspeed = 0.6\ndirection = 90.0".parse().unwrap()).is_ok());
}

/// The time-dependent rules' values whose products with the tick overflowed (a wind
/// turning NaN, so NaN fields; an infinite intensity, so every demand on the last patch)
/// are refused by name, in readable numbers, and the largest allowed still runs finite.
#[test]
fn winds_and_hotspots_that_would_overflow_are_refused() {
    let refused = |text: &str, words: &[&str]| {
        let e = Config::from_table(text.parse().unwrap()).unwrap_err().to_string();
        for w in words {
            assert!(e.contains(w), "{text}: {e}");
        }
    };
    refused("[wind]\nturn_rate = 1e308", &["wind.turn_rate` = 1e308", "2^32 ticks"]);
    let bump = |b: &str| format!("[hotspots]\nbackground = 0.02\nbumps = [{{ {b} }}]");
    refused(&bump("x = 0.0, y = 0.0, sigma = 3.0, vx = 1e300"), &["bumps[0].vx` = 1e300", "2^32 ticks"]);
    refused(&bump("x = 1e308, y = 0.0, sigma = 3.0, vy = 0.0, vx = 1e299"), &["bumps[0].vx"]);
    refused(&bump("x = 0.0, y = 0.0, sigma = 1e-200"), &["bumps[0].sigma` = 1e-200", "square"]);
    refused(&bump("x = 0.0, y = 0.0, sigma = 1e200"), &["bumps[0].sigma` = 1e200"]);
    refused(&bump("x = 0.0, y = 0.0, sigma = 3.0, weight = 1e306"), &["`hotspots`", "1089 patches"]);
    // At the edge of what is allowed the run stays finite.
    let mut sim = quiet(1, "max_ticks = 60\n[wind]\nspeed = 0.1\nturn_rate = 4e298");
    sim.run();
    assert!(sim.phi_de().iter().chain(sim.phi_hz()).all(|v| v.is_finite()));
    let mut sim =
        quiet(1, &format!("max_ticks = 60\np_new_de = 1.0\n{}", bump("x = 0.0, y = 0.0, sigma = 3.0, vx = 1e280")));
    assert!(sim.run().field_mean.is_finite());
}

/// Rows of a `w` x `h` map with wall columns at the given text columns.
fn wall_columns(w: usize, h: usize, cols: &[usize]) -> String {
    let row: String = (0..w).map(|c| if cols.contains(&c) { '#' } else { '.' }).collect();
    (0..h).map(|_| format!("\"{row}\",")).collect()
}

#[test]
fn nothing_crosses_a_wall() {
    // Two wall columns cut the torus into two rooms. Mass put in one room, diffused and
    // blown for 300 ticks, stays there: conserved, none in the walls or the other room.
    let rows = wall_columns(11, 7, &[0, 5]);
    for diffusion in ["moore8", "vonneumann4"] {
        let sim = quiet(
            1,
            &format!(
                "world_width = 11\nworld_height = 7\ndiff_de = 0.3\ndecay_de = 0.0\nleak_de = 0.0\ndiffusion = \"{diffusion}\"\n[wind]\nspeed = 0.3\ndirection = 60.0\n[map]\nrows = [{rows}]"
            ),
        );
        let t = sim.torus().clone();
        let map = crate::map::Map::of(sim.config(), &t).unwrap().unwrap();
        let mut f = crate::fields::Fields::new(t.num_patches());
        let start = t.index(t.min_pxcor + 2, 0); // text column 2: the room of columns 1-4
        f.de[start] = 10.0;
        for tick in 0..300 {
            f.update(sim.config(), &t, tick, Some(&map), &vec![false; t.num_patches()], &[], |_| {}, false);
        }
        let room = |p: usize| (1..=4).contains(&((p % t.width) as i32));
        let inside: f64 = (0..t.num_patches()).filter(|&p| room(p)).map(|p| f.de[p]).sum();
        let outside: f64 = (0..t.num_patches()).filter(|&p| !room(p)).map(|p| f.de[p]).sum();
        assert!((inside - 10.0).abs() < 1e-9, "{diffusion}: {inside}");
        assert_eq!(outside, 0.0, "{diffusion}");
        // And it reached every cell of the room (piled up against the downwind wall).
        assert!((0..t.num_patches()).filter(|&p| room(p)).all(|p| f.de[p] > 0.0), "{diffusion}");
        let east: f64 = (0..t.num_patches()).filter(|&p| p % t.width == 4).map(|p| f.de[p]).sum();
        let west: f64 = (0..t.num_patches()).filter(|&p| p % t.width == 1).map(|p| f.de[p]).sum();
        assert!(east > west, "{diffusion}: the wind piles the field downwind ({east} vs {west})");
    }
}

/// The turns read where they may move from the spatial index's copy of the obstructed
/// layer (fleet::PatchSlot): after the setup and every tick, with hazard events each tick
/// and with and without walls, it is the layer, and beside it the counts of carriers.
#[test]
fn the_index_copy_of_the_obstructed_layer_follows_every_hazard_event() {
    let rows = wall_columns(15, 15, &[3, 4, 10]);
    for map in [String::new(), format!("[map]\nrows = [{rows}]")] {
        let cfg = config(&format!(
            "world_width = 15\nworld_height = 15\nnum_carriers = 20\nhazard = 0.3\np_hazard_change = 1.0\n{map}"
        ));
        let mut sim = Simulation::new(cfg, 5, false).unwrap();
        let mut flips = 0;
        let mut before = sim.obstructed().to_vec();
        for tick in 0..300 {
            let (obstructed, patches) = (sim.obstructed(), &sim.fleet.patches);
            for p in 0..obstructed.len() {
                assert_eq!(patches[p].is_obstructed(), obstructed[p], "patch {p} at tick {tick} ({map:?})");
                let on = (0..sim.carriers().len()).filter(|&i| sim.carrier_patch(i) == p).count();
                assert_eq!(patches[p].count() as usize, on, "patch {p} at tick {tick}");
            }
            flips += obstructed.iter().zip(&before).filter(|(a, b)| a != b).count();
            before = obstructed.to_vec();
            sim.step();
        }
        assert!(flips > 100, "the hazard events flipped {flips} patches ({map:?})");
    }
}

#[test]
fn carriers_never_enter_walls_and_demands_never_arrive_on_them() {
    let rows = wall_columns(15, 15, &[3, 4, 10]);
    let cfg = config(&format!(
        "world_width = 15\nworld_height = 15\nnum_carriers = 8\nhazard = 0.15\np_new_de = 0.2\nmax_active_des = 10\n[map]\nrows = [{rows}]"
    ));
    let mut sim = Simulation::new(cfg, 3, true).unwrap();
    let walls = sim.walls().unwrap().to_vec();
    for _ in 0..2000 {
        sim.step();
        for i in 0..sim.carriers().len() {
            assert!(!walls[sim.carrier_patch(i)], "carrier {i} on a wall at tick {}", sim.ticks());
        }
        assert!(sim.demands().iter().all(|d| !walls[d.patch as usize]));
        assert!(!(0..walls.len()).any(|p| walls[p] && sim.blocked()[p]), "a hazard on a wall");
        assert!((0..walls.len()).all(|p| !walls[p] || (sim.phi_de()[p] == 0.0 && sim.phi_hz()[p] == 0.0)));
    }
    assert!(sim.summary().served > 0);
}

#[test]
fn bounded_world_has_no_wrap_around() {
    let mut sim = quiet(1, "[map]\nbounded = true");
    // A carrier at the west edge heading west stays inside: the border is wall.
    sim.place_for_test(0, -15.0, 0.0, 270.0);
    for _ in 0..5 {
        sim.action_turn_for_test(0, Action::West);
    }
    assert_eq!(sim.carriers()[0].x, -15.0);
    let walls = sim.walls().unwrap();
    let t = sim.torus();
    assert!(walls[t.index(-16, 0)] && walls[t.index(16, 5)] && walls[t.index(3, 16)] && !walls[t.index(15, 15)]);
    // A service radius that would reach across the wrap is refused.
    let e = Config::from_table("service_radius = 3.0\n[map]\nbounded = true".parse().unwrap()).unwrap_err();
    assert!(e.to_string().contains("service_radius"), "{e}");
}

#[test]
fn a_placed_beacon_is_a_source_only_in_its_window() {
    let mut sim = quiet(1, "[beacons]\nplaced = [{ x = 4, y = 4, strength = 5.0, start = 10, end = 20 }]");
    let p = sim.torus().index(4, 4);
    sim.place_for_test(0, -10.0, -10.0, 0.0);
    let mut seen = Vec::new();
    for _ in 0..30 {
        sim.begin_tick(); // the field update of tick `ticks`
        seen.push(sim.phi_de()[p]);
        sim.move_with_actions(&[Action::Stay]).unwrap();
        sim.finish_tick();
    }
    assert!(seen[..10].iter().all(|&v| v == 0.0), "{seen:?}");
    // The first tick of the window writes 5, and diffusion keeps (1 - diff_de) of it.
    assert!((seen[10] - 5.0 * 0.8).abs() < 1e-12, "{}", seen[10]);
    assert!(seen[10..20].iter().all(|&v| v > 3.9));
    assert!(seen[20..].windows(2).all(|w| w[1] < w[0]), "decays after the window: {:?}", &seen[20..]);
}

#[test]
fn intermittent_beacons_fire_at_the_given_rate() {
    // One beaconing demand, no decay: the source's bonus part is written on 1 tick in 4,
    // then with chance 0.5, so about 1 tick in 8 over 4000 ticks (sd of the count 21).
    let mut sim = quiet(
        1,
        "beacon_bonus = 1.0\ns0 = 0.0\nalpha = 0.0\ndiff_de = 0.0\ndecay_de = 0.0\nleak_de = 0.0\nde_cap = 0.0\nmax_ticks = 100000\nmiss_cutoff = 100000\n[beacons]\nperiod = 4\nfire_prob = 0.5",
    );
    let patch = sim.torus().index(0, 0);
    let k = sim.demands.push(&sim.torus, patch, 1_000_000, 0, &mut sim.metrics);
    sim.demands.active[k].beacon = true;
    sim.place_for_test(0, -12.0, -12.0, 0.0);
    let mut fired = 0;
    let mut off_period = 0;
    for _ in 0..4000 {
        let before = sim.phi_de()[patch];
        let t = sim.ticks();
        sim.begin_tick();
        let wrote = sim.phi_de()[patch] - before;
        if wrote > 0.0 {
            fired += 1;
            off_period += !t.is_multiple_of(4) as u32;
        }
        sim.move_with_actions(&[Action::Stay]).unwrap();
        sim.finish_tick();
    }
    assert_eq!(off_period, 0);
    assert!((fired as i64 - 500).abs() < 110, "{fired}");
}

#[test]
fn a_failed_carrier_never_moves_senses_or_serves() {
    let mut sim = quiet(3, "[failures]\np_fail = 1.0\np_repair = 0.0");
    let d = sim.torus().index(0, 0);
    sim.demands.push(&sim.torus, d, 50, 0, &mut sim.metrics);
    sim.place_for_test(0, 0.0, 0.0, 0.0);
    sim.place_for_test(1, 1.0, 1.0, 0.0);
    sim.place_for_test(2, -1.0, 1.0, 0.0);
    let before: Vec<(f64, f64)> = sim.carriers().iter().map(|c| (c.x, c.y)).collect();
    for _ in 0..100 {
        sim.step();
    }
    let after: Vec<(f64, f64)> = sim.carriers().iter().map(|c| (c.x, c.y)).collect();
    assert_eq!(before, after);
    assert_eq!(sim.summary().served, 0);
    assert_eq!(sim.demands()[0].t_first, -1, "no contact by a failed carrier");
    assert_eq!(sim.coverage().iter().sum::<u64>(), 0, "a failed carrier does not sense its patch");
    assert_eq!(sim.scenario_metrics()[0], ("carrier_ticks_lost", 300.0));
}

#[test]
fn failures_reach_the_stationary_share_and_slow_carriers_move_every_other_tick() {
    let mut sim = quiet(
        40,
        "p_new_de = 0.0\n[failures]\np_fail = 0.01\np_repair = 0.04\nspeed_classes = [{ share = 0.5, period = 2 }]",
    );
    for _ in 0..3000 {
        sim.step();
    }
    // Two-state chain: stationary failed share 0.01 / 0.05 = 0.2; averaged over 40 carriers
    // and 3000 ticks (correlation time 20 ticks), the sd of the share is about 0.01.
    let share = sim.scenario_metrics()[0].1 / (40.0 * 3000.0);
    assert!((share - 0.2).abs() < 0.05, "{share}");
    let energy: Vec<u64> = sim.carriers().iter().map(|c| c.energy).collect();
    assert!(energy[..20].iter().all(|&e| e <= 1501), "slow carriers: {:?}", &energy[..20]);
    assert!(energy[20..].iter().any(|&e| e > 1600), "fast carriers: {:?}", &energy[20..]);
}

#[test]
fn a_drained_carrier_goes_to_the_station_and_charges_to_full() {
    let mut sim = quiet(
        1,
        "[battery]\ncapacity = 100.0\nmove_cost = 1.0\ncharge_rate = 10.0\nreturn_below = 0.5\nstations = [[6, 0]]",
    );
    sim.place_for_test(0, -6.0, 0.0, 90.0);
    sim.fleet.battery.as_mut().unwrap().charge[0] = 40.0; // below half: returns at once
    let station = sim.torus().index(6, 0);
    let (mut arrived, mut full) = (None, None);
    for t in 0..40 {
        sim.step();
        if arrived.is_none() && sim.carrier_patch(0) == station {
            arrived = Some(t);
        }
        if full.is_none() && sim.carrier_charge(0) == 1.0 {
            full = Some(t);
            let m: std::collections::HashMap<_, _> = sim.scenario_metrics().into_iter().collect();
            assert_eq!(m["charge_used"], 12.0);
            assert_eq!(m["recharges"], 1.0);
        }
    }
    // 12 patches away: 12 unit moves (charge 40 -> 28) in ticks 0-11, then charging
    // 10 per tick from tick 12: 38, 48, ..., 98, 100 at tick 19.
    assert_eq!(arrived, Some(11));
    assert_eq!(full, Some(19));
    // Out of charge, a carrier is stranded: it stays and does not serve.
    let mut sim = quiet(1, "[battery]\nstations = [[6, 0]]");
    sim.fleet.battery.as_mut().unwrap().charge[0] = 0.0;
    let pos = (sim.carriers()[0].x, sim.carriers()[0].y);
    for _ in 0..10 {
        sim.step();
    }
    assert_eq!(pos, (sim.carriers()[0].x, sim.carriers()[0].y));
    assert!(!sim.fleet.can_serve(0));
}

#[test]
fn a_station_on_a_wall_or_outside_the_map_is_refused() {
    let rows = wall_columns(33, 33, &[16]);
    let e = Config::from_table(format!("[map]\nrows = [{rows}]\n[battery]\nstations = [[0, 0]]").parse().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("battery.stations[0]") && e.contains("wall"), "{e}");
    let e = Config::from_table("[battery]\nstations = [[40, 0]]".parse().unwrap()).unwrap_err().to_string();
    assert!(e.contains("outside the map"), "{e}");
    let e = Config::from_table("[beacons]\nplaced = [{ x = 0, y = 99, strength = 1.0 }]".parse().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("beacons.placed[0]") && e.contains("outside"), "{e}");
    let all_walls: String = (0..33).map(|_| format!("\"{}\",", "#".repeat(33))).collect();
    let e = Config::from_table(format!("[map]\nrows = [{all_walls}]").parse().unwrap()).unwrap_err().to_string();
    assert!(e.contains("no free cell"), "{e}");
    let e = Config::from_table("[map]\nrows = [\"..x\"]".parse().unwrap()).unwrap_err().to_string();
    assert!(e.contains("33 x 33"), "{e}");
}

#[test]
fn hotspot_arrivals_follow_the_intensity() {
    // No background, one narrow bump at (8, -8): every arrival lands near it; the
    // chance of one landing 6 or more away is below exp(-18) per arrival.
    let mut sim = quiet(
        1,
        "p_new_de = 1.0\nmax_active_des = 30\nmiss_cutoff = 5\n[hotspots]\nbackground = 0.0\nbumps = [{ x = 8.0, y = -8.0, sigma = 1.0 }]",
    );
    sim.place_for_test(0, -12.0, 12.0, 0.0);
    let mut seen = 0;
    for _ in 0..500 {
        sim.step();
        for d in sim.demands() {
            let r = sim.torus().distance(d.pxcor as f64, d.pycor as f64, 8.0, -8.0);
            assert!(r < 6.0, "arrival at ({}, {})", d.pxcor, d.pycor);
            seen += 1;
        }
    }
    assert!(seen > 1000);
}

#[test]
fn a_beacon_placed_at_run_time_keeps_phi_de_within_float32() {
    // Found by fuzzing (fuzz/config_run): a strength of f64::MAX was finite, so it was
    // taken, and phi_de reached inf, which float32 observations turn into inf and NaN.
    let mut sim = quiet(1, "");
    let err = sim.set_placed_beacon(0, 0, f64::MAX).unwrap_err().to_string();
    assert!(err.contains("beacon at (0, 0)") && err.contains("float32"), "{err}");
    // The message gives the largest total that fits: that much is taken, in two beacons,
    // and then a third on top of it is refused, since the bound is on their sum.
    let most: f64 = err.rsplit("at most ").next().unwrap().trim_end_matches(" in all)").parse().unwrap();
    assert!(most > 1e30, "{err}");
    sim.set_placed_beacon(0, 0, most * 0.49).unwrap();
    sim.set_placed_beacon(1, 0, most * 0.49).unwrap();
    assert!(sim.set_placed_beacon(2, 0, most * 0.1).is_err());
    // Replacing a beacon counts its new strength, not both.
    sim.set_placed_beacon(1, 0, most * 0.5).unwrap();
    for _ in 0..50 {
        sim.step();
    }
    assert!(sim.phi_de().iter().all(|v| (*v as f32).is_finite()));
}

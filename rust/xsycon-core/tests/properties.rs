//! Property tests: random config tables either fail validation with a named error or
//! give a world that sets up and runs; random actions either step or are refused; the
//! spatial index's separation check agrees with a scan of every carrier.
//! Never a panic. 64 cases per property here; PROPTEST_CASES=5000 for a thorough run.

use proptest::prelude::*;
use xsycon_core::{env::EnvWorld, Config};

const KEYS: &[&str] = &[
    "world_width",
    "world_height",
    "diff_de",
    "decay_de",
    "leak_de",
    "de_cap",
    "hz_source",
    "s0",
    "alpha",
    "beacon_bonus",
    "kappa",
    "separation_radius",
    "service_radius",
    "num_carriers",
    "p_new_de",
    "max_active_des",
    "initial_des",
    "hazard",
    "initial_hazard_share",
    "required_time_base",
    "required_time_spread",
    "miss_cutoff",
    "max_ticks",
    "de_quota",
];

fn value() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        any::<i64>().prop_map(toml::Value::Integer),
        (0i64..120).prop_map(toml::Value::Integer),
        any::<f64>().prop_map(toml::Value::Float),
        (0.0f64..3.0).prop_map(toml::Value::Float),
        prop_oneof![Just(1e300), Just(-1e300), Just(f64::INFINITY), Just(f64::NAN), Just(3e9)]
            .prop_map(toml::Value::Float),
        any::<bool>().prop_map(toml::Value::Boolean),
    ]
}

fn config_table() -> impl Strategy<Value = toml::Table> {
    prop::collection::vec((prop::sample::select(KEYS), value()), 0..6).prop_map(|kv| {
        let mut t = toml::Table::new();
        for (k, v) in kv {
            t.insert(k.to_string(), v);
        }
        t
    })
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn random_configs_validate_or_run(table in config_table(), seed in any::<u64>()) {
        let Ok(cfg) = Config::from_table(table) else { return Ok(()) };
        if cfg.num_patches() > 20_000 || cfg.num_carriers > 400 {
            return Ok(());
        }
        let cfg = Config { max_ticks: cfg.max_ticks.min(20), ..cfg };
        if let Ok(mut sim) = xsycon_core::Simulation::new(cfg, seed, true) {
            let s = sim.run();
            prop_assert!(s.metric_values().iter().all(|v| v.is_finite()), "{s:?}");
        }
    }

    #[test]
    fn the_separation_check_matches_a_scan_of_every_carrier(
        (w, h) in (3u32..24, 3u32..24),
        carriers in 2u32..60,
        radius in 0.05f64..2.6,
        ticks in 0u32..40,
        seed in any::<u64>(),
    ) {
        // The spatial index (below one patch the 3 x 3 block's occupied patches, the own
        // first; larger radii the general box or the whole world) against the definition.
        let t: toml::Table = format!(
            "world_width = {w}\nworld_height = {h}\nnum_carriers = {}\nseparation_radius = {radius}\nhazard = 0.05",
            carriers.min(w * h / 3).max(1)
        )
        .parse()
        .unwrap();
        let Ok(cfg) = Config::from_table(t) else { return Ok(()) };
        let Ok(mut sim) = xsycon_core::Simulation::new(cfg, seed, false) else { return Ok(()) };
        for _ in 0..ticks {
            sim.step();
        }
        let (torus, cs) = (sim.torus(), sim.carriers());
        for (i, c) in cs.iter().enumerate() {
            let scan = cs.iter().enumerate().any(|(j, d)| {
                let (dx, dy) = torus.displacement(c.x, c.y, d.x, d.y);
                j != i && dx * dx + dy * dy <= radius * radius
            });
            prop_assert_eq!(sim.crowded(i), scan, "carrier {} of {}, radius {}", i, cs.len(), radius);
        }
    }

    #[test]
    fn random_actions_step_or_are_refused(actions in prop::collection::vec(any::<i64>(), 0..8)) {
        let cfg = Config::from_table("num_carriers = 5".parse().unwrap()).unwrap();
        let mut w = EnvWorld::new(cfg, 1).unwrap();
        let mut rewards = vec![0.0f32; 5];
        let ok = actions.len() == 5 && actions.iter().all(|a| (0..7).contains(a));
        prop_assert_eq!(w.step(&actions, &mut rewards).is_ok(), ok);
        prop_assert!(rewards.iter().all(|r| r.is_finite()));
    }
}

//! The large-world paths (prefetching turns, turns planned on a second thread, the two
//! fields on two threads, the next tick's fields computed during the moves; src/scale.rs)
//! give bit for bit the runs of the plain paths, on random small worlds with and without
//! walls, wind, either stencil, the leak, the cap, beacons and the turn's scenario rules,
//! whatever the thread count.

use proptest::prelude::*;
use xsycon_core::{scale, Config, Simulation};

/// A run's whole observable outcome: metrics, final positions and both fields, as bits.
fn fingerprint(cfg: &Config, seed: u64) -> Fingerprint {
    let mut sim = Simulation::new(cfg.clone(), seed, false).unwrap();
    let s = sim.run();
    let mut bits: Vec<u64> = sim.carriers().iter().flat_map(|c| [c.x.to_bits(), c.y.to_bits()]).collect();
    bits.extend(sim.phi_de().iter().chain(sim.phi_hz()).map(|v| v.to_bits()));
    (format!("{s:?}"), bits)
}

/// The large-world threshold is one setting for the whole process: the tests that move it
/// take turns.
static THRESHOLD: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The run of `cfg` with the plain paths, then with the large-world paths in pools of one
/// and two threads.
type Fingerprint = (String, Vec<u64>);
fn runs_by_path(cfg: &Config, seed: u64) -> (Fingerprint, Fingerprint, Fingerprint) {
    let _turn = THRESHOLD.lock().unwrap_or_else(|e| e.into_inner());
    scale::set_large_world_patches(usize::MAX);
    let plain = fingerprint(cfg, seed);
    scale::set_large_world_patches(0);
    let one = in_pool(1, || fingerprint(cfg, seed));
    let two = in_pool(2, || fingerprint(cfg, seed));
    scale::set_large_world_patches(1 << 16);
    (plain, one, two)
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

fn world() -> impl Strategy<Value = (toml::Table, u64)> {
    let shape = (5u32..40, 5u32..40, 1u32..30, 0.0f64..0.3, 0.0f64..0.25, any::<bool>(), any::<u64>());
    // SPEC 4's other options: the other stencil, the leak, the cap, and the sources of the
    // beacon rules (a demand's beacon firing at random, a placed beacon with a window).
    let sources = (any::<bool>(), any::<bool>(), any::<bool>(), any::<bool>());
    // The scenario rules of a carrier's turn (docs/scenarios.md): failures and slow
    // carriers, batteries, imperfect sensing.
    // And hazard events in half the ticks (SPEC's 2% gives a few per run): an event
    // writes phi_hz after the field update.
    let turns = (any::<bool>(), any::<bool>(), any::<bool>(), any::<bool>());
    (shape, sources, turns).prop_map(
        |(
            (w, h, c, hazard, wind, walls, seed),
            (vonneumann, leak, cap, beacons),
            (failures, battery, sensing, frequent_events),
        )| {
        let mut t: toml::Table =
            format!("world_width = {w}\nworld_height = {h}\nhazard = {hazard}\nmax_ticks = 300\np_new_de = 0.1\n")
                .parse()
                .unwrap();
        t.insert("num_carriers".into(), toml::Value::Integer(c.min(w * h / 8).max(1) as i64));
        t.insert("max_active_des".into(), toml::Value::Integer(((w * h) / 20).max(1) as i64));
        // Half the worlds without wind (and half of those without walls): phi_de's own
        // look-ahead runs only with plain transport.
        if wind > 0.125 {
            t.insert("wind".into(), toml::Value::Table(format!("speed = {wind}\nturn_rate = 3.0").parse().unwrap()));
        }
        if walls {
            t.insert("map".into(), toml::Value::Table("bounded = true".parse().unwrap()));
            t.insert("service_radius".into(), toml::Value::Float(1.5));
        }
        if vonneumann {
            t.insert("diffusion".into(), toml::Value::String("vonneumann4".into()));
        }
        if leak {
            t.insert("leak_de".into(), toml::Value::Float(0.002));
        }
        if cap {
            t.insert("de_cap".into(), toml::Value::Float(12.0));
        }
        if beacons {
            let table = format!(
                "period = 3\nfire_prob = 0.5\nplaced = [{{ x = 1, y = 2, strength = 4.0, start = 20, end = 150 }}, {{ x = {}, y = 0, strength = 1.5 }}]",
                w as i32 / 2 - 1
            );
            t.insert("beacons".into(), toml::Value::Table(table.parse().unwrap()));
        }
        if frequent_events {
            t.insert("p_hazard_change".into(), toml::Value::Float(0.5));
        }
        let mut table = |name: &str, text: &str| t.insert(name.into(), toml::Value::Table(text.parse().unwrap()));
        if failures {
            table("failures", "p_fail = 0.01\np_repair = 0.05\nspeed_classes = [{ share = 0.4, period = 2 }]");
        }
        if battery {
            table("battery", "capacity = 40.0\nmove_cost = 1.0\nservice_cost = 0.5\ncharge_rate = 10.0\nreturn_below = 0.25\nstations = [[0, 0]]");
        }
        if sensing {
            table("sensing", "noise = 0.3\ndropout = 0.2\nocclusion_hz = 4.0");
        }
        (t, seed)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn large_world_paths_are_bit_identical_to_the_plain_ones((table, seed) in world()) {
        // A random world too crowded for its walls and hazards is refused by validation.
        let cfg = Config::from_table(table);
        prop_assume!(cfg.is_ok());
        let (plain, one, two) = runs_by_path(&cfg.unwrap(), seed);
        prop_assert_eq!(&plain, &one);
        prop_assert_eq!(&plain, &two);
    }
}

/// Worlds for the planned turns (fleet/plan.rs): more carriers than a chunk of plans (256),
/// every separation radius below a patch and one above (which takes the unplanned path),
/// no tie noise in some (exact ties, more draws), and in some the scenario rules of a turn
/// (failed and slow carriers, batteries), which run before a planned turn reads its plan.
fn planned_world() -> impl Strategy<Value = (toml::Table, u64)> {
    let shape = (36u32..72, 36u32..72, 0.0f64..0.3, 0usize..6, any::<bool>(), any::<bool>(), any::<u64>());
    let rules = (any::<bool>(), any::<bool>());
    (shape, rules).prop_map(|((w, h, hazard, radius, no_noise, walls, seed), (failures, battery))| {
        // A third of the free patches (validation allows half): from 300 carriers up.
        let c = ((w * h) as f64 * (1.0 - hazard) / 3.0) as u32;
        let radius = [0.3, 0.5, 0.8, 0.8, 0.95, 1.2][radius];
        let mut t: toml::Table = format!(
            "world_width = {w}\nworld_height = {h}\nhazard = {hazard}\nmax_ticks = 80\np_new_de = 0.3\n\
             num_carriers = {c}\nmax_active_des = {}\nseparation_radius = {radius}\n",
            (w * h / 20).max(1)
        )
        .parse()
        .unwrap();
        if no_noise {
            t.insert("tie_noise".into(), toml::Value::Float(0.0));
        }
        if walls {
            t.insert("map".into(), toml::Value::Table("bounded = true".parse().unwrap()));
        }
        let mut table = |name: &str, text: &str| t.insert(name.into(), toml::Value::Table(text.parse().unwrap()));
        if failures {
            table("failures", "p_fail = 0.02\np_repair = 0.05\nspeed_classes = [{ share = 0.4, period = 2 }]");
        }
        if battery {
            // Small enough that carriers go home, charge and strand within the run.
            table("battery", "capacity = 30.0\nmove_cost = 1.0\nservice_cost = 0.5\ncharge_rate = 10.0\nreturn_below = 0.3\nstations = [[0, 0], [5, -7]]");
        }
        (t, seed)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn planned_turns_are_bit_identical_to_the_plain_ones((table, seed) in planned_world()) {
        let cfg = Config::from_table(table);
        prop_assert!(cfg.is_ok(), "{:?}", cfg.err());
        let (plain, one, two) = runs_by_path(&cfg.unwrap(), seed);
        prop_assert_eq!(&plain, &one);
        prop_assert_eq!(&plain, &two);
    }
}

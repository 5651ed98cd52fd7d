//! The large-world paths against the plain ones (src/scale.rs), on any config the
//! fuzzer's bytes make (`xsycon_fuzz::overrides`): the same run, bit for bit, with the
//! plain paths, with the large-world paths on one thread and on two. What
//! `tests/scale_paths.rs` checks on its own kinds of worlds, here on every key's edges.
#![no_main]

use arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use rayon::ThreadPool;
use std::sync::OnceLock;
use xsycon_core::{scale, Config, Simulation};
use xsycon_fuzz::overrides;

/// A run's observable outcome: metrics, demands, carriers and both fields, as bits.
type Outcome = (String, Vec<u64>);

fn run(cfg: &Config, seed: u64, ticks: u32) -> Option<Outcome> {
    let mut sim = Simulation::new(cfg.clone(), seed, true).ok()?;
    for _ in 0..ticks {
        if sim.ended().is_some() {
            break;
        }
        sim.step();
    }
    let text = format!("{:?}\n{:?}\n{:?}", sim.summary(), sim.demands(), sim.events());
    let mut bits: Vec<u64> =
        sim.carriers().iter().flat_map(|c| [c.x.to_bits(), c.y.to_bits(), c.hx.to_bits(), c.energy]).collect();
    bits.extend(sim.phi_de().iter().chain(sim.phi_hz()).map(|v| v.to_bits()));
    Some((text, bits))
}

fn pool(threads: usize) -> &'static ThreadPool {
    static POOLS: [OnceLock<ThreadPool>; 2] = [OnceLock::new(), OnceLock::new()];
    POOLS[threads - 1].get_or_init(|| rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap())
}

fn compare(u: &mut Unstructured) -> Result<()> {
    let table = overrides(u)?;
    let Ok(cfg) = Config::from_table(table.clone()) else { return Ok(()) };
    if cfg.num_patches() > 40 * 40 || cfg.num_carriers > 200 {
        return Ok(());
    }
    let seed: u64 = u.arbitrary()?;
    let ticks = u.int_in_range(1..=80)?;
    scale::set_large_world_patches(usize::MAX);
    let plain = pool(1).install(|| run(&cfg, seed, ticks));
    scale::set_large_world_patches(0);
    let one = pool(1).install(|| run(&cfg, seed, ticks));
    let two = pool(2).install(|| run(&cfg, seed, ticks));
    assert!(plain == one && one == two, "the paths differ on\n{table}");
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    let _ = compare(&mut Unstructured::new(data));
});

//! A Python-free driver for profiling the large-world path (src/scale.rs):
//! `cargo run --release --example large_world_run -- SIDE C TICKS` runs one SIDE x SIDE
//! world with C carriers for TICKS ticks, with the settings of `benches/scale.rs`
//! (`benches/common`), and prints the ticks per second. Under cachegrind, `257 6300 200`
//! gives a turn's instructions at 0.095 carriers per patch with everything in cache
//! (docs/benchmarks.md, "Scale").
#[path = "../benches/common/mod.rs"]
mod common;

use xsycon_core::Simulation;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, name: &str| -> u32 { args.get(i).and_then(|s| s.parse().ok()).expect(name) };
    let (side, carriers, ticks) = (arg(1, "SIDE"), arg(2, "C"), arg(3, "TICKS"));
    let cfg = common::scale_config(side, carriers);
    let mut sim = Simulation::new(cfg, 1, false).expect("valid config");
    let t0 = std::time::Instant::now();
    for _ in 0..ticks {
        sim.step();
    }
    println!("{side}^2, C = {carriers}: {:.1} ticks/s", ticks as f64 / t0.elapsed().as_secs_f64());
}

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
    let args: Vec<String> = std::env::args().skip(1).collect();
    let numbers: Option<Vec<u32>> = args.iter().map(|a| a.parse().ok()).collect();
    let (side, carriers, ticks) = match numbers.as_deref() {
        Some(&[side, carriers, ticks]) if side > 0 && ticks > 0 => (side, carriers, ticks),
        _ => fail(&format!("expected SIDE C TICKS, three whole numbers (SIDE and TICKS >= 1), got {args:?}")),
    };
    let mut sim = match Simulation::new(common::scale_config(side, carriers), 1, false) {
        Ok(sim) => sim,
        Err(e) => fail(&e.to_string()),
    };
    let t0 = std::time::Instant::now();
    for _ in 0..ticks {
        sim.step();
    }
    println!("{side}^2, C = {carriers}: {:.1} ticks/s", ticks as f64 / t0.elapsed().as_secs_f64());
}

fn fail(message: &str) -> ! {
    eprintln!("large_world_run: {message}");
    std::process::exit(2)
}

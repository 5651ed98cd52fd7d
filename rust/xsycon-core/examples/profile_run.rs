//! A Python-free driver for profiling: `cargo run --release --example profile_run -- C SEEDS`
//! runs SEEDS baseline runs (hazard 0.15, p_new_de 0.03, kappa 1.2) with C carriers and
//! prints their mean metrics and the ticks per second.
use xsycon_core::{Config, Simulation};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let c: u32 = args.get(1).map_or(25, |s| s.parse().expect("C"));
    let seeds: u64 = args.get(2).map_or(5, |s| s.parse().expect("SEEDS"));
    let cfg = Config { num_carriers: c, hazard: 0.15, p_new_de: 0.03, kappa: 1.2, ..Default::default() };
    let t0 = std::time::Instant::now();
    let (mut ticks, mut miss, mut tis) = (0u64, 0.0, 0.0);
    for seed in 1..=seeds {
        let s = Simulation::new(cfg.clone(), seed, false).expect("valid config").run();
        ticks += s.ticks as u64;
        miss += s.miss_rate;
        tis += s.mean_latency;
    }
    let n = seeds as f64;
    println!(
        "C = {c}: miss rate {:.4}, time in system {:.1}, {:.0} ticks/s",
        miss / n,
        tis / n,
        ticks as f64 / t0.elapsed().as_secs_f64()
    );
}

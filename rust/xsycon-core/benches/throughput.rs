//! Core throughput. `cargo bench` prints:
//! - ticks per second of one simulation (one core) for C in {10, 25, 50, 100} at the
//!   paper's baseline setting (hazard 0.15, p_new_de 0.03, kappa 1.2), and
//! - the wall time of the full paper sweep (configs/paper_sweep.toml, 2,560 runs) with
//!   1 and 2 jobs, and their ratio (parallel speed-up).
//!
//! `cargo bench -- ticks` runs only the first part.
use std::ops::ControlFlow;
use std::time::Instant;
use xsycon_core::sweep::{run_sweep, SweepOptions, SweepSpec};
use xsycon_core::{Config, Simulation};

fn ticks_per_second(c: u32) -> f64 {
    // de_quota = 0: fixed-length runs, so every C is timed over the same ticks.
    let cfg = Config { num_carriers: c, hazard: 0.15, p_new_de: 0.03, kappa: 1.2, de_quota: 0, ..Default::default() };
    // Best of 5 trials of 3 runs each: the machine is shared, and interference only
    // ever slows a trial down.
    (0..5)
        .map(|trial| {
            let t0 = Instant::now();
            let ticks: u64 =
                (0..3).map(|k| Simulation::new(cfg.clone(), 100 * trial + k, false).unwrap().run().ticks as u64).sum();
            ticks as f64 / t0.elapsed().as_secs_f64()
        })
        .fold(0.0, f64::max)
}

fn sweep_seconds(jobs: usize) -> f64 {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let spec = SweepSpec::load(&root.join("configs/paper_sweep.toml")).unwrap();
    let out = std::env::temp_dir().join(format!("xsycon_bench_sweep_{jobs}.csv"));
    let t0 = Instant::now();
    let report =
        run_sweep(&spec, &SweepOptions { out: out.clone(), jobs, resume: false }, |_, _| ControlFlow::Continue(()))
            .unwrap();
    let secs = t0.elapsed().as_secs_f64();
    assert_eq!(report.written, 2560);
    let _ = std::fs::remove_file(out);
    secs
}

fn main() {
    let filter: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let want = |name: &str| filter.is_empty() || filter.iter().any(|f| name.contains(f.as_str()));
    if want("ticks") {
        println!("ticks/s of one simulation, one core (hazard 0.15, p_new_de 0.03, kappa 1.2, 5000-tick runs)");
        let base = ticks_per_second(10);
        for c in [10, 25, 50, 100] {
            let tps = if c == 10 { base } else { ticks_per_second(c) };
            println!("  C = {c:3}: {tps:>10.0} ticks/s  ({:.2}x of C = 10)", tps / base);
        }
    }
    if want("sweep") {
        println!("full paper sweep (2,560 runs), wall time");
        let one = sweep_seconds(1);
        println!("  jobs = 1: {one:6.1} s");
        let two = sweep_seconds(2);
        println!("  jobs = 2: {two:6.1} s  (speed-up {:.2}x over jobs = 1)", one / two);
    }
}

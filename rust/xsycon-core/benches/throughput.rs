//! Core throughput. `cargo bench` prints:
//! - ticks per second of one simulation (one core) for C in {10, 25, 50, 100} at the
//!   paper's baseline setting (hazard 0.15, p_new_de 0.03, kappa 1.2), and
//! - the wall time of the full paper sweep (configs/paper_sweep.toml, 2,560 runs) with
//!   1 and 2 jobs, and their ratio (parallel speed-up).
//!
//! `cargo bench -- ticks` runs only the first part.
use rand::{RngExt, SeedableRng};
use std::ops::ControlFlow;
use std::time::Instant;
use xsycon_core::env::{observation_size, EnvWorld, VecWorlds};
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

/// Env steps per second of one world (C = 25) with random actions: move, service,
/// statistics, next tick's updates, rewards and all 25 observations.
fn env_steps_per_second() -> f64 {
    let cfg =
        Config { hazard: 0.15, p_new_de: 0.03, kappa: 1.2, de_quota: 0, max_ticks: u32::MAX, ..Default::default() };
    let mut world = EnvWorld::new(cfg.clone(), 1).unwrap();
    let (c, d) = (25, observation_size(&cfg));
    let (mut obs, mut rew) = (vec![0.0f32; c * d], vec![0.0f32; c]);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let actions: Vec<Vec<i64>> = (0..64).map(|_| (0..c).map(|_| rng.random_range(0..7)).collect()).collect();
    // Warm up past the first ticks, when demands accumulate under random actions.
    for k in 0..3000 {
        world.step(&actions[k % 64], &mut rew).unwrap();
        world.write_observations(&mut obs).unwrap();
    }
    (0..5)
        .map(|_| {
            let t0 = Instant::now();
            for k in 0..5000 {
                world.step(&actions[k % 64], &mut rew).unwrap();
                world.write_observations(&mut obs).unwrap();
            }
            5000.0 / t0.elapsed().as_secs_f64()
        })
        .fold(0.0, f64::max)
}

/// Agent-steps per second of a batch of worlds stepped in Rust (no Python), random actions.
fn vec_agent_steps_per_second(num_worlds: usize, threads: usize) -> f64 {
    let cfg = Config { hazard: 0.15, p_new_de: 0.03, kappa: 1.2, ..Default::default() };
    let mut v = VecWorlds::new(cfg.clone(), num_worlds, 1, threads).unwrap();
    let a = v.num_agents();
    let d = observation_size(&cfg);
    let (mut obs, mut rew) = (vec![0.0f32; a * d], vec![0.0f32; a]);
    let (mut te, mut tr) = (vec![false; a], vec![false; a]);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let actions: Vec<Vec<i64>> = (0..16).map(|_| (0..a).map(|_| rng.random_range(0..7)).collect()).collect();
    for k in 0..1000 {
        v.step(&actions[k % 16], &mut obs, &mut rew, &mut te, &mut tr).unwrap();
    }
    let steps = (200_000 / num_worlds).max(10);
    (0..3)
        .map(|_| {
            let t0 = Instant::now();
            for k in 0..steps {
                v.step(&actions[k % 16], &mut obs, &mut rew, &mut te, &mut tr).unwrap();
            }
            (steps * a) as f64 / t0.elapsed().as_secs_f64()
        })
        .fold(0.0, f64::max)
}

fn sweep_seconds(jobs: usize) -> f64 {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let spec = SweepSpec::load(&root.join("configs/paper_sweep.toml")).unwrap();
    let out = std::env::temp_dir().join(format!("xsycon_bench_sweep_{jobs}.csv"));
    let t0 = Instant::now();
    let report = run_sweep(&spec, &SweepOptions { out: out.clone(), jobs, resume: false, force: true }, |_, _| {
        ControlFlow::Continue(())
    })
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
    if want("env") {
        let sps = env_steps_per_second();
        println!("env steps/s of one world, one core (C = 25, random actions, observations and rewards written)");
        println!("  {sps:>10.0} steps/s = {:>10.0} agent-steps/s", sps * 25.0);
    }
    if want("vec") {
        println!("VecWorlds in Rust (no Python), C = 25, random actions: agent-steps/s");
        for (n, t) in [(1, 1), (2, 1), (4, 1), (8, 1), (16, 1), (64, 1), (64, 2), (256, 2)] {
            println!("  N = {n:3}, threads = {t}: {:>10.0}", vec_agent_steps_per_second(n, t));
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

//! Cost per tick as the world and the swarm grow (docs/benchmarks.md, "Scale").
//!
//! `cargo bench --bench scale` prints, for each size, ticks per second of one simulation
//! with the built-in controller and the cost in ns per (cell + carrier) per tick, the
//! paper's world (33 x 33, C = 25) measured in the same run as the baseline of the ratio.
//! p_new_de and max_active_des scale with the area (p_new_de capped at 1, SPEC's one
//! arrival per tick). `cargo bench --bench scale -- 1025` runs the sizes whose world
//! side matches; `XSYCON_THREADS` sets the core's thread count (default: all cores).
//! `cargo bench --bench scale -- map` times a large world on a map instead:
//! configs/scale/city_1032.toml against the same config without its `[map]`, in turn.
mod common;

use common::scale_config;
use std::time::Instant;
use xsycon_core::{Config, Simulation};

/// Best-of-3 seconds per tick over `ticks` ticks, after `warm` ticks of warm-up.
fn seconds_per_tick(side: u32, carriers: u32, warm: u32, ticks: u32) -> f64 {
    seconds_per_tick_of(scale_config(side, carriers), warm, ticks)
}

fn seconds_per_tick_of(cfg: Config, warm: u32, ticks: u32) -> f64 {
    let mut sim = Simulation::new(cfg, 1, false).unwrap();
    for _ in 0..warm {
        sim.step();
    }
    (0..3)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..ticks {
                sim.step();
            }
            t0.elapsed().as_secs_f64() / ticks as f64
        })
        .fold(f64::INFINITY, f64::min)
}

/// The city map over a 1032^2 world against the same world without walls, and the city
/// with `[wind]` (its defaults: 0.1 patches a tick, east), three rounds in turn (the host's
/// speed moves between minutes).
fn map_rows() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/scale/city_1032.toml");
    let city = Config::load(Some(&path), Default::default()).unwrap();
    let open = Config { map: None, ..city.clone() };
    let windy = Config { wind: Some(xsycon_core::scenario::WindConfig::default()), ..city.clone() };
    println!("{} ({} carriers), 200 ticks after 20, ticks/s", path.display(), city.num_carriers);
    println!("{:>5} {:>10} {:>10} {:>8} {:>10} {:>8}", "round", "city map", "no walls", "ratio", "city+wind", "ratio");
    for round in 1..=3 {
        let with_map = 1.0 / seconds_per_tick_of(city.clone(), 20, 200);
        let without = 1.0 / seconds_per_tick_of(open.clone(), 20, 200);
        let with_wind = 1.0 / seconds_per_tick_of(windy.clone(), 20, 200);
        println!(
            "{round:>5} {with_map:>10.1} {without:>10.1} {:>7.2}x {with_wind:>10.1} {:>7.2}x",
            with_map / without,
            with_wind / with_map
        );
    }
}

fn main() {
    let filter: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    if filter.iter().any(|f| f == "map") {
        map_rows();
        return;
    }
    let sizes: &[(u32, u32)] = &[
        (33, 10),
        (33, 25),
        (33, 100),
        (129, 400),
        (257, 1_600),
        (513, 6_400),
        (1025, 25_600),
        (1025, 100_000),
        (2049, 100_000),
        (2049, 400_000),
    ];
    // The baseline: the paper's world, best of two measurements (one now, one after the
    // rest), so that a slow moment of this shared machine does not set the ratio.
    let paper = || seconds_per_tick(33, 25, 500, 20_000) / (33.0 * 33.0 + 25.0);
    let first = paper();
    let mut rows = Vec::new();
    println!("{:>6} {:>8} {:>12} {:>12} {:>8}", "world", "carriers", "ticks/s", "ns/entity", "vs 33^2");
    for &(side, c) in sizes {
        if !filter.is_empty() && !filter.iter().any(|f| *f == side.to_string()) {
            continue;
        }
        let cells = (side * side) as f64;
        let ticks = ((2e7 / (cells + c as f64)) as u32).clamp(5, 20_000);
        let warm = (ticks / 4).max(20);
        let s = seconds_per_tick(side, c, warm, ticks);
        rows.push((side, c, s, s / (cells + c as f64)));
    }
    let base = first.min(paper());
    println!(
        "cost per tick, one simulation, built-in greedy controller (baseline 33^2, C = 25: {:.2} ns per entity)",
        base * 1e9
    );
    println!(
        "{:>6} {:>8} {:>12} {:>12} {:>8} {:>9}",
        "world", "carriers", "ticks/s", "ns/entity", "vs 33^2", "C/patch"
    );
    for (side, c, s, per) in rows {
        let density = c as f64 / (side * side) as f64;
        println!("{:>5}^2 {:>8} {:>12.1} {:>12.2} {:>7.2}x {:>9.3}", side, c, 1.0 / s, per * 1e9, per / base, density);
    }
}

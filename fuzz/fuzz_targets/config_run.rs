//! A config built from the fuzzer's bytes, key by key (any key of the model and of every
//! scenario table, with values near the edges of what each accepts, or of the wrong
//! type), then, if it is accepted and small, a run of it through the simulation and the
//! environment with actions from the same bytes. The property: an error, never a panic
//! (a panic here would abort the Python process that called the core).
#![no_main]

use arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;
use toml::{Table, Value};
use xsycon_core::config::{
    BatteryConfig, BeaconsConfig, FailuresConfig, HotspotsConfig, MapConfig, SensingConfig, WindConfig,
};
use xsycon_core::env::{observation_size, EnvWorld, STATE_CHANNELS};
use xsycon_core::{Config, Simulation, Turns};

/// Every key a config takes, as `key` or `table.key`: read off the paper defaults and the
/// scenario tables' defaults, so the list follows the config as keys are added.
fn keys() -> &'static [String] {
    static KEYS: OnceLock<Vec<String>> = OnceLock::new();
    KEYS.get_or_init(|| {
        fn flatten(prefix: &str, t: &Table, out: &mut Vec<String>) {
            for (k, v) in t {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                match v {
                    Value::Table(inner) => flatten(&key, inner, out),
                    _ => out.push(key),
                }
            }
        }
        let mut out = Vec::new();
        flatten("", &Config::default().to_toml().parse().unwrap(), &mut out);
        let tables = [
            ("map", toml::to_string(&MapConfig::default())),
            ("wind", toml::to_string(&WindConfig::default())),
            ("beacons", toml::to_string(&BeaconsConfig::default())),
            ("hotspots", toml::to_string(&HotspotsConfig::default())),
            ("failures", toml::to_string(&FailuresConfig::default())),
            ("battery", toml::to_string(&BatteryConfig::default())),
            ("sensing", toml::to_string(&SensingConfig::default())),
        ];
        for (name, text) in tables {
            flatten(name, &text.unwrap().parse().unwrap(), &mut out);
        }
        // Keys a default leaves out of its TOML.
        out.extend(["observation.battery", "map.file", "beacons.file"].map(String::from));
        out
    })
}

const WORDS: &[&str] =
    &["moore8", "vonneumann4", "report", "mark_missed", "simultaneous", "sequential", "raw", "normalized", ""];

const FLOATS: &[f64] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    0.999_999,
    1.000_001,
    2.0,
    3.0,
    10.0,
    45.0,
    90.0,
    180.0,
    181.0,
    360.0,
    1e-300,
    5e-324,
    1e9,
    1e300,
    f64::MAX,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
];

const INTS: &[i64] = &[
    0,
    1,
    2,
    3,
    4,
    5,
    7,
    8,
    16,
    33,
    64,
    100,
    4096,
    4097,
    65_535,
    65_536,
    1 << 31,
    u32::MAX as i64,
    -1,
    i64::MAX,
    i64::MIN,
];

fn number(u: &mut Unstructured) -> Result<Value> {
    Ok(match u.int_in_range(0..=5)? {
        0 => Value::Float(*u.choose(FLOATS)?),
        1 => Value::Integer(*u.choose(INTS)?),
        2 => Value::Float(u.arbitrary::<f64>()?),
        3 => Value::Float(f64::from(u.int_in_range(0..=1000)?) / 100.0),
        4 => Value::Integer(u.int_in_range(0..=40)?),
        _ => Value::Integer(u.arbitrary::<i64>()?),
    })
}

fn value(u: &mut Unstructured, depth: u32) -> Result<Value> {
    Ok(match u.int_in_range(0..=9)? {
        0..=5 => number(u)?,
        6 => Value::String(u.choose(WORDS)?.to_string()),
        7 => Value::Boolean(u.arbitrary()?),
        8 if depth < 2 => {
            let n = u.int_in_range(0..=3)?;
            Value::Array((0..n).map(|_| value(u, depth + 1)).collect::<Result<_>>()?)
        }
        _ => Value::Table(Table::new()),
    })
}

/// Rows of a map: walls, free cells and stations, ragged or not.
fn map_rows(u: &mut Unstructured) -> Result<Value> {
    let h = u.int_in_range(0..=12)?;
    let w = u.int_in_range(0..=12)?;
    let mut rows = Vec::new();
    for _ in 0..h {
        let len = if u.ratio(1, 8)? { u.int_in_range(0..=13)? } else { w };
        let row: String =
            (0..len).map(|_| u.choose(&['.', '.', '.', '#', 'S', 'x']).copied()).collect::<Result<_>>()?;
        rows.push(Value::String(row));
    }
    Ok(Value::Array(rows))
}

/// An array of tables whose keys are drawn from `keys` (some left out, values of any type).
fn tables(u: &mut Unstructured, keys: &[&str]) -> Result<Value> {
    let n = u.int_in_range(0..=4)?;
    let mut out = Vec::new();
    for _ in 0..n {
        let mut t = Table::new();
        for k in keys {
            if u.ratio(7, 8)? {
                t.insert(k.to_string(), number(u)?);
            }
        }
        if u.ratio(1, 16)? {
            t.insert("bogus".into(), Value::Integer(1));
        }
        out.push(Value::Table(t));
    }
    Ok(Value::Array(out))
}

fn key_value(u: &mut Unstructured, key: &str) -> Result<Value> {
    if u.ratio(1, 10)? {
        return value(u, 0);
    }
    Ok(match key {
        "diffusion" | "run_end" | "env.turns" | "observation.scale" => Value::String(u.choose(WORDS)?.to_string()),
        "carriers_start_at_origin"
        | "observation.heading"
        | "observation.demands_nearby"
        | "observation.battery"
        | "reward.team"
        | "map.bounded" => Value::Boolean(u.arbitrary()?),
        "map.rows" => map_rows(u)?,
        "beacons.placed" => tables(u, &["x", "y", "strength", "start", "end"])?,
        "hotspots.bumps" => tables(u, &["x", "y", "sigma", "weight", "vx", "vy"])?,
        "failures.speed_classes" => tables(u, &["share", "period"])?,
        "battery.stations" => {
            let n = u.int_in_range(0..=3)?;
            Value::Array((0..n).map(|_| Ok(Value::Array(vec![number(u)?, number(u)?]))).collect::<Result<_>>()?)
        }
        _ => number(u)?,
    })
}

fn insert(table: &mut Table, key: &str, v: Value) {
    match key.split_once('.') {
        Some((t, k)) => {
            let entry = table.entry(t.to_string()).or_insert_with(|| Value::Table(Table::new()));
            if let Value::Table(inner) = entry {
                inner.insert(k.to_string(), v);
            }
        }
        None => {
            table.insert(key.to_string(), v);
        }
    }
}

fn overrides(u: &mut Unstructured) -> Result<Table> {
    let mut t = Table::new();
    // Small worlds by default, so the accepted configs run quickly.
    if u.ratio(7, 8)? {
        t.insert("world_width".into(), Value::Integer(u.int_in_range(3..=24)?));
        t.insert("world_height".into(), Value::Integer(u.int_in_range(3..=24)?));
        t.insert("num_carriers".into(), Value::Integer(u.int_in_range(1..=30)?));
    }
    let n = u.int_in_range(0..=12)?;
    for _ in 0..n {
        let key = u.choose(keys())?;
        let v = key_value(u, key)?;
        insert(&mut t, key, v);
    }
    Ok(t)
}

fn exercise(u: &mut Unstructured) -> Result<()> {
    let table = overrides(u)?;
    let Ok(cfg) = Config::from_table(table.clone()) else { return Ok(()) };
    // What a failure below was run with, for its report.
    let case = format!("overrides:\n{table}");
    // The written config reads back as the same config.
    let again: Table = cfg.to_toml().parse().expect("a config's TOML parses");
    assert_eq!(Config::from_table(again).expect("a config's TOML is a valid config"), cfg);
    if cfg.num_patches() > 32 * 32 || cfg.num_carriers > 64 {
        return Ok(());
    }
    let seed: u64 = u.arbitrary()?;
    let ticks = u.int_in_range(1..=120)?;
    match u.int_in_range(0..=2)? {
        0 => {
            let Ok(mut sim) = Simulation::new(cfg, seed, true) else { return Ok(()) };
            for _ in 0..ticks {
                if sim.ended().is_some() {
                    break;
                }
                sim.step();
            }
            let _ = (sim.summary(), sim.scenario_metrics(), sim.events().map(|e| e.len()));
        }
        _ => {
            let c = cfg.num_carriers as usize;
            let d = observation_size(&cfg);
            let n = cfg.num_patches();
            let sequential = cfg.env.turns == Turns::Sequential;
            let Ok(mut world) = EnvWorld::new(cfg, seed) else { return Ok(()) };
            let mut obs = vec![0f32; c * d];
            let mut state = vec![0f32; STATE_CHANNELS.len() * n];
            let mut rewards = vec![0f32; c];
            for _ in 0..ticks {
                world.write_observations(&mut obs).expect("the buffer has the size asked for");
                assert!(obs.iter().all(|v| v.is_finite()), "an observation is not finite: {obs:?}\n{case}");
                if u.ratio(1, 20)? {
                    world.write_state(&mut state).expect("the buffer has the size asked for");
                }
                if u.ratio(1, 30)? {
                    let _ = world.set_placed_beacon(u.arbitrary()?, u.arbitrary()?, *u.choose(FLOATS)?);
                }
                let end = if sequential {
                    let action = if u.ratio(1, 50)? { u.arbitrary()? } else { u.int_in_range(0..=6)? };
                    match world.turn(action, &mut rewards) {
                        Ok(e) => e.end.terminated || e.end.truncated,
                        Err(_) => continue,
                    }
                } else {
                    let actions: Vec<i64> = (0..c)
                        .map(|_| if u.ratio(1, 200)? { u.arbitrary() } else { u.int_in_range(0..=6) })
                        .collect::<Result<_>>()?;
                    let stepped = if u.ratio(1, 4)? {
                        let carrier = if u.ratio(1, 20)? { u.arbitrary()? } else { u.choose_index(c)? };
                        world.step_among_greedy(carrier, actions[0], &mut rewards)
                    } else {
                        world.step(&actions, &mut rewards)
                    };
                    match stepped {
                        Ok(e) => e.terminated || e.truncated,
                        Err(_) => continue,
                    }
                };
                assert!(rewards.iter().all(|v| v.is_finite()), "a reward is not finite: {rewards:?}\n{case}");
                if end {
                    let reseed = if u.arbitrary()? { Some(u.arbitrary()?) } else { None };
                    world.reset(reseed).expect("a world that started resets");
                }
            }
            let _ = world.summary();
        }
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    let _ = exercise(&mut Unstructured::new(data));
});

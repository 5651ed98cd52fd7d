//! What the fuzz targets share: a config's overrides built key by key from the fuzzer's
//! bytes (any key of the model and of every scenario table, with values near the edges of
//! what each accepts, or of the wrong type).

use arbitrary::{Result, Unstructured};
use std::sync::OnceLock;
use toml::{Table, Value};
use xsycon_core::config::{
    BatteryConfig, BeaconsConfig, FailuresConfig, HotspotsConfig, MapConfig, SensingConfig, WindConfig,
};
use xsycon_core::Config;

/// Every key a config takes, as `key` or `table.key`: read off the paper defaults and the
/// scenario tables' defaults, so the list follows the config as keys are added.
pub fn keys() -> &'static [String] {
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
        out.extend(["observation.battery", "map.file", "map.repeat", "beacons.file"].map(String::from));
        out
    })
}

pub const WORDS: &[&str] =
    &["moore8", "vonneumann4", "report", "mark_missed", "simultaneous", "sequential", "raw", "normalized", ""];

pub const FLOATS: &[f64] = &[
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

pub const INTS: &[i64] = &[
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

pub fn number(u: &mut Unstructured) -> Result<Value> {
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
        | "map.bounded"
        | "map.repeat" => Value::Boolean(u.arbitrary()?),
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

pub fn overrides(u: &mut Unstructured) -> Result<Table> {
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

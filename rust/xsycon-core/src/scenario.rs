//! The scenario tables (docs/scenarios.md): rules beyond SPEC, each switched on by its
//! config table and off when the table is absent. This module holds their typed config,
//! the reading of their files (maps, beacon lists) and their validation; each rule lives
//! in the component that owns its concept (fields: wind; map: walls and edges; demands:
//! hotspots and beacons; fleet: failures, speeds and batteries; sensing: noise, dropout
//! and occlusion).

use crate::config::num;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The last tick a run can reach (ticks are a u32): the time-dependent rules (a turning
/// wind, moving hotspots) must stay finite up to it.
const LAST_TICK: f64 = u32::MAX as f64;

/// `[wind]`: advection of phi_de and phi_hz (fields::transport).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindConfig {
    /// Cells per tick.
    pub speed: f64,
    /// The heading the wind blows toward, degrees (0 = north, 90 = east).
    pub direction: f64,
    /// Degrees the direction turns per tick (clockwise > 0).
    pub turn_rate: f64,
    /// Speed during a gust.
    pub gust_speed: f64,
    /// A gust starts every this many ticks (0 = no gusts) ...
    pub gust_every: u32,
    /// ... and lasts this many ticks.
    pub gust_length: u32,
}

impl Default for WindConfig {
    fn default() -> Self {
        WindConfig { speed: 0.1, direction: 90.0, turn_rate: 0.0, gust_speed: 0.0, gust_every: 0, gust_length: 0 }
    }
}

impl WindConfig {
    /// The wind vector (cells per tick along x and y) during tick `ticks`.
    pub fn velocity(&self, ticks: u32) -> (f64, f64) {
        let gust = self.gust_every > 0 && ticks % self.gust_every < self.gust_length;
        let speed = if gust { self.gust_speed } else { self.speed };
        let dir = (self.direction + self.turn_rate * ticks as f64).to_radians();
        (speed * dir.sin(), speed * dir.cos())
    }

    /// The largest |u_x| + |u_y| the schedule reaches: the share of a patch's content
    /// advection moves out per tick.
    pub fn max_outflow(&self) -> f64 {
        let top =
            if self.gust_every > 0 && self.gust_length > 0 { self.speed.max(self.gust_speed) } else { self.speed };
        if self.turn_rate != 0.0 {
            top * std::f64::consts::SQRT_2
        } else {
            let d = self.direction.to_radians();
            top * (d.sin().abs() + d.cos().abs())
        }
    }
}

/// `[map]`: static walls from a text grid and/or edges instead of wrap-around (map.rs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct MapConfig {
    /// A text grid (see [`MapConfig::rows`]); relative paths are relative to the config file.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub file: String,
    /// The grid itself, top row = north: `#` wall, `.` free, `S` charging station
    /// (a free cell). Filled from `file` when that is given.
    pub rows: Vec<String>,
    /// Walls on the world's border: a world with edges instead of a torus.
    pub bounded: bool,
    /// Repeat the grid over a world of any size, from its north-west corner (cut at the
    /// east and south edges where the world is not a multiple of it), instead of
    /// requiring the world to be the grid's size: a large world on a small map.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub repeat: bool,
}

/// One human-placed beacon: a virtual source of phi_de at a patch during a window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacedBeacon {
    pub x: i32,
    pub y: i32,
    /// Added to phi_de at the patch each tick of the window (SPEC 4.4's step).
    pub strength: f64,
    /// First tick of the window.
    #[serde(default)]
    pub start: u32,
    /// The tick after the window (exclusive); the default never ends.
    #[serde(default = "forever")]
    pub end: u32,
}

fn forever() -> u32 {
    u32::MAX
}

/// `[beacons]`: human-placed beacons and rate-limited demand beacons (demands.rs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BeaconsConfig {
    pub placed: Vec<PlacedBeacon>,
    /// A CSV file `x,y,strength,start,end` of more placed beacons (relative to the config).
    #[serde(skip_serializing_if = "String::is_empty")]
    pub file: String,
    /// A demand's beacon adds beacon_bonus only on ticks that are multiples of this (1 = every tick).
    pub period: u32,
    /// ... and then only with this probability (a draw per beaconing demand and tick).
    pub fire_prob: f64,
}

impl Default for BeaconsConfig {
    fn default() -> Self {
        BeaconsConfig { placed: Vec::new(), file: String::new(), period: 1, fire_prob: 1.0 }
    }
}

/// A speed class of carriers: a share of the fleet that moves only every `period` ticks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedClass {
    pub share: f64,
    pub period: u32,
}

/// `[failures]`: heterogeneous carriers, random failure and repair (fleet.rs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FailuresConfig {
    /// Per working carrier and tick.
    pub p_fail: f64,
    /// Per failed carrier and tick.
    pub p_repair: f64,
    /// Classes in carrier order; carriers beyond the shares move every tick.
    pub speed_classes: Vec<SpeedClass>,
}

impl Default for FailuresConfig {
    fn default() -> Self {
        FailuresConfig { p_fail: 0.002, p_repair: 0.02, speed_classes: Vec::new() }
    }
}

/// `[battery]`: charge, drain, stations and the return rule (fleet.rs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BatteryConfig {
    pub capacity: f64,
    /// Charge per unit move.
    pub move_cost: f64,
    /// Charge per tick in which the carrier worked on a demand.
    pub service_cost: f64,
    /// Charge gained per tick at a station.
    pub charge_rate: f64,
    /// A carrier below this share of capacity returns to the nearest station.
    pub return_below: f64,
    /// Station patches as [x, y]; `S` cells of the map are stations too.
    pub stations: Vec<[i32; 2]>,
}

impl Default for BatteryConfig {
    fn default() -> Self {
        BatteryConfig {
            capacity: 300.0,
            move_cost: 1.0,
            service_cost: 0.5,
            charge_rate: 25.0,
            return_below: 0.25,
            stations: Vec::new(),
        }
    }
}

/// `[sensing]`: imperfect sensing, for the greedy controller and the observation alike.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensingConfig {
    /// SD of Gaussian noise added to each sensed phi_de and phi_hz (clipped at 0).
    pub noise: f64,
    /// Chance that a sensed cell reads nothing (both fields 0).
    pub dropout: f64,
    /// A cell whose phi_hz is at least this hides its phi_de (reads 0): smoke. 0 = off.
    pub occlusion_hz: f64,
}

impl Default for SensingConfig {
    fn default() -> Self {
        SensingConfig { noise: 0.5, dropout: 0.1, occlusion_hz: 0.0 }
    }
}

/// A Gaussian bump of demand intensity, optionally drifting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bump {
    pub x: f64,
    pub y: f64,
    pub sigma: f64,
    #[serde(default = "one")]
    pub weight: f64,
    /// Drift in cells per tick.
    #[serde(default)]
    pub vx: f64,
    #[serde(default)]
    pub vy: f64,
}

fn one() -> f64 {
    1.0
}

/// `[hotspots]`: non-uniform demand arrival (demands.rs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HotspotsConfig {
    /// Uniform intensity everywhere, added to the bumps.
    pub background: f64,
    pub bumps: Vec<Bump>,
}

impl Default for HotspotsConfig {
    fn default() -> Self {
        HotspotsConfig { background: 0.05, bumps: Vec::new() }
    }
}

/// Resolve a scenario file's relative path against the directory of the config file
/// that names it (`table` is that config file's table).
pub fn resolve_files(table: &mut toml::Table, config_dir: &Path) {
    for section in ["map", "beacons"] {
        let Some(toml::Value::Table(t)) = table.get_mut(section) else { continue };
        if let Some(toml::Value::String(f)) = t.get_mut("file") {
            if !f.is_empty() && Path::new(f.as_str()).is_relative() {
                *f = config_dir.join(&*f).to_string_lossy().into_owned();
            }
        }
    }
}

/// The text of a file a scenario table names (`what`, holding `holds`). Only a regular
/// file is read (a scenario's files sit beside its config), and a folder, a device or a
/// binary file (an image given for a text map) is named with what was expected.
fn read_text_file(path: &str, what: &str, holds: &str) -> Result<String> {
    let not_text = |why: &str| Error::config(format!("{what} `{path}`: {why}; expected a text file of {holds}"));
    match std::fs::metadata(path) {
        Ok(m) if !m.is_file() => return Err(not_text("not a file")),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(not_text("no such file")),
        Err(e) => return Err(Error::io(path, e)),
        Ok(_) => {}
    }
    crate::text_file::read_text(Path::new(path), not_text)
}

/// Read the files the scenario tables name into the tables themselves, so that the
/// config (and every record of it, such as a trained model's env.toml) is self-contained.
pub fn load_files(map: Option<&mut MapConfig>, beacons: Option<&mut BeaconsConfig>) -> Result<()> {
    if let Some(m) = map {
        if !m.file.is_empty() && m.rows.is_empty() {
            let text = read_text_file(&m.file, "map", "rows of `.`, `#` and `S`")?;
            m.rows = text
                .lines()
                .map(|l| l.trim_end().to_string())
                .filter(|l| !l.is_empty() && !l.starts_with(';'))
                .collect();
            if m.rows.is_empty() {
                return Err(Error::config(format!("map `{}`: the file holds no grid rows", m.file)));
            }
        }
    }
    if let Some(b) = beacons {
        if !b.file.is_empty() {
            let text = read_text_file(&b.file, "beacons file", "lines of x,y,strength,start,end")?;
            let mut from_file = Vec::new();
            for (k, line) in text.lines().enumerate() {
                let line = line.trim();
                if line.is_empty() || line.starts_with('#') || (k == 0 && line.starts_with('x')) {
                    continue;
                }
                let bad = || {
                    Error::config(format!(
                        "beacons file `{}` line {}: `{line}`: expected x,y,strength,start,end (whole numbers, strength a number)",
                        b.file,
                        k + 1
                    ))
                };
                let f: Vec<&str> = line.split(',').map(str::trim).collect();
                if f.len() != 5 {
                    return Err(bad());
                }
                from_file.push(PlacedBeacon {
                    x: f[0].parse().map_err(|_| bad())?,
                    y: f[1].parse().map_err(|_| bad())?,
                    strength: f[2].parse().map_err(|_| bad())?,
                    start: f[3].parse().map_err(|_| bad())?,
                    end: f[4].parse().map_err(|_| bad())?,
                });
            }
            b.placed.extend(from_file);
            b.file.clear();
        }
    }
    Ok(())
}

/// Range checks of the scenario tables present in `cfg`; each error names the key.
pub(crate) fn validate(cfg: &crate::config::Config) -> Result<()> {
    fn check(ok: bool, key: &str, value: impl std::fmt::Display, allowed: &str) -> Result<()> {
        if ok {
            Ok(())
        } else {
            Err(Error::config(format!("key `{key}` = {value}: expected {allowed}")))
        }
    }
    let unit = |key: &str, v: f64| check((0.0..=1.0).contains(&v), key, num(v), "a value in [0, 1]");
    let nonneg = |key: &str, v: f64| check(v.is_finite() && v >= 0.0, key, num(v), "a finite value >= 0");
    if let Some(w) = &cfg.wind {
        nonneg("wind.speed", w.speed)?;
        nonneg("wind.gust_speed", w.gust_speed)?;
        check(w.direction.is_finite(), "wind.direction", num(w.direction), "a finite angle in degrees")?;
        // The direction at tick t is direction + turn_rate t (`WindConfig::velocity`): finite
        // at every tick a run can reach (a u32), or the wind turns NaN and so do the fields.
        check(
            (w.direction.abs() + w.turn_rate.abs() * LAST_TICK).is_finite(),
            "wind.turn_rate",
            num(w.turn_rate),
            "a number of degrees per tick whose direction stays finite for 2^32 ticks (|turn_rate| up to about 4e298)",
        )?;
        let diff = cfg.diff_de.max(cfg.diff_hz);
        let total = diff + w.max_outflow();
        check(
            total <= 1.0,
            "wind.speed",
            num(w.speed),
            &format!(
                "a wind stable for the diffusion rate: max(diff_de, diff_hz) + |u_x| + |u_y| = {total:.3} must be <= 1 \
                 (a patch cannot give away more than it holds in one tick); lower the wind or the diffusion share"
            ),
        )?;
    }
    // Only the tables that place things on the lattice need it; the shared torus is the one
    // the simulation will use, so its tables are built once, not per validation.
    let placed = cfg.map.is_some() || cfg.beacons.is_some() || cfg.battery.is_some();
    let torus = placed.then(|| crate::torus::Torus::shared(cfg.world_width as usize, cfg.world_height as usize));
    let map = match &torus {
        Some(t) => crate::map::Map::of(cfg, t)?,
        None => None,
    };
    let walls = map.as_ref().map(|m| m.walls.as_slice());
    let on_wall = |p: usize| walls.is_some_and(|w| w[p]);
    if let Some(m) = &cfg.map {
        if m.bounded {
            for (k, v) in [("service_radius", cfg.service_radius), ("separation_radius", cfg.separation_radius)] {
                check(v < 3.0, k, v, "less than 3 in a bounded world (its border walls are 1 patch thick)")?;
            }
        }
        let open = map.as_ref().map_or(0, |m| m.open.len()) as f64;
        let blocked0 = (open * (cfg.initial_hazard_share * cfg.hazard).clamp(0.0, 1.0) + 0.5).floor();
        let free = open - blocked0;
        check(
            cfg.num_carriers as f64 <= free * 0.5,
            "num_carriers",
            cfg.num_carriers,
            &format!("at most half of the {free} patches left free by the walls and the initial hazard"),
        )?;
    }
    if let Some(b) = &cfg.beacons {
        check(b.period >= 1, "beacons.period", b.period, "at least 1 (1 = the beacon fires every tick)")?;
        unit("beacons.fire_prob", b.fire_prob)?;
        for (k, pb) in b.placed.iter().enumerate() {
            let what = format!("beacons.placed[{k}]");
            let p = crate::map::patch_at(torus.as_deref().expect("built for [beacons]"), pb.x, pb.y, &what)?;
            check(!on_wall(p), &what, format!("({}, {})", pb.x, pb.y), "a free cell, not a wall")?;
            nonneg(&format!("{what}.strength"), pb.strength)?;
            check(pb.start < pb.end, &format!("{what}.end"), pb.end, &format!("a tick after start = {}", pb.start))?;
        }
    }
    if let Some(f) = &cfg.failures {
        unit("failures.p_fail", f.p_fail)?;
        unit("failures.p_repair", f.p_repair)?;
        let mut total = 0.0;
        for (k, c) in f.speed_classes.iter().enumerate() {
            unit(&format!("failures.speed_classes[{k}].share"), c.share)?;
            check(c.period >= 1, &format!("failures.speed_classes[{k}].period"), c.period, "at least 1")?;
            total += c.share;
        }
        check(total <= 1.0 + 1e-9, "failures.speed_classes", total, "shares that sum to at most 1")?;
    }
    if let Some(b) = &cfg.battery {
        check(b.capacity.is_finite() && b.capacity > 0.0, "battery.capacity", num(b.capacity), "a finite value > 0")?;
        nonneg("battery.move_cost", b.move_cost)?;
        nonneg("battery.service_cost", b.service_cost)?;
        check(
            b.charge_rate.is_finite() && b.charge_rate > 0.0,
            "battery.charge_rate",
            num(b.charge_rate),
            "a finite value > 0",
        )?;
        unit("battery.return_below", b.return_below)?;
        for (k, s) in b.stations.iter().enumerate() {
            let what = format!("battery.stations[{k}]");
            let p = crate::map::patch_at(torus.as_deref().expect("built for [battery]"), s[0], s[1], &what)?;
            check(!on_wall(p), &what, format!("({}, {})", s[0], s[1]), "a free cell, not a wall")?;
        }
        let from_map = map.as_ref().map_or(0, |m| m.stations.len());
        check(
            !b.stations.is_empty() || from_map > 0,
            "battery.stations",
            "[]",
            "at least one station (here or as `S` cells of the map)",
        )?;
    }
    if let Some(s) = &cfg.sensing {
        nonneg("sensing.noise", s.noise)?;
        unit("sensing.dropout", s.dropout)?;
        nonneg("sensing.occlusion_hz", s.occlusion_hz)?;
    }
    if let Some(h) = &cfg.hotspots {
        nonneg("hotspots.background", h.background)?;
        for (k, b) in h.bumps.iter().enumerate() {
            let key = format!("hotspots.bumps[{k}]");
            // `demands::intensity` divides by 2 sigma^2, which must neither be 0 (0 / 0 at the
            // centre) nor overflow.
            let spread = 2.0 * b.sigma * b.sigma;
            check(
                b.sigma > 0.0 && spread > 0.0 && spread.is_finite(),
                &format!("{key}.sigma"),
                num(b.sigma),
                "a value > 0 whose square is a finite, nonzero number",
            )?;
            nonneg(&format!("{key}.weight"), b.weight)?;
            for (name, v) in [("x", b.x), ("y", b.y), ("vx", b.vx), ("vy", b.vy)] {
                check(v.is_finite(), &format!("{key}.{name}"), num(v), "a finite number")?;
            }
            // Its centre at tick t is x + vx t: finite at every tick a run can reach.
            for (name, at, v) in [("vx", b.x, b.vx), ("vy", b.y, b.vy)] {
                check(
                    (at.abs() + v.abs() * LAST_TICK).is_finite(),
                    &format!("{key}.{name}"),
                    num(v),
                    "a speed in patches per tick whose centre stays finite for 2^32 ticks",
                )?;
            }
        }
        // The arrival draw sums the intensity over the patches: finite, or every demand lands
        // on the last patch.
        let peak = h.background + h.bumps.iter().map(|b| b.weight).sum::<f64>();
        check(
            (peak * cfg.num_patches() as f64).is_finite(),
            "hotspots",
            format!("background + weights = {}", num(peak)),
            &format!("a total intensity that stays finite summed over the {} patches", cfg.num_patches()),
        )?;
        check(
            h.background > 0.0 || h.bumps.iter().any(|b| b.weight > 0.0),
            "hotspots.background",
            h.background,
            "> 0, or a bump with weight > 0 (demands need somewhere to arrive)",
        )?;
    }
    Ok(())
}

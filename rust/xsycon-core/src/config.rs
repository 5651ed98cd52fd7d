//! Typed, validated configuration. Field names are SPEC's parameter names.
//!
//! The defaults live in exactly one place, `configs/paper.toml`, which is embedded
//! here. A config file (or a set of `key = value` overrides) is merged over it and
//! then deserialised with unknown keys rejected, so every key of every config file
//! is checked, and then each value is range-checked by [`Config::validate`].

use crate::error::{Error, Result};
pub use crate::scenario::{
    BatteryConfig, BeaconsConfig, FailuresConfig, HotspotsConfig, MapConfig, SensingConfig, WindConfig,
};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The reference defaults (SPEC section 2), the one copy of them.
pub const PAPER_TOML: &str = include_str!("../../../xsycon_env/configs/paper.toml");

/// Diffusion stencil (SPEC 4.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Diffusion {
    /// NetLogo `diffuse`: share d split over the 8 Moore neighbours (reference).
    Moore8,
    /// NetLogo `diffuse4`: share d split over the 4 von Neumann neighbours (paper's prose).
    Vonneumann4,
}

/// What happens to demands still active when a run ends (SPEC 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunEnd {
    /// Counted neither served nor missed (BehaviorSpace table; default).
    Report,
    /// Marked missed at the end (the model's interactive button).
    MarkMissed,
}

/// How observations are scaled for the environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObsScale {
    Raw,
    Normalized,
}

/// When carriers decide within a tick (the `[env]` table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Turns {
    /// Every carrier decides from one snapshot taken before the tick's moves.
    Simultaneous,
    /// Carriers decide one at a time in the tick's random order (SPEC 6.4), each seeing
    /// the moves made before it.
    Sequential,
}

/// Environment options that are not observation or reward.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    pub turns: Turns,
}

/// Per-carrier observation options of the environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationConfig {
    pub scale: ObsScale,
    pub heading: bool,
    pub demands_nearby: bool,
    pub field_noise: f64,
    /// Append the carrier's charge as a share of capacity (needs `[battery]`).
    #[serde(default, skip_serializing_if = "is_false")]
    pub battery: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// Reward weights of the environment (see `env::reward`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    pub work: f64,
    pub completion: f64,
    pub miss: f64,
    pub energy: f64,
    pub team: bool,
}

/// The full model configuration (SPEC section 2 plus the environment's options).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub world_width: u32,
    pub world_height: u32,
    pub diff_de: f64,
    pub decay_de: f64,
    pub leak_de: f64,
    pub de_cap: f64,
    pub diff_hz: f64,
    pub decay_hz: f64,
    pub hz_source: f64,
    pub diffusion: Diffusion,
    pub s0: f64,
    pub alpha: f64,
    pub u_growth: f64,
    pub u_max: f64,
    pub beacon_bonus: f64,
    pub kappa: f64,
    pub crowd_penalty: f64,
    pub tie_noise: f64,
    pub separation_radius: f64,
    pub sidestep_deg: f64,
    pub wander_prob: f64,
    pub service_rate: f64,
    pub service_radius: f64,
    pub required_time_base: u32,
    pub required_time_spread: u32,
    pub miss_cutoff: u32,
    pub num_carriers: u32,
    pub p_new_de: f64,
    pub max_active_des: u32,
    pub initial_des: u32,
    pub hazard: f64,
    pub initial_hazard_share: f64,
    pub p_hazard_change: f64,
    pub hazard_gap_share: f64,
    pub max_ticks: u32,
    pub de_quota: u32,
    pub run_end: RunEnd,
    pub carriers_start_at_origin: bool,
    pub env: EnvConfig,
    pub observation: ObservationConfig,
    pub reward: RewardConfig,
    // ---- scenarios (docs/scenarios.md): each rule is off unless its table is present ----
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<MapConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wind: Option<WindConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beacons: Option<BeaconsConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hotspots: Option<HotspotsConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failures: Option<FailuresConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub battery: Option<BatteryConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensing: Option<SensingConfig>,
}

impl Default for Config {
    fn default() -> Self {
        Config::from_table(toml::Table::new()).expect("configs/paper.toml is a valid config")
    }
}

/// Merge `over` into `base`: tables merge key by key, everything else is replaced.
pub fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

/// Parse a `key=value` override (the CLI's `--set`). The value is read as a TOML value
/// (so `kappa=1.2`, `diffusion="vonneumann4"` and `diffusion=vonneumann4` all work);
/// dotted keys reach the environment tables (`reward.team=true`).
pub fn parse_override(text: &str) -> Result<(String, toml::Value)> {
    let (key, raw) =
        text.split_once('=').ok_or_else(|| Error::config(format!("override `{text}` is not of the form key=value")))?;
    let key = key.trim().to_string();
    let raw = raw.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        // A bare word such as `vonneumann4` is taken as a string.
        Err(_) => toml::Value::String(raw.to_string()),
    };
    Ok((key, value))
}

/// Turn dotted-key overrides into a nested table. Later keys win, and tables given twice
/// (`reward.team` and `reward = {..}`) merge; a key that is set to a value and also given
/// keys of its own (`reward = 5` and `reward.team`) is refused, naming both.
pub fn overrides_table<I: IntoIterator<Item = (String, toml::Value)>>(items: I) -> Result<toml::Table> {
    fn merge(base: &mut toml::Table, over: toml::Table, key: &str, at: &str) -> Result<()> {
        for (k, v) in over {
            let here = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
            match (base.get_mut(&k), v) {
                (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o, key, &here)?,
                (Some(toml::Value::Table(_)), _) | (Some(_), toml::Value::Table(_)) => {
                    return Err(Error::config(format!(
                        "key `{key}`: `{here}` is given both a value and keys of its own"
                    )))
                }
                (_, v) => {
                    base.insert(k, v);
                }
            }
        }
        Ok(())
    }
    let mut table = toml::Table::new();
    for (key, value) in items {
        // `a.b.c = v` as {a: {b: {c: v}}}, merged into the others.
        let mut parts = key.rsplit('.');
        let last = parts.next().unwrap_or_default().to_string();
        let nested = parts.fold(toml::Table::from_iter([(last, value)]), |inner, part| {
            toml::Table::from_iter([(part.to_string(), toml::Value::Table(inner))])
        });
        merge(&mut table, nested, &key, "")?;
    }
    Ok(table)
}

/// The text of a TOML file, refused in one line naming it if it is not text or longer
/// than [`crate::text_file::TEXT_FILE_LIMIT`] (what the Python side parses itself).
pub fn read_toml_text(path: &Path) -> Result<String> {
    crate::text_file::read_text(path, |why| Error::config(format!("{}: {why}; expected a TOML file", path.display())))
}

/// Read a TOML file into a table, with the file named in any error.
pub fn read_toml(path: &Path) -> Result<toml::Table> {
    let text = read_toml_text(path)?;
    text.parse::<toml::Table>().map_err(|e| Error::config(format!("{}: {e}", path.display())))
}

/// What the TOML reader says of a number or boolean given for a choice of words ("invalid
/// type: unit variant, expected string only") names neither the value nor the words: this
/// says both, reading the words from the error for an empty string in its place.
fn choice_message(doc: &toml::Value, path: &str) -> Option<String> {
    let mut probe = doc.clone();
    let mut node = &mut probe;
    for part in path.split('.') {
        node = node.as_table_mut()?.get_mut(part)?;
    }
    let given = std::mem::replace(node, toml::Value::String(String::new()));
    let words = serde_path_to_error::deserialize::<_, Config>(probe).err()?.into_inner().to_string();
    let words = words.lines().next()?.split_once("expected ")?.1.trim().to_string();
    Some(format!("invalid type: {} `{given}`, expected {words} (a string)", given.type_str()))
}

/// serde's messages in a user's words: an unknown key names the nearest known key
/// instead of listing all of them, and Rust type names become plain words.
fn plain_serde_message(message: &str) -> String {
    // The TOML deserialiser appends "in `key`" lines; the caller names the key already.
    let message = message.lines().next().unwrap_or(message).trim();
    if let Some(rest) = message.strip_prefix("unknown field `") {
        if let Some((field, expected)) = rest.split_once("`, expected one of ") {
            let known: Vec<&str> = expected.split(", ").map(|k| k.trim_matches('`')).collect();
            return match nearest_key(field, &known) {
                Some(k) => format!("unknown key `{field}`; did you mean `{k}`?"),
                None => format!("unknown key `{field}`; the keys are those of configs/paper.toml"),
            };
        }
        if let Some((field, expected)) = rest.split_once("`, expected `") {
            return format!("unknown key `{field}`; did you mean `{}`?", expected.trim_end_matches('`'));
        }
    }
    let mut m = message.to_string();
    if let Some(i) = m.find("expected struct ") {
        m.replace_range(i.., "expected a table of keys (see configs/paper.toml)");
    }
    for (rust, plain) in [
        ("expected f64", "expected a number"),
        ("expected u32", "expected a whole number from 0 to 4294967295"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected a boolean", "expected true or false"),
        ("floating point", "number"),
    ] {
        m = m.replace(rust, plain);
    }
    m
}

/// The known key closest to `key` by edit distance, if any is reasonably close.
pub fn nearest_key<'a>(key: &str, known: &[&'a str]) -> Option<&'a str> {
    known
        .iter()
        .map(|k| (strsim::damerau_levenshtein(key, k), *k))
        .filter(|(d, k)| *d <= (k.len().max(key.len()) / 2).max(2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

/// A number as a person reads it: 0.2, 1e300 (not three hundred digits).
pub(crate) fn num(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e9 || v.abs() < 1e-6) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl Config {
    /// Build a config from overrides merged over the paper defaults, then validate it.
    pub fn from_table(overrides: toml::Table) -> Result<Config> {
        let mut table: toml::Table = PAPER_TOML.parse().expect("embedded paper.toml parses");
        merge_tables(&mut table, overrides);
        let doc = toml::Value::Table(table);
        let mut cfg: Config = serde_path_to_error::deserialize(doc.clone()).map_err(|e| {
            let path = e.path().to_string();
            let message = plain_serde_message(&e.into_inner().to_string());
            let message = if message.contains("expected string only") {
                choice_message(&doc, &path).unwrap_or(message)
            } else {
                message
            };
            if let Some(rest) = message.strip_prefix("unknown key `") {
                // The path ends in the unknown key itself: name it and its suggestion in full.
                let parent = path.rsplit_once('.').map(|(p, _)| format!("{p}.")).unwrap_or_default();
                let rest = rest.replace("did you mean `", &format!("did you mean `{parent}"));
                Error::config(format!("unknown key `{parent}{rest}"))
            } else if path == "." || path.is_empty() {
                Error::config(message)
            } else {
                Error::config(format!("key `{path}`: {message}"))
            }
        })?;
        crate::scenario::load_files(cfg.map.as_mut(), cfg.beacons.as_mut())?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Load a config file (overrides over the paper defaults) plus further overrides.
    pub fn load(path: Option<&Path>, overrides: toml::Table) -> Result<Config> {
        let mut table = match path {
            Some(p) => {
                let mut t = read_toml(p)?;
                crate::scenario::resolve_files(&mut t, p.parent().unwrap_or(Path::new(".")));
                t
            }
            None => toml::Table::new(),
        };
        let file = (!overrides.is_empty()).then(|| table.clone());
        merge_tables(&mut table, overrides);
        Config::from_table(table).map_err(|e| match (e, path) {
            // The file is named unless it holds by itself: then the overrides are at fault.
            (Error::Config(m), Some(p)) if file.is_none_or(|f| Config::from_table(f).is_err()) => {
                Error::config(format!("{}: {m}", p.display()))
            }
            (e, _) => e,
        })
    }

    /// This config as a TOML document (every key, so it records a run exactly).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("config serialises")
    }

    /// Number of patches.
    pub fn num_patches(&self) -> usize {
        self.world_width as usize * self.world_height as usize
    }

    /// Range checks. Each error names the key, the value and what is allowed.
    pub fn validate(&self) -> Result<()> {
        fn check(ok: bool, key: &str, value: impl std::fmt::Display, allowed: &str) -> Result<()> {
            if ok {
                Ok(())
            } else {
                Err(Error::config(format!("key `{key}` = {value}: expected {allowed}")))
            }
        }
        let unit = |key: &str, v: f64| check((0.0..=1.0).contains(&v), key, num(v), "a value in [0, 1]");
        let nonneg = |key: &str, v: f64| check(v.is_finite() && v >= 0.0, key, num(v), "a finite value >= 0");
        check(self.world_width >= 3, "world_width", self.world_width, "at least 3")?;
        check(self.world_height >= 3, "world_height", self.world_height, "at least 3")?;
        check(self.world_width <= 4096, "world_width", self.world_width, "at most 4096")?;
        check(self.world_height <= 4096, "world_height", self.world_height, "at most 4096")?;
        for (k, v) in [
            ("diff_de", self.diff_de),
            ("decay_de", self.decay_de),
            ("diff_hz", self.diff_hz),
            ("decay_hz", self.decay_hz),
            ("wander_prob", self.wander_prob),
            ("p_new_de", self.p_new_de),
            ("hazard", self.hazard),
            ("initial_hazard_share", self.initial_hazard_share),
            ("p_hazard_change", self.p_hazard_change),
            ("hazard_gap_share", self.hazard_gap_share),
        ] {
            unit(k, v)?;
        }
        for (k, v) in [
            ("leak_de", self.leak_de),
            ("de_cap", self.de_cap),
            ("hz_source", self.hz_source),
            ("s0", self.s0),
            ("alpha", self.alpha),
            ("u_growth", self.u_growth),
            ("u_max", self.u_max),
            ("beacon_bonus", self.beacon_bonus),
            ("kappa", self.kappa),
            ("crowd_penalty", self.crowd_penalty),
            ("tie_noise", self.tie_noise),
            ("separation_radius", self.separation_radius),
            ("service_rate", self.service_rate),
            ("service_radius", self.service_radius),
            ("observation.field_noise", self.observation.field_noise),
        ] {
            nonneg(k, v)?;
        }
        check(
            self.sidestep_deg.is_finite() && (0.0..=180.0).contains(&self.sidestep_deg),
            "sidestep_deg",
            num(self.sidestep_deg),
            "degrees in [0, 180]",
        )?;
        check(self.required_time_spread >= 1, "required_time_spread", self.required_time_spread, "at least 1")?;
        check(
            self.required_time_base as u64 + self.required_time_spread as u64 >= 2,
            "required_time_base",
            self.required_time_base,
            "required_time_base + required_time_spread >= 2 (a demand needs some work)",
        )?;
        check(
            self.required_time_base.checked_add(self.required_time_spread).is_some(),
            "required_time_spread",
            self.required_time_spread,
            "required_time_base + required_time_spread <= 4294967295",
        )?;
        check(self.num_carriers >= 1, "num_carriers", self.num_carriers, "at least 1")?;
        check(self.max_ticks >= 1, "max_ticks", self.max_ticks, "at least 1")?;
        // Carriers are placed at least 1.0 apart on free patches; with the initial
        // hazard blocking round(share * hazard * N) patches, there must be more free
        // patches than carriers, or placement cannot succeed.
        let n = self.num_patches() as f64;
        let blocked0 = (n * (self.initial_hazard_share * self.hazard).clamp(0.0, 1.0) + 0.5).floor();
        let free = n - blocked0;
        check(
            (self.num_carriers as f64) <= free * 0.5,
            "num_carriers",
            self.num_carriers,
            &format!(
                "at most half of the {free} patches left free by the initial hazard, so carriers can be placed 1.0 apart"
            ),
        )?;
        // Radii: beyond the world's diagonal every carrier is within reach already, so a
        // larger value means nothing (and would overflow the patch arithmetic).
        let diagonal = ((self.world_width as f64).powi(2) + (self.world_height as f64).powi(2)).sqrt();
        for (k, v) in [("separation_radius", self.separation_radius), ("service_radius", self.service_radius)] {
            check(v <= diagonal, k, num(v), &format!("at most the world's diagonal, {diagonal:.1}"))?;
        }
        // Demands sit one per free patch, and setup places them by rejection sampling, so
        // the counts are bounded by what the world can hold.
        check(
            self.max_active_des as usize <= self.num_patches(),
            "max_active_des",
            self.max_active_des,
            &format!("at most the number of patches, {}", self.num_patches()),
        )?;
        check(
            (self.initial_des.min(self.max_active_des) as f64) <= (free * 0.5).max(1.0),
            "initial_des",
            self.initial_des,
            &format!("at most half of the {free} patches left free by the initial hazard"),
        )?;
        for (k, v) in [
            ("reward.work", self.reward.work),
            ("reward.completion", self.reward.completion),
            ("reward.miss", self.reward.miss),
            ("reward.energy", self.reward.energy),
        ] {
            check(v.is_finite(), k, num(v), "a finite number")?;
        }
        if self.observation.scale == ObsScale::Normalized {
            check(
                self.max_demand_source() > 0.0,
                "observation.scale",
                "\"normalized\"",
                "s0 + alpha * u_max + beacon_bonus > 0 (phi_de is divided by it)",
            )?;
            check(
                self.hz_source > 0.0,
                "observation.scale",
                "\"normalized\"",
                "hz_source > 0 (phi_hz is divided by it)",
            )?;
        }
        crate::scenario::validate(self)?;
        if self.observation.battery {
            check(
                self.battery.is_some(),
                "observation.battery",
                true,
                "a `[battery]` table (the feature is the charge)",
            )?;
        }
        self.check_output_bounds()
    }
}

mod bounds;
#[cfg(test)]
mod tests;

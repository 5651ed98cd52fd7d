//! Typed, validated configuration. Field names are SPEC's parameter names.
//!
//! The defaults live in exactly one place, `configs/paper.toml`, which is embedded
//! here. A config file (or a set of `key = value` overrides) is merged over it and
//! then deserialised with unknown keys rejected, so every key of every config file
//! is checked, and then each value is range-checked by [`Config::validate`].

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The reference defaults (SPEC section 2), the one copy of them.
pub const PAPER_TOML: &str = include_str!("../../../configs/paper.toml");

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

/// Per-carrier observation options of the environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationConfig {
    pub scale: ObsScale,
    pub heading: bool,
    pub demands_nearby: bool,
    pub field_noise: f64,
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
    pub observation: ObservationConfig,
    pub reward: RewardConfig,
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

/// Turn dotted-key overrides into a nested table.
pub fn overrides_table<I: IntoIterator<Item = (String, toml::Value)>>(items: I) -> toml::Table {
    let mut table = toml::Table::new();
    for (key, value) in items {
        let mut parts: Vec<&str> = key.split('.').collect();
        let last = parts.pop().unwrap_or_default().to_string();
        let mut node = &mut table;
        for part in parts {
            node = node
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("override path is a table");
        }
        node.insert(last, value);
    }
    table
}

/// Read a TOML file into a table, with the file named in any error.
pub fn read_toml(path: &Path) -> Result<toml::Table> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    text.parse::<toml::Table>().map_err(|e| Error::config(format!("{}: {e}", path.display())))
}

impl Config {
    /// Build a config from overrides merged over the paper defaults, then validate it.
    pub fn from_table(overrides: toml::Table) -> Result<Config> {
        let mut table: toml::Table = PAPER_TOML.parse().expect("embedded paper.toml parses");
        merge_tables(&mut table, overrides);
        let de = toml::Value::Table(table);
        let cfg: Config = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            if path == "." || path.is_empty() {
                Error::config(e.into_inner().to_string())
            } else {
                Error::config(format!("key `{path}`: {}", e.into_inner()))
            }
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Load a config file (overrides over the paper defaults) plus further overrides.
    pub fn load(path: Option<&Path>, overrides: toml::Table) -> Result<Config> {
        let mut table = match path {
            Some(p) => read_toml(p)?,
            None => toml::Table::new(),
        };
        merge_tables(&mut table, overrides);
        Config::from_table(table).map_err(|e| match (e, path) {
            (Error::Config(m), Some(p)) => Error::config(format!("{}: {m}", p.display())),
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
        let unit = |key: &str, v: f64| check((0.0..=1.0).contains(&v), key, v, "a value in [0, 1]");
        let nonneg = |key: &str, v: f64| check(v.is_finite() && v >= 0.0, key, v, "a finite value >= 0");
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
            self.sidestep_deg,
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
        for (k, v) in [
            ("reward.work", self.reward.work),
            ("reward.completion", self.reward.completion),
            ("reward.miss", self.reward.miss),
            ("reward.energy", self.reward.energy),
        ] {
            check(v.is_finite(), k, v, "a finite number")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_spec_section_2() {
        let c = Config::default();
        assert_eq!((c.world_width, c.world_height), (33, 33));
        assert_eq!((c.diff_de, c.decay_de, c.leak_de, c.de_cap), (0.2, 0.02, 0.01, 25.0));
        assert_eq!((c.diff_hz, c.decay_hz, c.hz_source), (0.05, 0.01, 12.0));
        assert_eq!((c.s0, c.alpha, c.u_growth, c.u_max, c.beacon_bonus), (1.0, 0.3, 0.05, 10.0, 4.0));
        assert_eq!((c.kappa, c.crowd_penalty, c.tie_noise), (0.5, 0.15, 0.01));
        assert_eq!((c.separation_radius, c.sidestep_deg, c.wander_prob), (0.8, 30.0, 0.1));
        assert_eq!((c.service_rate, c.service_radius), (1.0, 2.0));
        assert_eq!((c.required_time_base, c.required_time_spread, c.miss_cutoff), (60, 60, 700));
        assert_eq!((c.num_carriers, c.p_new_de, c.max_active_des, c.initial_des), (25, 0.03, 30, 2));
        assert_eq!((c.hazard, c.initial_hazard_share, c.p_hazard_change, c.hazard_gap_share), (0.2, 0.6, 0.02, 0.05));
        assert_eq!((c.max_ticks, c.de_quota), (5000, 300));
        assert_eq!(c.diffusion, Diffusion::Moore8);
        assert_eq!(c.run_end, RunEnd::Report);
    }

    fn err_of(over: &str) -> String {
        let t: toml::Table = over.parse().unwrap();
        Config::from_table(t).unwrap_err().to_string()
    }

    #[test]
    fn unknown_key_is_named() {
        let e = err_of("kapa = 1.0");
        assert!(e.contains("kapa") && e.contains("kappa"), "{e}");
    }

    #[test]
    fn wrong_type_names_key() {
        let e = err_of("kappa = \"high\"");
        assert!(e.contains("kappa") && e.contains("f64"), "{e}");
    }

    #[test]
    fn out_of_range_names_key_value_and_range() {
        let e = err_of("p_new_de = 1.5");
        assert!(e.contains("p_new_de") && e.contains("1.5") && e.contains("[0, 1]"), "{e}");
        assert!(err_of("world_width = 2").contains("world_width"));
        assert!(err_of("service_radius = -1.0").contains("service_radius"));
        assert!(err_of("num_carriers = 5000").contains("num_carriers"));
        assert!(err_of("[reward]\nteam = 3").contains("reward.team"));
        assert!(err_of("required_time_base = 4294967295").contains("required_time_spread"));
    }

    #[test]
    fn overrides_parse_values_and_dotted_keys() {
        let (k, v) = parse_override("kappa=1.2").unwrap();
        assert_eq!((k.as_str(), v.as_float()), ("kappa", Some(1.2)));
        let (_, v) = parse_override("diffusion=vonneumann4").unwrap();
        assert_eq!(v.as_str(), Some("vonneumann4"));
        let t = overrides_table([parse_override("reward.team=true").unwrap()]);
        let c = Config::from_table(t).unwrap();
        assert!(c.reward.team);
        assert!(parse_override("kappa").is_err());
    }

    #[test]
    fn toml_round_trip() {
        let c = Config::default();
        let t: toml::Table = c.to_toml().parse().unwrap();
        assert_eq!(Config::from_table(t).unwrap(), c);
    }
}

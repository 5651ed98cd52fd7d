//! Parameter sweeps: a grid of settings x seeds, run in parallel, written to CSV as
//! runs finish, resumable, and sorted into grid order once complete.

use crate::config::{merge_tables, read_toml, Config};
use crate::error::{Error, Result};
use crate::runner::run_parallel;
use crate::sim::Summary;
use std::collections::HashSet;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The parameter columns every sweep CSV starts with.
pub const PARAM_COLUMNS: [&str; 4] = ["num_carriers", "p_new_de", "hazard", "kappa"];
/// Count columns after `seed`.
pub const COUNT_COLUMNS: [&str; 4] = ["ticks", "spawned", "served", "missed"];

/// The most runs one sweep may have. A finished sweep is sorted into grid order in
/// memory (about 150 bytes a row), so this keeps that step within a few GB; split a
/// larger study into several sweep files.
pub const MAX_RUNS: u128 = 10_000_000;

/// Err naming the cap when `runs` exceed [`MAX_RUNS`].
pub fn check_run_count(runs: u128) -> Result<()> {
    if runs > MAX_RUNS {
        return Err(Error::config(format!(
            "{runs} runs is more than one sweep may have ({MAX_RUNS}); use fewer seeds or grid values, or split it into several sweeps"
        )));
    }
    Ok(())
}

/// A sweep: base overrides, a grid and seeds.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// Overrides over the paper defaults shared by every setting.
    pub base: toml::Table,
    /// Swept keys (dotted for nested tables) and their values, in file order.
    pub grid: Vec<(String, Vec<toml::Value>)>,
    pub seeds: Vec<u64>,
    /// The files it was read from (the sweep file and its `base`), which its output must
    /// not be ([`SweepFile::open`] refuses that: the sweep would overwrite its own file).
    pub inputs: Vec<PathBuf>,
}

/// One setting of the grid.
#[derive(Debug, Clone)]
pub struct Setting {
    pub config: Config,
    /// Values of the swept keys, in grid order.
    pub values: Vec<toml::Value>,
}

/// `count` consecutive seeds from `start`, refused before allocating when too many.
pub fn seed_range(start: u64, count: u64) -> Result<Vec<u64>> {
    if count == 0 {
        return Err(Error::config("seeds: expected at least 1"));
    }
    check_run_count(count as u128)?;
    let end = start.checked_add(count - 1).ok_or_else(|| {
        Error::config(format!("seeds: {count} seeds from {start} go past the largest seed, {}", u64::MAX))
    })?;
    Ok((start..=end).collect())
}

impl SweepSpec {
    /// Read a sweep file: a `[sweep]` table with `seeds` (a count, from `seed_start`,
    /// default 1, or a list), optional `base` (a config file, relative to this one) and
    /// `[sweep.grid]` (key = list of values); every other key overrides the config.
    pub fn load(path: &Path) -> Result<SweepSpec> {
        let table = read_toml(path)?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut spec = Self::from_table(table, &dir).map_err(|e| match e {
            Error::Config(m) => Error::config(format!("{}: {m}", path.display())),
            e => e,
        })?;
        spec.inputs.insert(0, path.to_path_buf());
        Ok(spec)
    }

    /// A sweep from a parsed sweep table (what [`SweepSpec::load`] reads); `base` paths
    /// are relative to `dir`.
    pub fn from_table(mut table: toml::Table, dir: &Path) -> Result<SweepSpec> {
        let named = |m: &dyn std::fmt::Display| Error::config(m.to_string());
        let sweep = match table.remove("sweep") {
            Some(toml::Value::Table(t)) => t,
            Some(_) => return Err(named(&"`sweep` must be a table")),
            None => return Err(named(&"no [sweep] table (a sweep file needs [sweep] and [sweep.grid])")),
        };
        let mut base = toml::Table::new();
        let mut inputs = Vec::new();
        for (key, value) in &sweep {
            match key.as_str() {
                "base" => {
                    let rel = value.as_str().ok_or_else(|| named(&"`sweep.base` must be a path string"))?;
                    let path = dir.join(rel);
                    base = read_toml(&path).map_err(|e| match e {
                        Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => named(&format!(
                            "`sweep.base` = \"{rel}\": no such file ({}); expected a config TOML, relative to the sweep file",
                            path.display()
                        )),
                        e => e,
                    })?;
                    crate::scenario::resolve_files(&mut base, path.parent().unwrap_or(Path::new(".")));
                    inputs.push(path);
                }
                "seeds" | "seed_start" | "grid" => {}
                other => {
                    return Err(named(&format!(
                        "unknown key `sweep.{other}`; expected one of `base`, `seeds`, `seed_start`, `grid`"
                    )))
                }
            }
        }
        crate::scenario::resolve_files(&mut table, dir);
        merge_tables(&mut base, table);
        let seed_start = match sweep.get("seed_start") {
            None => 1,
            Some(v) => v
                .as_integer()
                .filter(|&s| s >= 0)
                .ok_or_else(|| named(&"`sweep.seed_start` must be an integer >= 0"))? as u64,
        };
        let seeds = match sweep.get("seeds") {
            None => seed_range(seed_start, 10)?,
            Some(toml::Value::Integer(n)) if *n >= 1 => seed_range(seed_start, *n as u64).map_err(|e| match e {
                Error::Config(m) => named(&format!("`sweep.seeds` = {n}: {m}")),
                e => e,
            })?,
            Some(toml::Value::Array(a)) if a.is_empty() => {
                return Err(named(&"`sweep.seeds` is an empty list: a sweep needs at least one seed"))
            }
            Some(toml::Value::Array(a)) => {
                check_run_count(a.len() as u128)?;
                let seeds = a
                    .iter()
                    .map(|v| v.as_integer().filter(|&s| s >= 0).map(|s| s as u64))
                    .collect::<Option<Vec<u64>>>()
                    .ok_or_else(|| named(&"`sweep.seeds` list must hold integers >= 0"))?;
                if let Some(d) = first_duplicate(seeds.iter().map(|s| s.to_string())) {
                    return Err(named(&format!("`sweep.seeds` lists seed {d} twice (it would give duplicate rows)")));
                }
                seeds
            }
            Some(v) => return Err(named(&format!("`sweep.seeds` = {v}: expected a count >= 1 or a list of seeds"))),
        };
        let mut grid = Vec::new();
        match sweep.get("grid") {
            Some(toml::Value::Table(g)) => flatten_grid("", g, &mut grid).map_err(|m| named(&m))?,
            None => {}
            Some(_) => return Err(named(&"`sweep.grid` must be a table of lists")),
        }
        for (key, values) in &grid {
            if let Some(d) = first_duplicate(values.iter().map(format_value)) {
                return Err(named(&format!("`sweep.grid.{key}` lists {d} twice (it would give duplicate rows)")));
            }
        }
        let spec = SweepSpec { base, grid, seeds, inputs };
        check_run_count(spec.num_settings() * spec.seeds.len() as u128)?;
        spec.settings()?;
        Ok(spec)
    }

    /// Replace the seeds by `count` seeds from the first one (the CLI's `--seeds N`).
    pub fn with_seed_count(mut self, count: u64) -> Result<SweepSpec> {
        let start = self.seeds.first().copied().unwrap_or(1);
        self.seeds = seed_range(start, count)?;
        check_run_count(self.num_settings() * self.seeds.len() as u128)?;
        Ok(self)
    }

    /// Lay `overrides` (a table of config keys, the CLI's `--set`) over every setting's
    /// base. A swept key is refused: the grid sets it in each setting.
    pub fn with_overrides(mut self, overrides: toml::Table) -> Result<SweepSpec> {
        let mut keys = Vec::new();
        dotted_keys("", &overrides, &mut keys);
        for key in &keys {
            if key.split('.').next() == Some("sweep") {
                return Err(Error::config(format!(
                    "override `{key}`: [sweep] is the sweep file's own table, not a config key \
                     (the seeds are the CLI's --seeds)"
                )));
            }
            let swept = self
                .grid
                .iter()
                .find(|(g, _)| g == key || g.starts_with(&format!("{key}.")) || key.starts_with(&format!("{g}.")));
            if let Some((g, _)) = swept {
                return Err(Error::config(format!(
                    "override `{key}`: `{g}` is swept by this sweep's grid, which sets it in each setting; \
                     expected a key outside [sweep.grid]"
                )));
            }
        }
        let mut base = self.base.clone();
        merge_tables(&mut base, overrides);
        // A base that holds by itself and fails with the overrides: the overrides are wrong
        // whatever the grid, so name them rather than the first setting.
        if let Err(Error::Config(m)) = Config::from_table(base.clone()) {
            if Config::from_table(self.base.clone()).is_ok() {
                return Err(Error::config(format!("override: {m}")));
            }
        }
        self.base = base;
        self.settings()?;
        Ok(self)
    }

    /// Number of settings of the grid (the product of the value counts).
    pub fn num_settings(&self) -> u128 {
        self.grid.iter().fold(1u128, |n, (_, v)| n.saturating_mul(v.len() as u128))
    }

    /// Number of runs: settings x seeds.
    pub fn num_runs(&self) -> u128 {
        self.num_settings() * self.seeds.len() as u128
    }

    /// Every setting of the grid, first key outermost; each config validated.
    pub fn settings(&self) -> Result<Vec<Setting>> {
        self.settings_iter().collect()
    }

    /// The settings one by one, in grid order (first key outermost).
    pub fn settings_iter(&self) -> impl Iterator<Item = Result<Setting>> + '_ {
        let n = self.num_settings() as usize;
        (0..n).map(move |mut i| {
            // Mixed-radix digits of i, last grid key fastest.
            let mut values = vec![toml::Value::Boolean(false); self.grid.len()];
            for (slot, (_, options)) in values.iter_mut().zip(&self.grid).rev() {
                *slot = options[i % options.len()].clone();
                i /= options.len();
            }
            let mut table = self.base.clone();
            let over =
                crate::config::overrides_table(self.grid.iter().map(|(k, _)| k.clone()).zip(values.iter().cloned()))?;
            merge_tables(&mut table, over);
            let config = Config::from_table(table).map_err(|e| match e {
                Error::Config(m) => Error::config(format!("setting {}: {m}", describe(&self.grid, &values))),
                e => e,
            })?;
            Ok(Setting { config, values })
        })
    }

    /// The CSV header: parameters, seed, counts, metrics, then other swept keys.
    pub fn columns(&self) -> Vec<String> {
        let mut cols: Vec<String> = PARAM_COLUMNS.iter().map(|s| s.to_string()).collect();
        cols.push("seed".into());
        cols.extend(COUNT_COLUMNS.iter().map(|s| s.to_string()));
        cols.extend(Summary::METRICS.iter().map(|s| s.to_string()));
        cols.extend(self.extra_keys());
        cols
    }

    fn extra_keys(&self) -> Vec<String> {
        self.grid.iter().map(|(k, _)| k.clone()).filter(|k| !PARAM_COLUMNS.contains(&k.as_str())).collect()
    }
}

fn describe(grid: &[(String, Vec<toml::Value>)], values: &[toml::Value]) -> String {
    grid.iter().zip(values).map(|((k, _), v)| format!("{k}={v}")).collect::<Vec<_>>().join(", ")
}

/// The dotted keys of a table's values (`reward.team`), nested tables walked.
fn dotted_keys(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in table {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(t) if !t.is_empty() => dotted_keys(&key, t, out),
            _ => out.push(key),
        }
    }
}

fn flatten_grid(
    prefix: &str,
    table: &toml::Table,
    out: &mut Vec<(String, Vec<toml::Value>)>,
) -> std::result::Result<(), String> {
    for (k, v) in table {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Array(a) if !a.is_empty() => out.push((key, a.clone())),
            toml::Value::Table(t) => flatten_grid(&key, t, out)?,
            _ => return Err(format!("`sweep.grid.{key}` must be a non-empty list of values")),
        }
    }
    Ok(())
}

/// A config value by (dotted) key, formatted for CSV.
pub fn config_value(config: &Config, key: &str) -> String {
    let mut v = toml::Value::try_from(config).expect("config serialises");
    for part in key.split('.') {
        v = match v.get(part) {
            Some(x) => x.clone(),
            None => return String::new(),
        };
    }
    format_value(&v)
}

/// Format a TOML value for a CSV cell (floats in Rust's shortest round-trip form).
pub fn format_value(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => format!("{f}"),
        other => other.to_string(),
    }
}

/// A summary as CSV cells for `columns` (the sweep's own columns, see [`SweepSpec::columns`]).
pub fn row_cells(config: &Config, seed: u64, s: &Summary, extra_keys: &[String]) -> Vec<String> {
    let mut cells: Vec<String> = PARAM_COLUMNS.iter().map(|k| config_value(config, k)).collect();
    cells.push(seed.to_string());
    cells.extend([s.ticks, s.spawned, s.served, s.missed].map(|v| v.to_string()));
    cells.extend(s.metric_values().map(|v| format!("{v}")));
    cells.extend(extra_keys.iter().map(|k| config_value(config, k)));
    cells
}

/// Options of [`run_sweep`].
#[derive(Debug, Clone)]
pub struct SweepOptions {
    pub out: PathBuf,
    pub jobs: usize,
    /// Keep the rows already in `out` (made by this same sweep) and run only the rest.
    pub resume: bool,
    /// Start over even if `out` already holds rows.
    pub force: bool,
}

/// What a sweep did.
#[derive(Debug, Clone, Default)]
pub struct SweepReport {
    pub total: usize,
    pub skipped: usize,
    pub written: usize,
    /// A last row cut short by an earlier interruption, dropped and run again.
    pub torn_rows_dropped: usize,
    /// Runs that failed, with their setting, seed and error.
    pub failures: Vec<String>,
    pub interrupted: bool,
}

impl SweepSpec {
    /// What identifies this sweep's rows: the core's version, the columns, the resolved
    /// config of the first setting (every other setting differs from it only in the
    /// grid's keys), the grid and the seeds, as a TOML document.
    pub fn description(&self) -> Result<String> {
        let first = self.settings_iter().next().transpose()?.map(|s| s.config);
        let mut doc = toml::Table::new();
        doc.insert("xsycon_core".into(), toml::Value::String(env!("CARGO_PKG_VERSION").into()));
        doc.insert("columns".into(), toml::Value::Array(self.columns().into_iter().map(toml::Value::String).collect()));
        let seeds = match self.seeds.as_slice() {
            [a, .., b]
                if (b - a) as usize + 1 == self.seeds.len() && self.seeds.windows(2).all(|w| w[1] == w[0] + 1) =>
            {
                format!("{a}..={b}")
            }
            s => format!("{s:?}"),
        };
        doc.insert("seeds".into(), toml::Value::String(seeds));
        let mut grid = toml::Table::new();
        for (k, v) in &self.grid {
            grid.insert(k.clone(), toml::Value::Array(v.clone()));
        }
        doc.insert("grid".into(), toml::Value::Table(grid));
        if let Some(c) = first {
            doc.insert("first_setting".into(), toml::Value::try_from(&c).expect("config serialises"));
        }
        Ok(toml::to_string(&doc).expect("description serialises"))
    }
}

/// Run a sweep on local threads, writing each row as its run finishes (flushed, so an
/// interrupted sweep keeps every finished row); see [`SweepFile`] for what happens to an
/// existing `out`, resumes and the final sort (the same for every executor: threads
/// here, Ray tasks from Python). `progress(done, total)` is called after each run and
/// on idle; returning `Break` stops the sweep (as Ctrl-C does).
pub fn run_sweep(
    spec: &SweepSpec,
    opts: &SweepOptions,
    mut progress: impl FnMut(usize, usize) -> ControlFlow<()>,
) -> Result<SweepReport> {
    let plan = Arc::new(SweepPlan::new(spec)?);
    let mut file = SweepFile::open(plan.clone(), opts)?;
    let todo = file.todo().to_vec();
    let mut write_error: Option<Error> = None;
    let task = |k: usize| plan.task(todo[k]);
    let result = run_parallel(todo.len(), opts.jobs, task, |event| {
        if let Some((k, r)) = event {
            if let Err(e) = file.record(todo[k], r) {
                write_error = Some(e);
                return ControlFlow::Break(());
            }
        }
        progress(file.done(), file.total())
    });
    if let Some(e) = write_error {
        return Err(e);
    }
    let interrupted = match result {
        Err(Error::Interrupted) => true,
        Err(e) => return Err(e),
        Ok(()) => false,
    };
    file.finish(interrupted)
}

fn first_duplicate(items: impl Iterator<Item = String>) -> Option<String> {
    let mut seen = HashSet::new();
    items.into_iter().find(|x| !seen.insert(x.clone()))
}

mod file;
pub use file::{fingerprint_path, SweepFile, SweepPlan};

#[cfg(test)]
mod tests;

//! Parameter sweeps: a grid of settings x seeds, run in parallel, written to CSV as
//! runs finish, resumable, and sorted into grid order once complete.

use crate::config::{merge_tables, read_toml, Config};
use crate::error::{Error, Result};
use crate::runner::{run_parallel, RunTask};
use crate::sim::Summary;
use std::collections::HashSet;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// The parameter columns every sweep CSV starts with.
pub const PARAM_COLUMNS: [&str; 4] = ["num_carriers", "p_new_de", "hazard", "kappa"];
/// Count columns after `seed`.
pub const COUNT_COLUMNS: [&str; 4] = ["ticks", "spawned", "served", "missed"];

/// A sweep: base overrides, a grid and seeds.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// Overrides over the paper defaults shared by every setting.
    pub base: toml::Table,
    /// Swept keys (dotted for nested tables) and their values, in file order.
    pub grid: Vec<(String, Vec<toml::Value>)>,
    pub seeds: Vec<u64>,
}

/// One setting of the grid.
#[derive(Debug, Clone)]
pub struct Setting {
    pub config: Config,
    /// Values of the swept keys, in grid order.
    pub values: Vec<toml::Value>,
}

impl SweepSpec {
    /// Read a sweep file: a `[sweep]` table with `seeds` (a count, from `seed_start`,
    /// default 1, or a list), optional `base` (a config file, relative to this one) and
    /// `[sweep.grid]` (key = list of values); every other key overrides the config.
    pub fn load(path: &Path) -> Result<SweepSpec> {
        let mut table = read_toml(path)?;
        let named = |m: String| Error::config(format!("{}: {m}", path.display()));
        let sweep = match table.remove("sweep") {
            Some(toml::Value::Table(t)) => t,
            Some(_) => return Err(named("`sweep` must be a table".into())),
            None => return Err(named("no [sweep] table (a sweep file needs [sweep] and [sweep.grid])".into())),
        };
        let mut base = toml::Table::new();
        for (key, value) in &sweep {
            match key.as_str() {
                "base" => {
                    let rel = value.as_str().ok_or_else(|| named("`sweep.base` must be a path string".into()))?;
                    let dir = path.parent().unwrap_or(Path::new("."));
                    base = read_toml(&dir.join(rel))?;
                }
                "seeds" | "seed_start" | "grid" => {}
                other => {
                    return Err(named(format!(
                        "unknown key `sweep.{other}`; expected one of `base`, `seeds`, `seed_start`, `grid`"
                    )))
                }
            }
        }
        merge_tables(&mut base, table);
        let seed_start = match sweep.get("seed_start") {
            None => 1,
            Some(v) => {
                v.as_integer()
                    .filter(|&s| s >= 0)
                    .ok_or_else(|| named("`sweep.seed_start` must be an integer >= 0".into()))? as u64
            }
        };
        let seeds = match sweep.get("seeds") {
            None => (seed_start..seed_start + 10).collect(),
            Some(toml::Value::Integer(n)) if *n >= 1 => (seed_start..seed_start + *n as u64).collect(),
            Some(toml::Value::Array(a)) => a
                .iter()
                .map(|v| v.as_integer().filter(|&s| s >= 0).map(|s| s as u64))
                .collect::<Option<Vec<u64>>>()
                .ok_or_else(|| named("`sweep.seeds` list must hold integers >= 0".into()))?,
            Some(_) => return Err(named("`sweep.seeds` must be a count >= 1 or a list of seeds".into())),
        };
        let mut grid = Vec::new();
        match sweep.get("grid") {
            Some(toml::Value::Table(g)) => {
                flatten_grid("", g, &mut grid).map_err(named)?;
            }
            None => {}
            Some(_) => return Err(named("`sweep.grid` must be a table of lists".into())),
        }
        let spec = SweepSpec { base, grid, seeds };
        spec.settings().map_err(|e| match e {
            Error::Config(m) => named(m),
            e => e,
        })?;
        Ok(spec)
    }

    /// Every setting of the grid, first key outermost; each config validated.
    pub fn settings(&self) -> Result<Vec<Setting>> {
        let mut combos: Vec<Vec<toml::Value>> = vec![Vec::new()];
        for (_, values) in &self.grid {
            combos = combos
                .into_iter()
                .flat_map(|prefix| {
                    values.iter().map(move |v| {
                        let mut c = prefix.clone();
                        c.push(v.clone());
                        c
                    })
                })
                .collect();
        }
        combos
            .into_iter()
            .map(|values| {
                let mut table = self.base.clone();
                let over = crate::config::overrides_table(
                    self.grid.iter().map(|(k, _)| k.clone()).zip(values.iter().cloned()),
                );
                merge_tables(&mut table, over);
                let config = Config::from_table(table).map_err(|e| match e {
                    Error::Config(m) => Error::config(format!("setting {}: {m}", describe(&self.grid, &values))),
                    e => e,
                })?;
                Ok(Setting { config, values })
            })
            .collect()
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
    pub resume: bool,
}

/// What a sweep did.
#[derive(Debug, Clone, Default)]
pub struct SweepReport {
    pub total: usize,
    pub skipped: usize,
    pub written: usize,
    /// Runs that failed, with their setting, seed and error.
    pub failures: Vec<String>,
    pub interrupted: bool,
}

/// Run a sweep, writing each row as its run finishes (flushed, so an interrupted sweep
/// keeps every finished row). With `resume`, rows already in `out` are kept and their
/// runs skipped. Once every run is in, the file is rewritten in grid order, so the same
/// sweep gives the same file whatever `jobs` is. `progress(done, total)` is called after
/// each run and on idle; returning `Break` stops the sweep (as Ctrl-C does).
pub fn run_sweep(
    spec: &SweepSpec,
    opts: &SweepOptions,
    mut progress: impl FnMut(usize, usize) -> ControlFlow<()>,
) -> Result<SweepReport> {
    let settings = spec.settings()?;
    let columns = spec.columns();
    let extra = spec.extra_keys();
    let mut tasks = Vec::new();
    let mut keys = Vec::new();
    for s in &settings {
        for &seed in &spec.seeds {
            let cells = row_cells(&s.config, seed, &Summary::empty(), &extra);
            keys.push(row_key(&cells, columns.len()));
            tasks.push(RunTask { config: s.config.clone(), seed });
        }
    }
    let out = &opts.out;
    let mut done_keys: HashSet<String> = HashSet::new();
    let mut kept_rows: Vec<Vec<String>> = Vec::new();
    if opts.resume && out.exists() {
        kept_rows = read_rows(out, &columns)?;
        done_keys = kept_rows.iter().map(|r| row_key(r, columns.len())).collect();
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    // (Re)write the header and any rows kept from before, then append as runs finish.
    let file = std::fs::File::create(out).map_err(|e| Error::io(out, e))?;
    let mut writer = csv::Writer::from_writer(std::io::BufWriter::new(file));
    let csv_err = |e: csv::Error| Error::Table { path: out.display().to_string(), message: e.to_string() };
    writer.write_record(&columns).map_err(csv_err)?;
    for r in &kept_rows {
        writer.write_record(r).map_err(csv_err)?;
    }
    writer.flush().map_err(|e| Error::io(out, e))?;

    let todo: Vec<usize> = (0..tasks.len()).filter(|&i| !done_keys.contains(&keys[i])).collect();
    let todo_tasks: Vec<RunTask> = todo.iter().map(|&i| tasks[i].clone()).collect();
    let mut report = SweepReport { total: tasks.len(), skipped: tasks.len() - todo.len(), ..Default::default() };
    let mut done = report.skipped;
    let total = tasks.len();
    let mut write_error: Option<Error> = None;
    let result = run_parallel(&todo_tasks, opts.jobs, |event| {
        let Some((k, r)) = event else {
            return progress(done, total);
        };
        let t = &todo_tasks[k];
        done += 1;
        match r {
            Ok(summary) => {
                let cells = row_cells(&t.config, t.seed, &summary, &extra);
                let w = writer
                    .write_record(&cells)
                    .map_err(csv_err)
                    .and_then(|_| writer.flush().map_err(|e| Error::io(out, e)));
                if let Err(e) = w {
                    write_error = Some(e);
                    return ControlFlow::Break(());
                }
                report.written += 1;
            }
            Err(e) => {
                let s = &settings[todo[k] / spec.seeds.len()];
                report.failures.push(format!("{} seed={}: {e}", describe(&spec.grid, &s.values), t.seed));
            }
        }
        progress(done, total)
    });
    drop(writer);
    if let Some(e) = write_error {
        return Err(e);
    }
    match result {
        Err(Error::Interrupted) => report.interrupted = true,
        Err(e) => return Err(e),
        Ok(()) => {}
    }
    if !report.interrupted && report.failures.is_empty() {
        sort_rows_into_grid_order(out, &columns, &keys)?;
    }
    Ok(report)
}

fn row_key(cells: &[String], ncols: usize) -> String {
    // Parameters, seed and the extra swept columns identify a run.
    let n_fixed = PARAM_COLUMNS.len() + 1;
    let n_extra_start = n_fixed + COUNT_COLUMNS.len() + Summary::METRICS.len();
    let mut key: Vec<&str> = cells[..n_fixed].iter().map(|s| s.as_str()).collect();
    key.extend(cells[n_extra_start..ncols].iter().map(|s| s.as_str()));
    key.join("\u{1f}")
}

/// Read the complete rows of an existing sweep CSV whose header is `columns`; a last
/// line cut short by an interruption is dropped.
fn read_rows(path: &Path, columns: &[String]) -> Result<Vec<Vec<String>>> {
    let table_err = |m: String| Error::Table { path: path.display().to_string(), message: m };
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_path(path).map_err(|e| table_err(e.to_string()))?;
    let header: Vec<String> =
        reader.headers().map_err(|e| table_err(e.to_string()))?.iter().map(String::from).collect();
    if header != columns {
        return Err(table_err(format!("cannot resume: its columns {header:?} differ from this sweep's {columns:?}")));
    }
    let mut rows = Vec::new();
    for rec in reader.records() {
        match rec {
            Ok(r) if r.len() == columns.len() && r.iter().all(|c| !c.is_empty()) => {
                rows.push(r.iter().map(String::from).collect())
            }
            _ => {}
        }
    }
    Ok(rows)
}

fn sort_rows_into_grid_order(path: &Path, columns: &[String], keys: &[String]) -> Result<()> {
    let rows = read_rows(path, columns)?;
    let rank: std::collections::HashMap<&str, usize> = keys.iter().enumerate().map(|(i, k)| (k.as_str(), i)).collect();
    let mut ranked: Vec<(usize, Vec<String>)> = rows
        .into_iter()
        .map(|r| (rank.get(row_key(&r, columns.len()).as_str()).copied().unwrap_or(usize::MAX), r))
        .collect();
    ranked.sort_by_key(|(k, _)| *k);
    let tmp = path.with_extension("csv.tmp");
    {
        let mut w = csv::Writer::from_path(&tmp)
            .map_err(|e| Error::Table { path: tmp.display().to_string(), message: e.to_string() })?;
        let e = |e: csv::Error| Error::Table { path: tmp.display().to_string(), message: e.to_string() };
        w.write_record(columns).map_err(e)?;
        for (_, r) in &ranked {
            w.write_record(r).map_err(e)?;
        }
        w.flush().map_err(|x| Error::io(&tmp, x))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
    Ok(())
}

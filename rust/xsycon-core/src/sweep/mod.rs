//! Parameter sweeps: a grid of settings x seeds, run in parallel, written to CSV as
//! runs finish, resumable, and sorted into grid order once complete.

use crate::config::{merge_tables, read_toml, Config};
use crate::error::{Error, Result};
use crate::runner::{run_parallel, RunTask};
use crate::sim::Summary;
use std::collections::{HashMap, HashSet};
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
        Self::from_table(table, &dir).map_err(|e| match e {
            Error::Config(m) => Error::config(format!("{}: {m}", path.display())),
            e => e,
        })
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
        for (key, value) in &sweep {
            match key.as_str() {
                "base" => {
                    let rel = value.as_str().ok_or_else(|| named(&"`sweep.base` must be a path string"))?;
                    let path = dir.join(rel);
                    base = read_toml(&path)?;
                    crate::scenario::resolve_files(&mut base, path.parent().unwrap_or(Path::new(".")));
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
        let spec = SweepSpec { base, grid, seeds };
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
                crate::config::overrides_table(self.grid.iter().map(|(k, _)| k.clone()).zip(values.iter().cloned()));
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

/// The file beside a sweep's CSV that says which sweep made it: `runs.csv.sweep.toml`.
pub fn fingerprint_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".sweep.toml");
    out.with_file_name(name)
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

/// The runs of a sweep: settings (configs) x seeds, run `i` being setting `i / seeds`
/// with seed `seeds[i % seeds]`, in grid order.
#[derive(Debug)]
pub struct SweepPlan {
    settings: Vec<Setting>,
    seeds: Vec<u64>,
    grid: Vec<(String, Vec<toml::Value>)>,
    columns: Vec<String>,
    extra: Vec<String>,
    description: String,
    index: RunIndex,
}

impl SweepPlan {
    pub fn new(spec: &SweepSpec) -> Result<SweepPlan> {
        let settings = spec.settings()?;
        let extra = spec.extra_keys();
        let index = RunIndex::new(spec, &settings, &extra);
        Ok(SweepPlan {
            columns: spec.columns(),
            description: spec.description()?,
            seeds: spec.seeds.clone(),
            grid: spec.grid.clone(),
            settings,
            extra,
            index,
        })
    }

    /// Number of runs.
    pub fn total(&self) -> usize {
        self.settings.len() * self.seeds.len()
    }

    /// Run `i`: its config and seed.
    pub fn task(&self, i: usize) -> RunTask<'_> {
        let per = self.seeds.len();
        RunTask { config: &self.settings[i / per].config, seed: self.seeds[i % per] }
    }

    /// Run `i` described for a person: its swept values and seed.
    pub fn describe(&self, i: usize) -> String {
        self.describe_run(i)
    }

    /// The CSV header.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    fn describe_run(&self, i: usize) -> String {
        let per = self.seeds.len();
        format!("{} seed={}", describe(&self.grid, &self.settings[i / per].values), self.seeds[i % per])
    }
}

/// A sweep's output file while the sweep runs. Beside `out` a fingerprint file records
/// which sweep made it. `out` must not hold rows already unless `resume` (then its rows
/// are kept, never rewritten, and their runs skipped; a different sweep's file is
/// refused, and a last row cut short by an interruption is dropped and run again) or
/// `force` (start over). [`SweepFile::record`] appends a finished run's row (flushed);
/// once every run is in, [`SweepFile::finish`] rewrites the file in grid order (to a
/// temporary file, then renamed), so the same sweep gives the same file whatever ran it.
pub struct SweepFile {
    plan: Arc<SweepPlan>,
    out: PathBuf,
    writer: csv::Writer<std::io::BufWriter<std::fs::File>>,
    todo: Vec<usize>,
    recorded: Vec<bool>,
    report: SweepReport,
}

impl SweepFile {
    pub fn open(plan: Arc<SweepPlan>, opts: &SweepOptions) -> Result<SweepFile> {
        let total = plan.total();
        let columns = &plan.columns;
        let out = &opts.out;
        let meta_path = fingerprint_path(out);
        let table_err = |m: String| Error::Table { path: out.display().to_string(), message: m };
        let mut done = vec![false; total];
        let mut report = SweepReport { total, ..Default::default() };
        // A file "holds rows" past its header line; a header alone (a sweep stopped before
        // its first run finished) is nothing to keep.
        let existing = holds_rows(out);
        let append = existing && opts.resume && !opts.force;
        if existing && !opts.resume && !opts.force {
            return Err(table_err(
                "already exists; pass --resume to finish it (keeping its rows) or --force to overwrite it".into(),
            ));
        }
        if append {
            match std::fs::read_to_string(&meta_path) {
                Ok(previous) if previous == plan.description => {}
                Ok(previous) => {
                    return Err(table_err(format!(
                        "cannot resume: it was made by a different sweep ({}); rerun with --force to start over",
                        describe_difference(&previous, &plan.description)
                    )))
                }
                Err(_) => {
                    return Err(table_err(format!(
                        "cannot resume: {} is missing, so which sweep made this file is unknown; rerun with --force to start over",
                        meta_path.display()
                    )))
                }
            }
            let (rows, torn) = read_rows(out, columns)?;
            report.torn_rows_dropped = torn;
            for (line, r) in rows.iter().enumerate() {
                let k = plan
                    .index
                    .rank(r)
                    .ok_or_else(|| table_err(format!("cannot resume: row {} is not a run of this sweep", line + 2)))?;
                if done[k] {
                    return Err(table_err(format!("cannot resume: row {} repeats an earlier run", line + 2)));
                }
                done[k] = true;
                report.skipped += 1;
            }
        }
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        if !append {
            write_atomically(&meta_path, plan.description.as_bytes())?;
        }
        let file = if append {
            std::fs::OpenOptions::new().append(true).open(out).map_err(|e| Error::io(out, e))?
        } else {
            std::fs::File::create(out).map_err(|e| Error::io(out, e))?
        };
        let mut writer = csv::WriterBuilder::new().has_headers(false).from_writer(std::io::BufWriter::new(file));
        if !append {
            writer.write_record(columns).map_err(|e| csv_error(out, e))?;
            writer.flush().map_err(|e| Error::io(out, e))?;
        }
        let todo: Vec<usize> = (0..total).filter(|&i| !done[i]).collect();
        Ok(SweepFile { plan, out: out.clone(), writer, todo, recorded: done, report })
    }

    /// The runs still to do, in grid order.
    pub fn todo(&self) -> &[usize] {
        &self.todo
    }

    /// Runs recorded so far (kept from before, written, or failed).
    pub fn done(&self) -> usize {
        self.report.skipped + self.report.written + self.report.failures.len()
    }

    pub fn total(&self) -> usize {
        self.report.total
    }

    /// Record run `i`'s result: its row, appended and flushed, or its failure. A run
    /// recorded twice (a retried task that finished twice) is kept once.
    pub fn record(&mut self, i: usize, result: Result<Summary>) -> Result<()> {
        if i >= self.recorded.len() {
            return Err(Error::Input(format!("run {i}: the sweep has {} runs", self.recorded.len())));
        }
        if self.recorded[i] {
            return Ok(());
        }
        self.recorded[i] = true;
        match result {
            Ok(summary) => {
                let t = self.plan.task(i);
                let cells = row_cells(t.config, t.seed, &summary, &self.plan.extra);
                self.writer.write_record(&cells).map_err(|e| csv_error(&self.out, e))?;
                self.writer.flush().map_err(|e| Error::io(&self.out, e))?;
                self.report.written += 1;
            }
            Err(e) => self.report.failures.push(format!("{}: {e}", self.plan.describe_run(i))),
        }
        Ok(())
    }

    /// Close the file; when every run is in, rewrite it in grid order.
    pub fn finish(self, interrupted: bool) -> Result<SweepReport> {
        let SweepFile { plan, out, writer, mut report, recorded, .. } = self;
        drop(writer);
        report.interrupted = interrupted;
        if !interrupted && report.failures.is_empty() && recorded.iter().all(|&r| r) {
            sort_rows_into_grid_order(&out, &plan.columns, &plan.index)?;
        }
        Ok(report)
    }
}

fn holds_rows(path: &Path) -> bool {
    use std::io::BufRead;
    match std::fs::File::open(path) {
        Ok(f) => {
            std::io::BufReader::new(f).lines().take(2).filter(|l| l.as_ref().is_ok_and(|l| !l.is_empty())).count() >= 2
        }
        Err(_) => false,
    }
}

fn csv_error(path: &Path, e: csv::Error) -> Error {
    Error::Table { path: path.display().to_string(), message: e.to_string() }
}

/// Which run of the sweep a row is: (setting, seed) from its key cells.
#[derive(Debug)]
struct RunIndex {
    setting_of: HashMap<String, usize>,
    seed_of: HashMap<u64, usize>,
    per: usize,
}

impl RunIndex {
    fn new(spec: &SweepSpec, settings: &[Setting], extra: &[String]) -> RunIndex {
        let setting_of = settings
            .iter()
            .enumerate()
            .map(|(i, s)| (setting_key(&row_cells(&s.config, 0, &Summary::empty(), extra)), i))
            .collect();
        let seed_of = spec.seeds.iter().enumerate().map(|(i, &s)| (s, i)).collect();
        RunIndex { setting_of, seed_of, per: spec.seeds.len() }
    }

    /// The row's place in grid order (setting-major, then seed), if it is a run of this sweep.
    fn rank(&self, cells: &[String]) -> Option<usize> {
        let setting = *self.setting_of.get(&setting_key(cells))?;
        let seed: u64 = cells.get(PARAM_COLUMNS.len())?.parse().ok()?;
        Some(setting * self.per + *self.seed_of.get(&seed)?)
    }
}

/// The cells that identify a row's setting: the parameters and the extra swept columns.
fn setting_key(cells: &[String]) -> String {
    let n_extra_start = PARAM_COLUMNS.len() + 1 + COUNT_COLUMNS.len() + Summary::METRICS.len();
    let mut key: Vec<&str> = cells[..PARAM_COLUMNS.len()].iter().map(|s| s.as_str()).collect();
    key.extend(cells[n_extra_start.min(cells.len())..].iter().map(|s| s.as_str()));
    key.join("\u{1f}")
}

fn first_duplicate(items: impl Iterator<Item = String>) -> Option<String> {
    let mut seen = HashSet::new();
    items.into_iter().find(|x| !seen.insert(x.clone()))
}

/// The first line where two fingerprint documents differ, for the refusal message.
fn describe_difference(previous: &str, current: &str) -> String {
    let (a, b): (Vec<&str>, Vec<&str>) = (previous.lines().collect(), current.lines().collect());
    for i in 0..a.len().max(b.len()) {
        let (x, y) = (a.get(i).copied().unwrap_or(""), b.get(i).copied().unwrap_or(""));
        if x != y {
            return format!("it has `{}`, this sweep has `{}`", x.trim(), y.trim());
        }
    }
    "its fingerprint differs".into()
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_os_string();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// Read the rows of an existing sweep CSV whose header is `columns`. A last line
/// without its newline was cut short by an interruption: it is cut off the file (so
/// appending continues on a clean line) and its run is done again; the count of such
/// rows is returned. Any other malformed row is an error: the file is not this
/// sweep's, or it was damaged, and resuming into it could hide that.
fn read_rows(path: &Path, columns: &[String]) -> Result<(Vec<Vec<String>>, usize)> {
    let table_err = |m: String| Error::Table { path: path.display().to_string(), message: m };
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let torn = usize::from(complete < bytes.len());
    if torn > 0 {
        let f = std::fs::OpenOptions::new().write(true).open(path).map_err(|e| Error::io(path, e))?;
        f.set_len(complete as u64).map_err(|e| Error::io(path, e))?;
    }
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(&bytes[..complete]);
    let header: Vec<String> =
        reader.headers().map_err(|e| table_err(e.to_string()))?.iter().map(String::from).collect();
    if header != columns {
        return Err(table_err(format!("cannot resume: its columns {header:?} differ from this sweep's {columns:?}")));
    }
    let mut rows = Vec::new();
    for (line, rec) in reader.records().enumerate() {
        let r = rec.map_err(|e| table_err(e.to_string()))?;
        if r.len() != columns.len() || r.iter().any(|c| c.is_empty()) {
            return Err(table_err(format!(
                "row {} has {} cells (some empty?), expected {}: the file is damaged; rerun with --force to start over",
                line + 2,
                r.len(),
                columns.len()
            )));
        }
        rows.push(r.iter().map(String::from).collect());
    }
    Ok((rows, torn))
}

fn sort_rows_into_grid_order(path: &Path, columns: &[String], index: &RunIndex) -> Result<()> {
    let (rows, _) = read_rows(path, columns)?;
    let mut ranked: Vec<(usize, Vec<String>)> =
        rows.into_iter().map(|r| (index.rank(&r).unwrap_or(usize::MAX), r)).collect();
    ranked.sort_by_key(|(k, _)| *k);
    let mut buf = Vec::new();
    {
        let mut w = csv::Writer::from_writer(&mut buf);
        let e = |e: csv::Error| Error::Table { path: path.display().to_string(), message: e.to_string() };
        w.write_record(columns).map_err(e)?;
        for (_, r) in &ranked {
            w.write_record(r).map_err(e)?;
        }
        w.flush().map_err(|x| Error::io(path, x))?;
    }
    write_atomically(path, &buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small, fast sweep file in a fresh temporary folder: 2 settings x 3 seeds.
    fn sweep_dir(name: &str, extra: &str) -> (PathBuf, PathBuf) {
        let dir = std::env::temp_dir().join(format!("xsycon-sweep-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let spec = dir.join("sweep.toml");
        std::fs::write(
            &spec,
            format!("max_ticks = 50\nnum_carriers = 5\n{extra}[sweep]\nseeds = 3\n[sweep.grid]\nkappa = [0.5, 1.6]\n"),
        )
        .unwrap();
        (spec, dir.join("runs.csv"))
    }

    fn run(spec: &Path, out: &Path, resume: bool, force: bool) -> Result<SweepReport> {
        let s = SweepSpec::load(spec)?;
        let opts = SweepOptions { out: out.to_path_buf(), jobs: 2, resume, force };
        run_sweep(&s, &opts, |_, _| ControlFlow::Continue(()))
    }

    fn err(text: &str) -> String {
        let dir = std::env::temp_dir();
        SweepSpec::from_table(text.parse().unwrap(), &dir).unwrap_err().to_string()
    }

    #[test]
    fn a_torn_last_row_is_dropped_and_run_again() {
        let (spec, out) = sweep_dir("torn", "");
        run(&spec, &out, false, false).unwrap();
        let full = std::fs::read(&out).unwrap();
        // Cut the file in the middle of the last row's last field, as a kill would.
        std::fs::write(&out, &full[..full.len() - 5]).unwrap();
        let r = run(&spec, &out, true, false).unwrap();
        assert_eq!((r.torn_rows_dropped, r.skipped, r.written), (1, 5, 1));
        assert_eq!(std::fs::read(&out).unwrap(), full, "resumed file equals the uninterrupted one");
    }

    #[test]
    fn resume_refuses_a_file_made_by_a_changed_sweep() {
        let (spec, out) = sweep_dir("changed", "");
        run(&spec, &out, false, false).unwrap();
        let before = std::fs::read(&out).unwrap();
        let (changed, _) = sweep_dir("changed2", "hazard = 0.1\n");
        std::fs::copy(&changed, &spec).unwrap();
        let e = run(&spec, &out, true, false).unwrap_err().to_string();
        assert!(e.contains("different sweep") && e.contains("hazard"), "{e}");
        assert_eq!(std::fs::read(&out).unwrap(), before, "a refused resume leaves the file alone");
    }

    #[test]
    fn an_existing_file_is_kept_unless_resume_or_force() {
        let (spec, out) = sweep_dir("exists", "");
        run(&spec, &out, false, false).unwrap();
        let before = std::fs::read(&out).unwrap();
        let e = run(&spec, &out, false, false).unwrap_err().to_string();
        assert!(e.contains("--resume") && e.contains("--force"), "{e}");
        assert_eq!(std::fs::read(&out).unwrap(), before);
        let r = run(&spec, &out, true, false).unwrap();
        assert_eq!((r.skipped, r.written), (6, 0));
        let r = run(&spec, &out, false, true).unwrap();
        assert_eq!((r.skipped, r.written), (0, 6));
        assert_eq!(std::fs::read(&out).unwrap(), before, "same sweep, same bytes");
    }

    #[test]
    fn a_header_alone_is_nothing_to_keep() {
        let (spec, out) = sweep_dir("header", "");
        let columns = SweepSpec::load(&spec).unwrap().columns().join(",");
        std::fs::write(&out, format!("{columns}\n")).unwrap();
        let r = run(&spec, &out, false, false).unwrap();
        assert_eq!(r.written, 6, "overwritten without --force: it held no rows");
    }

    #[test]
    fn a_damaged_middle_row_is_an_error_not_a_silent_skip() {
        let (spec, out) = sweep_dir("damaged", "");
        run(&spec, &out, false, false).unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        let mut lines: Vec<&str> = text.lines().collect();
        lines[2] = "0.5,1";
        std::fs::write(&out, lines.join("\n") + "\n").unwrap();
        let e = run(&spec, &out, true, false).unwrap_err().to_string();
        assert!(e.contains("row 3") && e.contains("damaged"), "{e}");
    }

    #[test]
    fn seeds_and_grids_are_checked_before_anything_is_allocated() {
        assert!(err("[sweep]\nseeds = []\n").contains("empty list"));
        assert!(err("[sweep]\nseeds = [1, 2, 1]\n").contains("seed 1 twice"));
        assert!(err("[sweep]\nseeds = 2\n[sweep.grid]\nkappa = [0.5, 0.50]\n").contains("twice"));
        assert!(err("[sweep]\nseeds = 9223372036854775807\n").contains("more than one sweep may have"));
        let e = err("[sweep]\nseeds = 5000000\n[sweep.grid]\nkappa = [0.5, 0.8, 1.2, 1.6]\n");
        assert!(e.contains("20000000 runs"), "{}", &e[..e.len().min(300)]);
        let spec = SweepSpec::from_table("[sweep]\nseeds = 2\n".parse().unwrap(), &std::env::temp_dir()).unwrap();
        assert!(spec.clone().with_seed_count(1_000_000_000_000).is_err());
        assert!(spec.clone().with_seed_count(0).is_err());
        assert_eq!(spec.with_seed_count(4).unwrap().seeds, vec![1, 2, 3, 4]);
        let e = seed_range(u64::MAX, 2).unwrap_err().to_string();
        assert!(e.contains("largest seed"), "{e}");
    }
}

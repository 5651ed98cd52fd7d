//! A sweep's plan of runs and its output file: the fingerprint beside the CSV, one sweep
//! at a time on a file, refusal of an existing file, resume, torn rows, append-only rows
//! and the final sort into grid order (the same rules for every executor).

use super::{describe, row_cells, Setting, SweepOptions, SweepReport, SweepSpec, COUNT_COLUMNS, PARAM_COLUMNS};
use crate::error::{Error, Result};
use crate::runner::RunTask;
use crate::sim::Summary;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The file beside a sweep's CSV that says which sweep made it: `runs.csv.sweep.toml`.
pub fn fingerprint_path(out: &Path) -> PathBuf {
    beside(out, ".sweep.toml")
}

/// The file beside a sweep's CSV that the sweep writing it holds locked: `runs.csv.lock`.
fn lock_path(out: &Path) -> PathBuf {
    beside(out, ".lock")
}

fn beside(out: &Path, suffix: &str) -> PathBuf {
    let mut name = out.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(suffix);
    out.with_file_name(name)
}

/// A sweep's hold on its output file. Two sweeps writing one CSV at once (the same command
/// in two terminals, or a resume while the first still runs) would interleave their rows
/// or truncate each other's, so the second is refused while the first holds this. The
/// lock is the operating system's (`flock`), released however its holder ends, so the
/// file a killed sweep leaves behind blocks nobody; a holder that is done removes it.
/// On a file system without locks the sweep runs without one.
#[derive(Debug)]
struct OutputLock {
    path: PathBuf,
    _file: std::fs::File,
}

impl OutputLock {
    fn acquire(out: &Path) -> Result<Option<OutputLock>> {
        let path = lock_path(out);
        loop {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
                .map_err(|e| Error::io(&path, e))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    return Err(Error::Table {
                        path: out.display().to_string(),
                        message: format!(
                            "another sweep is writing it now ({} is locked); wait for that one to end, or write to another --out",
                            lock_path_name(&path)
                        ),
                    })
                }
                Err(std::fs::TryLockError::Error(_)) => return Ok(None),
            }
            // A holder that ended removes the file before it lets go; if it did so between
            // this open and this lock, the lock is on a removed file, which another sweep
            // could create again and lock too: open the path again.
            if still_at(&file, &path) {
                return Ok(Some(OutputLock { path, _file: file }));
            }
        }
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked (the file closes after this), see `acquire`.
        let _ = std::fs::remove_file(&self.path);
    }
}

fn lock_path_name(path: &Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// Whether two metadata are of one file (device and inode): links and other spellings of
/// a path are the same file.
#[cfg(unix)]
fn same_identity(a: std::io::Result<std::fs::Metadata>, b: std::io::Result<std::fs::Metadata>) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (a, b) {
        (Ok(a), Ok(b)) => (a.dev(), a.ino()) == (b.dev(), b.ino()),
        _ => false,
    }
}

/// Whether `path` still names the open `file`.
#[cfg(unix)]
fn still_at(file: &std::fs::File, path: &Path) -> bool {
    same_identity(file.metadata(), std::fs::metadata(path))
}

#[cfg(not(unix))]
fn still_at(_file: &std::fs::File, path: &Path) -> bool {
    path.exists()
}

/// Whether `a` and `b` name the same existing file ([`same_identity`] on Unix).
#[cfg(unix)]
fn same_file(a: &Path, b: &Path) -> bool {
    same_identity(std::fs::metadata(a), std::fs::metadata(b))
}

#[cfg(not(unix))]
fn same_file(a: &Path, b: &Path) -> bool {
    matches!((a.canonicalize(), b.canonicalize()), (Ok(a), Ok(b)) if a == b)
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
    /// The files the sweep was read from ([`SweepSpec::inputs`]).
    inputs: Vec<PathBuf>,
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
            inputs: spec.inputs.clone(),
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
    /// Held until the file is finished or dropped.
    lock: Option<OutputLock>,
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
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        // The CSV is rewritten by a rename when the sweep is done, which would replace a
        // device such as /dev/null with a file, and reading one for rows may never end
        // (/dev/zero, /dev/full): only a regular file, or none yet, is an output.
        if let Ok(m) = std::fs::metadata(out) {
            if !m.is_file() {
                return Err(table_err(format!(
                    "is {}, not a file; expected the path of a CSV file to write (it may not exist yet)",
                    if m.is_dir() { "a folder" } else { "a device or other special file" }
                )));
            }
        }
        // `--out` naming the sweep file (or its base) would overwrite it, and its
        // fingerprint beside `out` likewise.
        for input in &plan.inputs {
            if same_file(out, input) {
                return Err(table_err(format!(
                    "is the file this sweep is read from ({}); expected another file for its rows",
                    input.display()
                )));
            }
            if same_file(&meta_path, input) {
                return Err(table_err(format!(
                    "its fingerprint beside it, {}, is the file this sweep is read from ({}); expected another --out",
                    meta_path.display(),
                    input.display()
                )));
            }
        }
        let lock = OutputLock::acquire(out)?;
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
        Ok(SweepFile { plan, out: out.clone(), writer, todo, recorded: done, report, lock })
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
        let SweepFile { plan, out, writer, mut report, recorded, lock, .. } = self;
        drop(writer);
        report.interrupted = interrupted;
        if !interrupted && report.failures.is_empty() && recorded.iter().all(|&r| r) {
            sort_rows_into_grid_order(&out, &plan.columns, &plan.index)?;
        }
        drop(lock);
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

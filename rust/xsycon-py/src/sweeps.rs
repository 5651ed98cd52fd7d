//! Sweeps: `run_sweep` on local threads, `SweepRun` for other executors (Ray), and
//! the columns of a sweep file.

use crate::config::overrides_from;
use crate::convert::{detached, optional_whole, to_py_err};
use pyo3::exceptions::{PyKeyboardInterrupt, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use xsycon_core::{sweep, Error, Summary};

/// A `progress` argument: None, or a callable, checked before any run (the work would
/// otherwise fail at its first report, with "'str' object is not callable").
pub(crate) fn progress_arg(py: Python<'_>, progress: Option<Py<PyAny>>) -> PyResult<Option<Py<PyAny>>> {
    match progress {
        Some(p) if !p.bind(py).is_callable() => Err(PyTypeError::new_err(format!(
            "progress: expected a callable taking (done, total) or None, got {}",
            p.bind(py).repr().map(|r| r.to_string()).unwrap_or_else(|_| "an object".into())
        ))),
        p => Ok(p),
    }
}

/// Progress callback plumbing: call `progress(done, total)` with the GIL and check for
/// Ctrl-C; any Python error stops the work and is re-raised afterwards.
pub(crate) fn progress_hook<'a>(
    progress: Option<&'a Py<PyAny>>,
    error: &'a mut Option<PyErr>,
) -> impl FnMut(usize, usize) -> ControlFlow<()> + 'a {
    move |done, total| {
        Python::attach(|py| {
            let r = py.check_signals().and_then(|_| match progress {
                Some(p) => p.call1(py, (done, total)).map(|_| ()),
                None => Ok(()),
            });
            match r {
                Ok(()) => ControlFlow::Continue(()),
                Err(e) => {
                    *error = Some(e);
                    ControlFlow::Break(())
                }
            }
        })
    }
}

/// The sweep in `path`, with `seeds` seeds if given and `overrides` (a dict of config
/// keys, as `Config.load` takes) over every setting.
fn load_spec(
    path: &Path,
    seeds: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<sweep::SweepSpec> {
    // Named in its error (a bare OverflowError said only "can't convert negative int").
    let seeds = optional_whole(seeds, "seeds", 1, u64::MAX)?;
    let mut spec = sweep::SweepSpec::load(path).map_err(to_py_err)?;
    if let Some(n) = seeds {
        spec = spec.with_seed_count(n).map_err(to_py_err)?;
    }
    if overrides.is_some_and(|d| !d.is_empty()) {
        spec = spec.with_overrides(overrides_from(overrides)?).map_err(to_py_err)?;
    }
    Ok(spec)
}

/// Run the sweep in `path` (see configs/paper_sweep.toml), writing rows to `out` as runs
/// finish. Returns a dict: total, skipped, written, failures, interrupted.
#[pyfunction]
#[pyo3(signature = (path, out, jobs=None, resume=false, seeds=None, progress=None, force=false, overrides=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_sweep<'py>(
    py: Python<'py>,
    path: PathBuf,
    out: PathBuf,
    jobs: Option<&Bound<'py, PyAny>>,
    resume: bool,
    seeds: Option<&Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
    force: bool,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    // Two by default; more threads than runs (or than `MAX_THREADS`) are never started.
    let jobs = optional_whole(jobs, "jobs", 1, u64::MAX)?.unwrap_or(2) as usize;
    let progress = progress_arg(py, progress)?;
    let spec = load_spec(&path, seeds, overrides)?;
    let opts = sweep::SweepOptions { out, jobs, resume, force };
    let mut py_error = None;
    let report = {
        let hook = progress_hook(progress.as_ref(), &mut py_error);
        detached(py, move || sweep::run_sweep(&spec, &opts, hook))
    }
    .map_err(to_py_err)?;
    // Ctrl-C is an outcome of a sweep (its finished rows are kept, the report says
    // `interrupted`), not an error; any other exception of the progress callback is.
    if let Some(e) = py_error.filter(|e| !e.is_instance_of::<PyKeyboardInterrupt>(py)) {
        return Err(e);
    }
    report_dict(py, &report)
}

/// A sweep driven from Python (for executors other than local threads, e.g. Ray): the
/// plan of runs and the output file with every rule of `run_sweep` (fingerprint,
/// refusal of an existing file, resume, torn rows, append-only rows, final sort).
#[pyclass(name = "SweepRun", module = "xsycon_env._core")]
pub(crate) struct PySweepRun {
    plan: std::sync::Arc<sweep::SweepPlan>,
    file: Option<sweep::SweepFile>,
}

#[pymethods]
impl PySweepRun {
    #[new]
    #[pyo3(signature = (path, out, resume=false, force=false, seeds=None, overrides=None))]
    fn new(
        path: PathBuf,
        out: PathBuf,
        resume: bool,
        force: bool,
        seeds: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let spec = load_spec(&path, seeds, overrides)?;
        let plan = std::sync::Arc::new(sweep::SweepPlan::new(&spec).map_err(to_py_err)?);
        let opts = sweep::SweepOptions { out, jobs: 1, resume, force };
        let file = sweep::SweepFile::open(plan.clone(), &opts).map_err(to_py_err)?;
        Ok(PySweepRun { plan, file: Some(file) })
    }

    /// The runs still to do (indices in grid order).
    fn todo(&mut self) -> PyResult<Vec<usize>> {
        Ok(self.file()?.todo().to_vec())
    }

    #[getter]
    fn total(&self) -> usize {
        self.plan.total()
    }

    /// Runs recorded so far (kept from before, written or failed).
    #[getter]
    fn done(&mut self) -> PyResult<usize> {
        Ok(self.file()?.done())
    }

    /// Run `i` as (its complete config as TOML, its seed), to run anywhere:
    /// `Simulation(Config.from_toml(text), seed).run()`.
    fn task(&self, i: usize) -> PyResult<(String, u64)> {
        if i >= self.plan.total() {
            return Err(PyValueError::new_err(format!("run {i}: the sweep has {} runs", self.plan.total())));
        }
        let t = self.plan.task(i);
        Ok((t.config.to_toml(), t.seed))
    }

    /// Record run `i`'s metrics (the dict `Simulation.run()` returns): its row is
    /// appended and flushed. A run recorded twice is kept once.
    fn record(&mut self, i: usize, summary: &Bound<'_, PyDict>) -> PyResult<()> {
        let s = summary_from_dict(summary)?;
        self.file()?.record(i, Ok(s)).map_err(to_py_err)
    }

    /// Record that run `i` failed with `message` (its row stays missing).
    fn fail(&mut self, i: usize, message: String) -> PyResult<()> {
        self.file()?.record(i, Err(Error::Setup(message))).map_err(to_py_err)
    }

    /// Close the file (sorted into grid order when every run is in); returns the report
    /// dict of `run_sweep`.
    #[pyo3(signature = (interrupted=false))]
    fn finish<'py>(&mut self, py: Python<'py>, interrupted: bool) -> PyResult<Bound<'py, PyDict>> {
        let file = self.file.take().ok_or_else(|| PyValueError::new_err("this sweep is finished"))?;
        report_dict(py, &file.finish(interrupted).map_err(to_py_err)?)
    }
}

impl PySweepRun {
    fn file(&mut self) -> PyResult<&mut sweep::SweepFile> {
        self.file.as_mut().ok_or_else(|| PyValueError::new_err("this sweep is finished"))
    }
}

pub(crate) fn summary_from_dict(d: &Bound<'_, PyDict>) -> PyResult<Summary> {
    let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
        d.get_item(k)?.ok_or_else(|| PyValueError::new_err(format!("summary: no key `{k}`")))
    };
    let mut s = Summary::empty();
    s.ticks = get("ticks")?.extract()?;
    s.spawned = get("spawned")?.extract()?;
    s.served = get("served")?.extract()?;
    s.missed = get("missed")?.extract()?;
    let values: Vec<f64> = Summary::METRICS.iter().map(|m| get(m)?.extract()).collect::<PyResult<_>>()?;
    (
        s.service_throughput,
        s.miss_rate,
        s.mean_ttfr,
        s.mean_latency,
        s.energy_per_task,
        s.coverage_entropy,
        s.field_mean,
        s.field_var,
    ) = (values[0], values[1], values[2], values[3], values[4], values[5], values[6], values[7]);
    Ok(s)
}

pub(crate) fn report_dict<'py>(py: Python<'py>, report: &sweep::SweepReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("total", report.total)?;
    d.set_item("skipped", report.skipped)?;
    d.set_item("written", report.written)?;
    d.set_item("failures", report.failures.clone())?;
    d.set_item("interrupted", report.interrupted)?;
    d.set_item("torn_rows_dropped", report.torn_rows_dropped)?;
    Ok(d)
}

/// The columns of a sweep file's CSV; every setting checked, with `overrides` if given.
#[pyfunction]
#[pyo3(signature = (path, overrides=None))]
pub(crate) fn sweep_columns(path: PathBuf, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    load_spec(&path, None, overrides).map(|s| s.columns())
}

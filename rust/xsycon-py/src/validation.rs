//! The reference model's BehaviorSpace tables: reading them, and comparing our runs
//! with them setting by setting.

use crate::config::config_of;
use crate::convert::{detached, optional_whole, to_py_err};
use crate::sweeps::{progress_arg, progress_hook};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use xsycon_core::{reference, sweep};

/// Read a BehaviorSpace table: a dict of column arrays (our metric names).
#[pyfunction]
pub(crate) fn read_reference<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let runs = detached(py, || reference::read_behaviorspace(&path)).map_err(to_py_err)?;
    let d = PyDict::new(py);
    d.set_item("num_carriers", PyArray1::from_vec(py, runs.iter().map(|r| r.num_carriers as i64).collect()))?;
    d.set_item("p_new_de", PyArray1::from_vec(py, runs.iter().map(|r| r.p_new_de).collect()))?;
    d.set_item("hazard", PyArray1::from_vec(py, runs.iter().map(|r| r.hazard).collect()))?;
    d.set_item("kappa", PyArray1::from_vec(py, runs.iter().map(|r| r.kappa).collect()))?;
    d.set_item("seed", PyArray1::from_vec(py, runs.iter().map(|r| r.seed as i64).collect()))?;
    for (m, name) in reference::COMPARED.iter().enumerate() {
        d.set_item(*name, PyArray1::from_vec(py, runs.iter().map(|r| r.values[m]).collect()))?;
    }
    Ok(d)
}

/// Compare our runs with a reference table, setting by setting (Welch's t). Returns a
/// list of dicts: num_carriers, p_new_de, hazard, kappa, and per metric
/// `{metric: (ours_mean, reference_mean, t)}` under "metrics".
#[pyfunction]
#[pyo3(signature = (path, config=None, seeds=None, seed_start=None, jobs=None, progress=None))]
pub(crate) fn validate<'py>(
    py: Python<'py>,
    path: PathBuf,
    config: Option<&Bound<'py, PyAny>>,
    seeds: Option<&Bound<'py, PyAny>>,
    seed_start: Option<&Bound<'py, PyAny>>,
    jobs: Option<&Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    let cfg = config_of(config)?;
    // Named in their errors (a negative one was a bare OverflowError); 10 seeds from 1 on
    // two threads by default.
    let seeds = optional_whole(seeds, "seeds", 0, u64::MAX)?.unwrap_or(10);
    let seed_start = optional_whole(seed_start, "seed_start", 0, u64::MAX)?.unwrap_or(1);
    let jobs = optional_whole(jobs, "jobs", 1, u64::MAX)?.unwrap_or(2) as usize;
    let progress = progress_arg(py, progress)?;
    if seeds < 2 {
        return Err(PyValueError::new_err("seeds: expected at least 2 (Welch's t needs a variance)"));
    }
    let runs = detached(py, || reference::read_behaviorspace(&path)).map_err(to_py_err)?;
    let seed_list = sweep::seed_range(seed_start, seeds).map_err(to_py_err)?;
    let mut py_error = None;
    let cmp = {
        let hook = progress_hook(progress.as_ref(), &mut py_error);
        detached(py, move || reference::validate(&runs, &cfg, &seed_list, jobs, hook))
    };
    if let Some(e) = py_error {
        return Err(e);
    }
    let cmp = cmp.map_err(to_py_err)?;
    let out = PyList::empty(py);
    for c in cmp {
        let d = PyDict::new(py);
        d.set_item("num_carriers", c.num_carriers)?;
        d.set_item("p_new_de", c.p_new_de)?;
        d.set_item("hazard", c.hazard)?;
        d.set_item("kappa", c.kappa)?;
        let m = PyDict::new(py);
        for (i, name) in reference::COMPARED.iter().enumerate() {
            m.set_item(*name, (c.ours_mean[i], c.reference_mean[i], c.t[i]))?;
        }
        d.set_item("metrics", m)?;
        out.append(d)?;
    }
    Ok(out)
}

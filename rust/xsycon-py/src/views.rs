//! Read views shared by `Simulation` and `World` (fields, carriers, demands, the
//! scenario layers, the metrics) and the interruptible stepping both use.

use crate::convert::detached;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use xsycon_core::{Simulation, Summary};

pub(crate) fn summary_dict<'py>(py: Python<'py>, s: &Summary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("ticks", s.ticks)?;
    d.set_item("spawned", s.spawned)?;
    d.set_item("served", s.served)?;
    d.set_item("missed", s.missed)?;
    for (k, v) in Summary::METRICS.iter().zip(s.metric_values()) {
        d.set_item(*k, v)?;
    }
    Ok(d)
}

pub(crate) fn readonly<'py, T>(a: Bound<'py, T>) -> PyResult<Bound<'py, T>> {
    a.as_any().call_method1("setflags", (false,))?;
    Ok(a)
}

pub(crate) fn field<'py>(py: Python<'py>, sim: &Simulation, v: &[f64]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let t = sim.torus();
    readonly(PyArray1::from_slice(py, v).reshape([t.height(), t.width()])?)
}

/// The SPEC metrics of `sim` now, plus the counters of its scenario rules.
pub(crate) fn summary_of<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyDict>> {
    let d = summary_dict(py, &sim.summary())?;
    for (k, v) in sim.scenario_metrics() {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// What the scenario rules add to the world, for drawing (docs/scenarios.md): walls,
/// stations, placed beacons, failed carriers, charge, the wind now, the hotspot map.
pub(crate) fn scenario<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyDict>> {
    let t = sim.torus();
    let d = PyDict::new(py);
    let cfg = sim.config();
    let grid = |v: Vec<f64>| -> PyResult<Bound<'py, PyArray2<f64>>> {
        readonly(PyArray1::from_vec(py, v).reshape([t.height(), t.width()])?)
    };
    match sim.walls() {
        Some(w) => d.set_item("walls", readonly(PyArray1::from_slice(py, w).reshape([t.height(), t.width()])?)?)?,
        None => d.set_item("walls", py.None())?,
    }
    let xy = |p: usize| t.coords(p);
    d.set_item("stations", sim.stations().into_iter().map(xy).collect::<Vec<_>>())?;
    let beacons = PyList::empty(py);
    for b in sim.placed_beacons() {
        let (x, y) = xy(b.patch as usize);
        let active = (b.start..b.end).contains(&sim.ticks());
        beacons.append((x, y, b.strength, active))?;
    }
    d.set_item("beacons", beacons)?;
    let c = sim.carriers().len();
    d.set_item("failed", PyArray1::from_vec(py, (0..c).map(|i| sim.carrier_failed(i)).collect()))?;
    d.set_item("charge", PyArray1::from_vec(py, (0..c).map(|i| sim.carrier_charge(i)).collect()))?;
    match &cfg.wind {
        Some(w) => d.set_item("wind", w.velocity(sim.ticks()))?,
        None => d.set_item("wind", py.None())?,
    }
    match &cfg.hotspots {
        Some(h) => d.set_item(
            "intensity",
            grid((0..t.num_patches()).map(|p| xsycon_core::demands::intensity(h, t, p, sim.ticks())).collect())?,
        )?,
        None => d.set_item("intensity", py.None())?,
    }
    Ok(d)
}
pub(crate) fn blocked<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyArray2<bool>>> {
    let t = sim.torus();
    readonly(PyArray1::from_slice(py, sim.blocked()).reshape([t.height(), t.width()])?)
}
pub(crate) fn carriers<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<f64> = sim.carriers().iter().flat_map(|c| [c.x, c.y, c.heading(), c.energy as f64]).collect();
    readonly(PyArray1::from_vec(py, rows).reshape([sim.carriers().len(), 4])?)
}
pub(crate) fn demands<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let ds = sim.demands();
    d.set_item("id", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.id as i64).collect()))?)?;
    d.set_item("pxcor", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.pxcor as i64).collect()))?)?;
    d.set_item("pycor", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.pycor as i64).collect()))?)?;
    d.set_item("t_create", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.t_create as i64).collect()))?)?;
    d.set_item("t_first", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.t_first).collect()))?)?;
    d.set_item(
        "required_time",
        readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.required_time as f64).collect()))?,
    )?;
    d.set_item("remaining", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.remaining).collect()))?)?;
    d.set_item("urgency", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.urgency).collect()))?)?;
    d.set_item("beacon", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.beacon).collect()))?)?;
    Ok(d)
}

/// Step `sim` up to `n` ticks with the GIL released, in slices of about 50 ms, checking
/// for Ctrl-C between slices so that a long run stays interruptible.
pub(crate) fn advance(py: Python<'_>, sim: &mut Simulation, n: u64) -> PyResult<()> {
    let mut left = n;
    while left > 0 && sim.ended().is_none() {
        let done = detached(py, || {
            let start = std::time::Instant::now();
            // The clock is read after the first tick, then every `every` ticks: every tick
            // when ticks are slow (a 2049^2 world with 400,000 carriers takes some 50 ms,
            // and 64 of them would keep Ctrl-C waiting seconds), every 64 when they take
            // less than 0.1 ms (the paper's world: some 4 us, where a read every tick
            // would cost more than it is worth).
            let (mut k, mut every) = (0u64, 1u64);
            while k < left && sim.ended().is_none() {
                sim.step();
                k += 1;
                if k.is_multiple_of(every) {
                    let elapsed = start.elapsed();
                    if elapsed > std::time::Duration::from_millis(50) {
                        break;
                    }
                    if k == 1 && elapsed < std::time::Duration::from_micros(100) {
                        every = 64;
                    }
                }
            }
            k
        });
        left -= done;
        py.check_signals()?;
    }
    Ok(())
}

//! Grid distances around obstructed patches (the maps of docs/scenarios.md).

use crate::convert::detached;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Steps (4-neighbour moves over patches not `obstructed`, on the torus) from every patch
/// to the nearest of `targets` (flat patch indices, row = pycor - min_pycor), -1 where none
/// is reachable: the grid distance around blocked cells and walls (map.rs).
#[pyfunction]
pub(crate) fn grid_distances<'py>(
    py: Python<'py>,
    obstructed: PyReadonlyArray2<'py, bool>,
    targets: Vec<i64>,
) -> PyResult<Bound<'py, PyArray2<i32>>> {
    let (height, width) = (obstructed.shape()[0], obstructed.shape()[1]);
    if height == 0 || width == 0 {
        return Err(PyValueError::new_err(format!(
            "obstructed: expected a non-empty 2-D array, got shape ({height}, {width})"
        )));
    }
    let n = height * width;
    let mask: Vec<bool> = obstructed.as_array().iter().copied().collect();
    let mut flat = Vec::with_capacity(targets.len());
    for &t in &targets {
        if t < 0 || t as usize >= n {
            return Err(PyValueError::new_err(format!("targets: patch index {t} is outside 0..{n}")));
        }
        flat.push(t as u32);
    }
    let torus = xsycon_core::torus::Torus::new(width, height);
    let dist = detached(py, || xsycon_core::map::Map::distances_to(Some(&mask), &torus, &flat));
    let out: Vec<i32> = dist.into_iter().map(|d| if d == u32::MAX { -1 } else { d as i32 }).collect();
    PyArray1::from_vec(py, out).reshape([height, width])
}

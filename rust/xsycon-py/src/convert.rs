//! Conversion at the boundary: core errors to Python exceptions (in one place,
//! `to_py_err`), the GIL released around work (`detached`), and checked borrows of the
//! caller's numpy buffers and whole-number arguments.

use numpy::{
    dtype, Element, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadwriteArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyMemoryError, PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use xsycon_core::Error;

create_exception!(_core, ConfigError, PyValueError, "A config key is unknown, has the wrong type, or is out of range.");
create_exception!(
    _core,
    SetupError,
    PyRuntimeError,
    "The world could not be set up (for example, no room for the carriers)."
);
create_exception!(_core, TableError, PyValueError, "A CSV or reference table is malformed.");

/// The one place core errors become Python exceptions.
pub(crate) fn to_py_err(e: Error) -> PyErr {
    match e {
        Error::Config(m) => ConfigError::new_err(m),
        Error::Input(m) => PyValueError::new_err(m),
        Error::Setup(m) => SetupError::new_err(m),
        e @ Error::Io { .. } => PyOSError::new_err(e.to_string()),
        e @ Error::Table { .. } => TableError::new_err(e.to_string()),
        Error::Memory(m) => PyMemoryError::new_err(m),
        Error::Interrupted => PyKeyboardInterrupt::new_err("interrupted"),
    }
}

/// Run `f` with the GIL released (all simulation work goes through here).
pub(crate) fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> T {
    py.detach(f)
}

/// Borrow a caller's numpy array for writing, checking dtype, shape and C-contiguity
/// and naming the buffer and what was expected when one is wrong.
pub(crate) fn buffer_mut<'py, T: Element>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    shape: &[usize],
) -> PyResult<PyReadwriteArrayDyn<'py, T>> {
    let py = obj.py();
    let arr = obj
        .cast::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err(format!("{name}: expected a numpy array, got {}", type_name(obj))))?;
    let want = dtype::<T>(py);
    if !arr.dtype().is_equiv_to(&want) {
        return Err(PyTypeError::new_err(format!("{name}: expected dtype {}, got {}", want, arr.dtype())));
    }
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!("{name}: expected shape {shape:?}, got {:?}", arr.shape())));
    }
    if !arr.is_c_contiguous() {
        return Err(PyValueError::new_err(format!("{name}: expected a C-contiguous array")));
    }
    let typed = obj.cast::<PyArrayDyn<T>>().map_err(|e| PyTypeError::new_err(format!("{name}: {e}")))?;
    typed.try_readwrite().map_err(|e| {
        PyValueError::new_err(format!(
            "{name}: cannot write into it ({e}); pass a writeable array not borrowed elsewhere"
        ))
    })
}

/// Read-only borrow of an action array (int64, given shape).
pub(crate) fn actions_of<'py>(
    obj: &Bound<'py, PyAny>,
    shape: &[usize],
) -> PyResult<numpy::PyReadonlyArrayDyn<'py, i64>> {
    let arr = obj
        .cast::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err(format!("actions: expected a numpy array, got {}", type_name(obj))))?;
    let want = dtype::<i64>(obj.py());
    if !arr.dtype().is_equiv_to(&want) {
        return Err(PyTypeError::new_err(format!("actions: expected dtype int64, got {}", arr.dtype())));
    }
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!("actions: expected shape {shape:?}, got {:?}", arr.shape())));
    }
    let typed = obj.cast::<PyArrayDyn<i64>>().map_err(|e| PyTypeError::new_err(format!("actions: {e}")))?;
    typed.try_readonly().map_err(|e| PyValueError::new_err(format!("actions: {e}")))
}

/// A whole number argument in `0..=max` (a seed, a count), named in every error:
/// bools, floats and strings are refused rather than silently converted.
pub(crate) fn whole_arg(obj: &Bound<'_, PyAny>, name: &str, min: u64, max: u64) -> PyResult<u64> {
    let is_int = obj.is_instance_of::<pyo3::types::PyInt>() || obj.hasattr("__index__")?;
    if obj.is_instance_of::<pyo3::types::PyBool>() || !is_int || obj.is_instance_of::<pyo3::types::PyFloat>() {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an integer, got {} {}",
            type_name(obj),
            obj.repr()?
        )));
    }
    let out_of_range =
        || PyValueError::new_err(format!("{name}: expected an integer from {min} to {max}, got {}", obj));
    let v: u64 = obj.call_method0("__index__")?.extract().map_err(|_| out_of_range())?;
    if v < min || v > max {
        return Err(out_of_range());
    }
    Ok(v)
}

/// [`whole_arg`] for an optional argument: None (not given, or Python's None) is None.
pub(crate) fn optional_whole(obj: Option<&Bound<'_, PyAny>>, name: &str, min: u64, max: u64) -> PyResult<Option<u64>> {
    obj.filter(|o| !o.is_none()).map(|o| whole_arg(o, name, min, max)).transpose()
}

pub(crate) fn optional_seed(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<u64>> {
    optional_whole(obj, "seed", 0, u64::MAX)
}

pub(crate) fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "an unknown type".into())
}

pub(crate) fn slice_mut<'a, T: Element>(a: &'a mut PyReadwriteArrayDyn<'_, T>) -> &'a mut [T] {
    a.as_slice_mut().expect("checked C-contiguous")
}

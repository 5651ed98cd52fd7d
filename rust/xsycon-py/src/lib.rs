//! `xsycon_env._core`: the PyO3 binding of xsycon-core. Nothing here but conversion:
//! errors map to Python exceptions in one place (`to_py_err`), all real work runs with
//! the GIL released (`detached`), and buffers from Python are written in place after
//! their dtype, shape and layout are checked (`buffer_mut`); all three in `convert`.
//! One module per Python class or group of functions: `config` (Config, read_toml_text,
//! check_memory), `simulation` (Simulation), `world` (World), `vec_worlds` (VecWorlds),
//! `views` (the read views the two share), `sweeps` (run_sweep, SweepRun), `validation`
//! (the reference tables) and `distances` (grid_distances).

mod config;
mod convert;
mod distances;
mod simulation;
mod sweeps;
mod validation;
mod vec_worlds;
mod views;
mod world;

use config::{check_memory, read_toml_text, PyConfig};
use convert::{ConfigError, SetupError, TableError};
use distances::grid_distances;
use pyo3::prelude::*;
use simulation::PySimulation;
use sweeps::{run_sweep, sweep_columns, PySweepRun};
use validation::{read_reference, validate};
use vec_worlds::PyVecWorlds;
use world::PyWorld;
use xsycon_core::{env, Summary};

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyConfig>()?;
    m.add_class::<PySimulation>()?;
    m.add_class::<PyWorld>()?;
    m.add_class::<PyVecWorlds>()?;
    m.add_class::<PySweepRun>()?;
    m.add_function(wrap_pyfunction!(run_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_columns, m)?)?;
    m.add_function(wrap_pyfunction!(grid_distances, m)?)?;
    m.add_function(wrap_pyfunction!(read_reference, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(read_toml_text, m)?)?;
    m.add_function(wrap_pyfunction!(check_memory, m)?)?;
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("SetupError", m.py().get_type::<SetupError>())?;
    m.add("TableError", m.py().get_type::<TableError>())?;
    m.add("PAPER_TOML", xsycon_core::config::PAPER_TOML)?;
    m.add("METRICS", Summary::METRICS.to_vec())?;
    m.add("STATE_CHANNELS", env::STATE_CHANNELS.to_vec())?;
    m.add("NUM_ACTIONS", xsycon_core::Action::COUNT)?;
    m.add("ACTION_EXPECTED", xsycon_core::Action::EXPECTED)?;
    Ok(())
}

//! X-SYCON swarm simulator core.
//!
//! A faithful, fast implementation of the reference model in `shared/SPEC.md`:
//! scalar demand and hazard fields diffusing on a torus, carriers climbing
//! U = phi_de - kappa phi_hz, service, and the paper's metrics. This crate has no
//! Python in it; `xsycon-py` binds it.

pub mod config;
pub mod demands;
pub mod env;
pub mod error;
pub mod fields;
pub mod fleet;
pub mod hazards;
pub mod map;
pub mod memory;
pub mod metrics;
mod pages;
pub mod reference;
pub mod rng;
pub mod runner;
pub mod scale;
pub mod scenario;
pub mod sensing;
pub mod shuffle;
pub mod sim;
pub mod sweep;
pub mod text_file;
pub mod torus;

pub use config::{Config, Diffusion, ObsScale, RunEnd, Turns};
pub use error::{Error, Result};
pub use sim::{Action, Carrier, Demand, DemandRecord, EndReason, Simulation, Summary};
pub use torus::Torus;

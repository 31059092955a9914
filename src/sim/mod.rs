//! Simulation: integrators with event location, controllers, and the hybrid simulator.

pub mod controller;
pub mod integrator;
pub mod simulate;

pub use controller::{ClutchController, Controller, ForceProfile};
pub use simulate::{
    lead_in, simulate, state_at_trigger, EndReason, Extremes, Sample, SimOptions, SimResult,
    SimSetup,
};

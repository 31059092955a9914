//! The energy ledger of docs/model.md §4.3: kinetic energies plus the integrals of the power
//! terms. In the consistent formulation
//! E_vehicle + E_kers + Q_clutch + W_brake + W_aero - W_engine is constant.

use serde::Serialize;

/// Integrated energy terms, J (all >= 0 in normal operation).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Ledger {
    /// Clutch slip loss, integral of k F_N |w_cv - w_ck| dt plus lock-up jumps.
    pub clutch_loss_j: f64,
    /// Work absorbed by the friction brakes.
    pub brake_work_j: f64,
    /// Aerodynamic drag work, integral of d w_w³ dt.
    pub aero_work_j: f64,
    /// Engine work delivered to the wheels, integral of T_e,w w_w dt.
    pub engine_work_j: f64,
    /// (E_v + E_k + Q + W_brake + W_aero - W_engine) - E(0).
    pub imbalance_j: f64,
    /// imbalance_j / E(0).
    pub imbalance_rel: f64,
}

impl Ledger {
    /// The ledger closed against the initial energy `e0` with the current kinetic energy
    /// `e_kin` (vehicle side plus KERS side).
    pub fn closed(clutch: f64, brake: f64, aero: f64, engine: f64, e_kin: f64, e0: f64) -> Ledger {
        let imbalance = e_kin + clutch + brake + aero - engine - e0;
        Ledger {
            clutch_loss_j: clutch,
            brake_work_j: brake,
            aero_work_j: aero,
            engine_work_j: engine,
            imbalance_j: imbalance,
            imbalance_rel: if e0 > 0.0 { imbalance / e0 } else { imbalance },
        }
    }
}

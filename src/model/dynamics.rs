//! The right-hand side of the KERS dynamics (docs/model.md §4; report eqs 36–41), in one
//! place for the simulator, the optimal-control transcription and the tuner.
//!
//! State x = (w_w, w_f). The control u is the clutch normal force F_N while slipping and
//! the KERS torque at the wheels T_kw while locked; it is ignored with the clutch open.
//! Generic over [`Scalar`], so that `Dual<N>` gives exact Jacobians at no extra code.

use crate::model::plant::{Braking, Direction, Formulation, Phase, Plant};
use crate::model::scalar::Scalar;

/// Time derivatives and the power terms of the energy ledger (docs/model.md §4.3), W.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates<S> {
    /// dw_w/dt, the wheel's angular acceleration, rad/s².
    pub dw_w: S,
    /// dw_f/dt, the flywheel's angular acceleration, rad/s².
    pub dw_f: S,
    /// Clutch slip loss k F_N |w_cv - w_ck|.
    pub p_clutch: S,
    /// Power absorbed by the friction brakes.
    pub p_brake: S,
    /// Aerodynamic drag power d w_w³.
    pub p_aero: S,
    /// Engine power delivered to the wheels, T_e,w w_w.
    pub p_engine: S,
}

/// dx/dt and the ledger powers for `phase`. `tau_cvt` is the held CVT ratio in `Slip`
/// and `Off`; while `Locked` the CVT follows tau_kin and `tau_cvt` is not used. While
/// slipping the CVT sits at a constant bound: only its value is used there (the ratio
/// frozen at the end of an event, in `Off`, may depend on the state).
#[inline]
pub fn rates<S: Scalar>(plant: &Plant, phase: Phase, tau_cvt: S, w_w: S, w_f: S, u: S) -> Rates<S> {
    let tau_s = tau_cvt;
    let tau_cvt = tau_cvt.value();
    let zero = S::cst(0.0);
    let aero = w_w * w_w * plant.d;
    let p_aero = aero * w_w;
    let engine = match plant.direction {
        Direction::Charge => zero,
        Direction::Discharge => plant.engine_torque_at_wheels(w_w),
    };
    let p_engine = engine * w_w;
    let demand = plant.brake_demand;
    let (j_v, j_k) = plant.inertias_of(phase, tau_s);
    let seed = plant.formulation == Formulation::Seed;
    let mut r = Rates {
        dw_w: zero,
        dw_f: zero,
        p_clutch: zero,
        p_brake: zero,
        p_aero,
        p_engine,
    };
    match phase {
        Phase::Slip => {
            // Eq 36 with the sign taken by the direction of slip: T_cl = k F_N.
            let t_cl = u * plant.k;
            let s = plant.slip(w_w, w_f, tau_cvt);
            // The clutch torque reflected to the wheels through the held CVT ratio.
            let t_cl_w = t_cl / (plant.tau_f * tau_cvt);
            r.p_clutch = t_cl * s;
            match (plant.direction, seed) {
                (Direction::Charge, false) => {
                    let brake = match plant.braking {
                        Braking::Additive => S::cst(demand),
                        Braking::Blended => (-t_cl_w + demand).max_s(zero),
                    };
                    r.dw_w = (-brake - aero - t_cl_w) / j_v;
                    r.dw_f = t_cl * plant.tau_k / j_k;
                    r.p_brake = brake * w_w;
                }
                (Direction::Discharge, false) => {
                    r.dw_w = (engine - aero + t_cl_w) / j_v;
                    r.dw_f = -(t_cl * plant.tau_k) / j_k;
                }
                // Eq 38: T_b passes the CVT as well as the clutch (no friction brakes
                // booked; the ledger's imbalance shows the unbooked slip loss of T_b).
                (Direction::Charge, true) => {
                    r.dw_w = (-aero - t_cl_w + (-demand)) / j_v;
                    r.dw_f =
                        (t_cl * plant.tau_k + tau_cvt * plant.tau_f * plant.tau_k * demand) / j_k;
                }
                // Eq 41.
                (Direction::Discharge, true) => {
                    let t_a = plant.kers_torque;
                    r.dw_w = (engine - aero + t_cl_w + t_a) / j_v;
                    r.dw_f = (-(t_cl * plant.tau_k) + (-tau_cvt * plant.tau_f * plant.tau_k * t_a))
                        / j_k;
                }
            }
        }
        Phase::Locked => {
            // u = T_kw >= 0 at the wheels; the CVT at tau_kin passes the power
            // T_kw w_w to the flywheel (or from it), so J_k dw_f/dt = ±T_kw w_w / w_f.
            let p_kers = u * w_w;
            match plant.direction {
                Direction::Charge => {
                    r.dw_w = (-aero + (-demand)) / j_v;
                    r.dw_f = p_kers / (w_f * j_k);
                    r.p_brake = (-u + demand) * w_w;
                }
                Direction::Discharge => {
                    r.dw_w = (engine + u - aero) / j_v;
                    r.dw_f = -p_kers / (w_f * j_k);
                }
            }
        }
        Phase::Off => match plant.direction {
            Direction::Charge => {
                r.dw_w = (-aero + (-demand)) / j_v;
                r.p_brake = w_w * demand;
            }
            Direction::Discharge => {
                r.dw_w = (engine - aero) / j_v;
            }
        },
    }
    r
}

/// The momentum-conserving jump that removes the residual slip at lock-up (docs/model.md §4.1, the
/// inelastic collision of eq 14 on the clutch axis with the slip-phase inertias).
/// Returns the state after the jump and the energy it dissipates (booked as clutch loss).
pub fn lockup_jump(plant: &Plant, tau_cvt: f64, w_w: f64, w_f: f64) -> (f64, f64, f64) {
    let (j_eq_v, j_eq_k) = plant.clutch_axis_inertias(tau_cvt);
    let (w_cv, w_ck) = plant.plate_speeds(w_w, w_f, tau_cvt);
    let w_c = (j_eq_v * w_cv + j_eq_k * w_ck) / (j_eq_v + j_eq_k);
    let s = w_cv - w_ck;
    let loss = 0.5 * j_eq_v * j_eq_k / (j_eq_v + j_eq_k) * s * s;
    (w_c * plant.tau_f * tau_cvt, w_c / plant.tau_k, loss)
}

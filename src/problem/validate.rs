//! Validation of a loaded problem, table-driven as `Params::validate`: every value is
//! checked against its allowed range, the first problem found is returned with its JSON
//! path, the value and what is allowed.

use crate::error::InputError;
use crate::model::plant::Direction;
use crate::problem::{
    Choice, Limit, Objective, Problem, ProblemKind, MAX_INTERVALS, MIN_DURATION_S,
};
use crate::units::kmh_to_m_s;

/// A real value and its closed allowed interval, with the unit for the message.
struct Real<'a> {
    path: &'a str,
    value: f64,
    lo: f64,
    hi: f64,
    /// How the interval reads in the message ("[0, 500] km/h").
    allowed: String,
}

impl Real<'_> {
    fn check(&self) -> Result<(), InputError> {
        if !self.value.is_finite() {
            return Err(InputError::range(
                self.path,
                self.value,
                "must be a finite number",
            ));
        }
        if (self.lo..=self.hi).contains(&self.value) {
            Ok(())
        } else {
            Err(InputError::range(
                self.path,
                self.value,
                &format!("must be in {}", self.allowed),
            ))
        }
    }
}

fn real(path: &str, value: f64, lo: f64, hi: f64, allowed: String) -> Real<'_> {
    Real {
        path,
        value,
        lo,
        hi,
        allowed,
    }
}

/// A count (intervals, steps, iterations) from `lo` to `hi`, refused in the words of
/// every whole-number option ([`super::choice::whole_rule`]).
fn whole(path: &str, value: usize, lo: usize, hi: usize) -> Result<(), InputError> {
    if (lo..=hi).contains(&value) {
        return Ok(());
    }
    let rule = super::choice::whole_rule(lo as u64, Some(hi as u64));
    Err(InputError::new(path, value.to_string(), rule))
}

/// An index (a ratio, a gear) and its allowed range `lo..=hi`.
fn count(path: &str, value: usize, lo: usize, hi: usize, extra: &str) -> Result<(), InputError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(InputError::new(
            path,
            value.to_string(),
            format!("must be {lo} to {hi}{extra}"),
        ))
    }
}

/// An optional value that must be a finite number > 0 when given.
fn positive_or_null(path: &str, v: Option<f64>, or: &str) -> Result<(), InputError> {
    match v {
        Some(v) if !(v.is_finite() && v > 0.0) => Err(InputError::range(
            path,
            v,
            &format!("must be a finite number > 0{or}"),
        )),
        _ => Ok(()),
    }
}

impl Problem {
    /// Checks every value of the problem; the first problem found is returned.
    pub(super) fn validate(&self) -> Result<(), InputError> {
        let f = &self.file;
        f.params.validate().map_err(|e| e.under("params"))?;
        if self.kind() == ProblemKind::Lap {
            return self.validate_lap();
        }
        if f.scenario.is_none() {
            return Err(InputError::new(
                "scenario",
                "",
                "missing; an event problem must give its scenario (direction, \
                 initial_speed_kmh, initial_flywheel_rpm, gear, cft_index, trigger_time_s, \
                 horizon_s), or a lap problem its lap section",
            ));
        }
        self.validate_scenario()?;
        self.validate_constraints()?;
        self.validate_choices_and_numerics()?;
        self.validate_gear()
    }

    fn validate_scenario(&self) -> Result<(), InputError> {
        let (sc, p) = (self.scenario(), &self.file.params);
        let reals = [
            real(
                "scenario.initial_speed_kmh",
                sc.initial_speed_kmh,
                0.0,
                500.0,
                "[0, 500] km/h".into(),
            ),
            real(
                "scenario.initial_flywheel_rpm",
                sc.initial_flywheel_rpm,
                0.0,
                p.flywheel_max_rpm,
                format!("[0, params.flywheel_max_rpm = {}]", p.flywheel_max_rpm),
            ),
            real(
                "scenario.trigger_time_s",
                sc.trigger_time_s,
                0.0,
                3600.0,
                "[0, 3600] s".into(),
            ),
            real(
                "scenario.horizon_s",
                sc.horizon_s,
                MIN_DURATION_S,
                3600.0,
                format!("[{MIN_DURATION_S}, 3600] s"),
            ),
        ];
        for r in &reals {
            r.check()?;
        }
        if sc.direction == Direction::Charge && sc.initial_speed_kmh <= 0.0 {
            return Err(InputError::range(
                "scenario.initial_speed_kmh",
                sc.initial_speed_kmh,
                "a charge needs a moving car: > 0 km/h",
            ));
        }
        count("scenario.gear", sc.gear, 1, p.gear_ratios.len(), "")?;
        count(
            "scenario.cft_index",
            sc.cft_index,
            0,
            p.cft_ratios.len() - 1,
            "",
        )?;
        if let Some(t) = sc.locked_torque_nm {
            if !(t.is_finite() && t >= 0.0) {
                return Err(InputError::range(
                    "scenario.locked_torque_nm",
                    t,
                    "must be a finite torque >= 0 N m, or null",
                ));
            }
        }
        Ok(())
    }

    fn validate_constraints(&self) -> Result<(), InputError> {
        let f = &self.file;
        let (c, sc, p) = (&f.constraints, self.scenario(), &f.params);
        for (path, v) in [
            ("constraints.rate_limit", c.rate_limit),
            ("constraints.smooth_lockup_force_n", c.smooth_lockup_force_n),
            ("constraints.power_cap_w", c.power_cap_w),
        ] {
            positive_or_null(path, v, ", or null")?;
        }
        let value = |l: Option<Limit>| match l {
            Some(Limit::Value(v)) => Some(v),
            _ => None,
        };
        for (path, v) in [
            (
                "constraints.clutch_energy_budget_j",
                value(c.clutch_energy_budget_j),
            ),
            ("constraints.lockup_deadline_s", value(c.lockup_deadline_s)),
        ] {
            positive_or_null(path, v, ", \"baseline\", or null")?;
        }
        if let Some(w) = f.window_s {
            real(
                "window_s",
                w,
                MIN_DURATION_S,
                sc.horizon_s,
                format!(
                    "[{MIN_DURATION_S}, scenario.horizon_s = {}] s, or null",
                    sc.horizon_s
                ),
            )
            .check()?;
        }
        if let Some(fr) = f.target_flywheel_fraction {
            let lo = match sc.direction {
                Direction::Charge => sc.initial_flywheel_rpm / p.flywheel_max_rpm,
                Direction::Discharge => 0.0,
            };
            if !(fr.is_finite() && fr > lo && fr <= 1.0) {
                return Err(InputError::range(
                    "target_flywheel_fraction",
                    fr,
                    &format!("must be in ({lo:.4}, 1] (above the start on charge; w_f <= w_f,max)"),
                ));
            }
        }
        let windowed = matches!(
            f.objective,
            Some(Objective::MaxRecovery) | Some(Objective::MaxBoost)
        );
        if windowed && f.window_s.is_none() {
            return Err(InputError::new(
                "window_s",
                "null",
                "max-recovery and max-boost need a time window > 0 s",
            ));
        }
        Ok(())
    }

    fn validate_choices_and_numerics(&self) -> Result<(), InputError> {
        let f = &self.file;
        let p = &f.params;
        if let Choice::One(j) = f.choices.cft {
            count("choices.cft", j, 0, p.cft_ratios.len() - 1, " or \"all\"")?;
        }
        if let Choice::One(g) = f.choices.gear {
            count("choices.gear", g, 1, p.gear_ratios.len(), " or \"all\"")?;
        }
        let (m, so, it) = (&f.mesh, &f.solver, &f.integrator);
        whole("mesh.slip_intervals", m.slip_intervals, 1, MAX_INTERVALS)?;
        whole(
            "mesh.locked_intervals",
            m.locked_intervals,
            1,
            MAX_INTERVALS,
        )?;
        whole("mesh.substeps", m.substeps, 1, 100)?;
        whole("solver.max_iterations", so.max_iterations, 1, 100_000)?;
        whole("integrator.max_steps", it.max_steps, 1, 100_000_000)?;
        if !(so.tol.is_finite() && so.tol > 0.0 && so.tol < 1.0) {
            return Err(InputError::range("solver.tol", so.tol, "must be in (0, 1)"));
        }
        real(
            "integrator.rtol",
            it.rtol,
            1e-14,
            1e-3,
            "[1e-14, 1e-3]".into(),
        )
        .check()
    }

    /// The lead-in (or the event, without one) starts in the scenario's gear: it must be
    /// one the car can be in at the initial speed (docs/model.md §5).
    fn validate_gear(&self) -> Result<(), InputError> {
        let (sc, p) = (self.scenario(), &self.file.params);
        let plant = self.plant(None, None)?;
        let w_w0 = kmh_to_m_s(sc.initial_speed_kmh) / p.wheel_radius_m;
        Self::admissible(&plant, w_w0).map_err(|e| {
            InputError::new(
                "scenario.gear",
                sc.gear.to_string(),
                format!(
                    "{e}; at scenario.initial_speed_kmh = {} the admissible gears are {}",
                    sc.initial_speed_kmh,
                    self.admissible_gears(w_w0)
                ),
            )
        })
    }
}

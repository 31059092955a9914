//! The clutch's two plates between and at the start of events (docs/lap.md §4): idle they
//! turn together, the CVT following tau_kin and the CFT shifting where its range runs out;
//! apart, the CVT turns the vehicle-side plate with the driveline's energy, at most at the
//! power cap; an engagement shifts the CFT and waits for the plate to reach its speed.

use super::{Command, Engagement, Flow, Kers, KersState, PLATE_AT_SPEED};
use crate::lap::result::Binding;
use crate::model::plant::{Direction, Phase, Plant};

impl Kers {
    /// The vehicle-side plate's speeds the CVT reaches at wheel speed `w`, rad/s.
    fn cvt_reach(&self, cft: usize, w: f64) -> (f64, f64) {
        let p = &self.charge[cft];
        (w / (p.tau_f * p.tau_max), w / (p.tau_f * p.tau_min))
    }

    /// `s` holding `stored` J in its phase: the flywheel takes the change, with the
    /// vehicle-side plate where the plates turn together.
    pub(super) fn with_stored(&self, s: &KersState, stored: f64) -> KersState {
        let p = &self.charge[s.cft];
        let mut out = *s;
        if self.together(s) {
            out.w_f = (2.0 * stored.max(0.0) / self.j_together(s.cft)).sqrt();
            out.w_vp = p.tau_k * out.w_f;
        } else {
            let plate = 0.5 * p.j_c * s.w_vp * s.w_vp;
            out.w_f = (2.0 * (stored - plate).max(0.0) / self.j_k(s.cft)).sqrt();
        }
        out
    }

    /// The plates of `s` (together) with the flywheel on ratio `cft`, its stored energy
    /// kept: a CFT shift with the clutch closed and the CVT following (the shift's own
    /// losses left out, docs/lap.md §4). `None` where tau_kin on `cft` at wheel speed `w`
    /// leaves the CVT's range or the flywheel would pass w_f,max.
    pub(super) fn together_on(&self, s: &KersState, cft: usize, w: f64) -> Option<KersState> {
        let p = &self.charge[cft];
        let t = self.state_with(self.stored(s), cft);
        let reach = (p.tau_min..=p.tau_max).contains(&p.tau_kin(w, t.w_f));
        (reach && t.w_f <= p.wf_max * (1.0 + 1e-12)).then_some(t)
    }

    /// The idle KERS holding `stored` J at wheel speed `w`: the plates together on the
    /// smallest ratio the CVT's range allows, else apart with the vehicle-side plate at
    /// the nearer end of the CVT's reach (its energy, where the store holds less, is
    /// the plate's alone).
    pub fn idle_at(&self, stored: f64, w: f64) -> KersState {
        let s = self.state_with(stored, self.by_size[0]);
        if let Some(t) = self.idle_ratio(&s, w) {
            return t;
        }
        let (lo, hi) = self.cvt_reach(s.cft, w);
        let w_vp = s.w_vp.clamp(lo, hi);
        let plate = 0.5 * self.charge[s.cft].j_c * w_vp * w_vp;
        let w_f = (2.0 * (stored - plate).max(0.0) / self.j_k(s.cft)).sqrt();
        KersState { w_f, w_vp, ..s }
    }

    /// The plates of `s` together on the smallest ratio that the CVT's range allows at
    /// wheel speed `w`, where they hold the least energy: where an engagement parts them.
    fn idle_ratio(&self, s: &KersState, w: f64) -> Option<KersState> {
        self.by_size.iter().find_map(|&j| self.together_on(s, j, w))
    }

    /// The plates of `s` together on the ratio nearest its own in size that the CVT's
    /// range allows at wheel speed `w`.
    fn nearest_together(&self, s: &KersState, w: f64) -> Option<KersState> {
        let rank = self.by_size.iter().position(|&j| j == s.cft)?;
        let n = self.ratios();
        (1..n)
            .flat_map(|d| [rank.checked_sub(d), Some(rank + d)])
            .flatten()
            .filter(|&r| r < n)
            .find_map(|r| self.together_on(s, self.by_size[r], w))
    }

    /// The KERS side of `s` moved to ratio `cft` with its energy kept, the vehicle-side
    /// plate where it is; `None` where the flywheel would pass w_f,max.
    fn kers_side_on(&self, s: &KersState, cft: usize) -> Option<KersState> {
        let w_f = s.w_f * (self.j_k(s.cft) / self.j_k(cft)).sqrt();
        (w_f <= self.charge[cft].wf_max * (1.0 + 1e-12)).then_some(KersState { w_f, cft, ..*s })
    }

    /// The CVT brings the vehicle-side plate to `w_vp`, with the driveline's energy.
    fn drive_plate(&self, s: &mut KersState, w_vp: f64, flow: &mut Flow) {
        let j_c = self.charge[s.cft].j_c;
        let d = 0.5 * j_c * (w_vp * w_vp - s.w_vp * s.w_vp);
        flow.plate_drive += d;
        s.w_vp = w_vp;
    }

    /// Moves the KERS to `to` (the same energy on another ratio) by a CFT shift, as
    /// lossless as the CFT of the event models (docs/lap.md §4), counting the energy the
    /// shift moves between the flywheel and the plates.
    pub(super) fn shift_to(&self, s: &mut KersState, to: KersState, flow: &mut Flow) {
        let kp = |x: &KersState| self.charge[x.cft].tau_k * x.w_f;
        let j_c = self.charge[s.cft].j_c;
        let moved =
            (kp(&to).powi(2) - kp(s).powi(2)).abs() + (to.w_vp.powi(2) - s.w_vp.powi(2)).abs();
        flow.shift_work += 0.5 * j_c * moved;
        *s = to;
    }

    /// The idle KERS over a substep of `h` s ending at wheel speed `w`: the plates
    /// together, on the ratio they are on while the CVT's range allows, else on the
    /// nearest ratio that does. Apart (after a slipping event, or where no ratio keeps
    /// them together), the vehicle-side plate stays inside the CVT's reach and the CVT
    /// turns it, at most at the power cap, towards the nearest speed at which the KERS
    /// side on some ratio meets it, and joins the plates there; with no such ratio,
    /// towards its slowest.
    pub(super) fn follow_idle(&self, s: &mut KersState, w: f64, h: f64, flow: &mut Flow) {
        if self.together(s) {
            if self.together_on(s, s.cft, w).is_some() {
                return;
            }
            if let Some(t) = self.nearest_together(s, w) {
                self.shift_to(s, t, flow);
                return;
            }
        }
        let mut moved = Flow::default();
        let (lo, hi) = self.cvt_reach(s.cft, w);
        self.drive_plate(s, s.w_vp.clamp(lo, hi), &mut moved);
        let budget = (self.cap * h - moved.plate_drive.abs()).max(0.0);
        match self.nearest_join(s, w) {
            Some(t) => {
                if self.move_plate(s, t.w_vp, budget, &mut moved) {
                    self.shift_to(s, t, &mut moved);
                }
            }
            None => {
                self.move_plate(s, lo, budget, &mut moved);
            }
        }
        moved.peak_power = moved.plate_drive.abs() / h;
        flow.add(&moved);
    }

    /// For plates apart: the KERS side on the ratio whose plate speed, inside the CVT's
    /// reach at `w`, lies nearest the vehicle-side plate's, with the plates together
    /// there.
    fn nearest_join(&self, s: &KersState, w: f64) -> Option<KersState> {
        let (lo, hi) = self.cvt_reach(s.cft, w);
        self.by_size
            .iter()
            .filter_map(|&j| self.kers_side_on(s, j))
            .map(|t| KersState {
                w_vp: self.charge[t.cft].tau_k * t.w_f,
                ..t
            })
            .filter(|t| (lo..=hi).contains(&t.w_vp))
            .min_by(|a, b| (a.w_vp - s.w_vp).abs().total_cmp(&(b.w_vp - s.w_vp).abs()))
    }

    /// Closes the clutch for `cmd` at the start of a substep from wheel speed `wa` to
    /// `wb`: straight into lock where tau_kin lies in the CVT's range, else slipping at
    /// the range's end. Where the vehicle-side plate must first turn to its engaging
    /// speed, the CVT moves it this substep (at most the power cap) and the clutch waits.
    pub(super) fn engage(
        &self,
        s: &mut KersState,
        cmd: &Command,
        (wa, wb): (f64, f64),
        h: f64,
        flow: &mut Flow,
    ) -> Engagement {
        let (cft, p) = match *cmd {
            Command::Harvest { cft, .. } => (cft, &self.charge[cft]),
            Command::Deploy { cft, .. } => (cft, &self.discharge[cft]),
            Command::Idle => return Engagement::Engaged,
        };
        let mut t = *s;
        let mut shifts = Flow::default();
        if self.together(&t) {
            // A smaller ratio puts the plates' energy into the flywheel, which must stay
            // within w_f,max.
            if self.state_with(self.stored(&t), cft).w_f > p.wf_max * (1.0 + 1e-12) {
                return Engagement::Refused(Binding::FlywheelFull);
            }
            if let Some(on) = self.together_on(&t, cft, wa) {
                // The CVT at tau_kin: the plates already turn together.
                self.shift_to(&mut t, on, &mut shifts);
                return self.engaged(s, t, Phase::Locked, p, flow, &shifts);
            }
            // The plates part from the idle ratio (or the smallest), whatever ratio they
            // idled on.
            let idle = self.idle_ratio(&t, wa);
            let idle = idle.unwrap_or_else(|| self.state_with(self.stored(&t), self.by_size[0]));
            self.shift_to(&mut t, idle, &mut shifts);
        }
        let Some(on) = self.kers_side_on(&t, cft) else {
            return Engagement::Refused(Binding::FlywheelFull);
        };
        self.shift_to(&mut t, on, &mut shifts);
        let (phase, tau) = match closing(p, p.tau_kin(wa, t.w_f)) {
            Some((phase, tau)) => (phase, tau.unwrap_or(t.tau)),
            None => return Engagement::Refused(Binding::CvtRange),
        };
        let plate_at = |w: f64, w_f: f64| match phase {
            Phase::Slip => p.plate_speeds(w, w_f, tau).0,
            _ => p.tau_k * w_f,
        };
        let need = 0.5 * p.j_c * (plate_at(wa, t.w_f).powi(2) - t.w_vp.powi(2));
        if need.abs() <= PLATE_AT_SPEED * self.cap * h {
            t.tau = tau;
            let w_vp = plate_at(wa, t.w_f);
            self.drive_plate(&mut t, w_vp, &mut shifts);
            return self.engaged(s, t, phase, p, flow, &shifts);
        }
        // The KERS side is on its ratio; the vehicle-side plate turns towards where the
        // clutch closes at the substep's end.
        let target = plate_at(wb, t.w_f);
        self.move_plate(&mut t, target, self.cap * h, &mut shifts);
        shifts.peak_power = shifts.peak_power.max(shifts.plate_drive.abs() / h);
        *s = t;
        flow.add(&shifts);
        Engagement::Waiting
    }

    /// Commits an engagement: `s` becomes `t` in `phase`, with the shifts' flows.
    fn engaged(
        &self,
        s: &mut KersState,
        t: KersState,
        phase: Phase,
        p: &Plant,
        flow: &mut Flow,
        shifts: &Flow,
    ) -> Engagement {
        *s = KersState {
            phase,
            dir: p.direction,
            ..t
        };
        flow.add(shifts);
        Engagement::Engaged
    }

    /// The CVT turns the vehicle-side plate towards `target` with at most `budget` J of
    /// the driveline's energy; `true` once there.
    fn move_plate(&self, s: &mut KersState, target: f64, budget: f64, flow: &mut Flow) -> bool {
        let j_c = self.charge[s.cft].j_c;
        let need = 0.5 * j_c * (target * target - s.w_vp * s.w_vp);
        if need.abs() <= budget {
            self.drive_plate(s, target, flow);
            return true;
        }
        let e = 0.5 * j_c * s.w_vp * s.w_vp + budget.copysign(need);
        self.drive_plate(s, (2.0 * e.max(0.0) / j_c).sqrt(), flow);
        false
    }
}

/// How the clutch closes on `p` at `tau_kin`: locked where the CVT's range holds it, else
/// slipping in the event's direction at the range's end (with that CVT ratio); `None`
/// where even the range's end leaves the vehicle-side plate on the wrong side of the
/// KERS-side plate for the event.
fn closing(p: &Plant, tau_kin: f64) -> Option<(Phase, Option<f64>)> {
    if (p.tau_min..=p.tau_max).contains(&tau_kin) {
        return Some((Phase::Locked, None));
    }
    let slips = match p.direction {
        Direction::Charge => tau_kin > p.tau_max,
        Direction::Discharge => tau_kin < p.tau_min,
    };
    slips.then_some((Phase::Slip, Some(p.slip_ratio())))
}

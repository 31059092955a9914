//! Explicit Runge–Kutta integrators on fixed-size arrays (no allocation):
//! Dormand–Prince 5(4) with step-size control, dense output and event location by
//! root finding on the dense output; and fixed-step RK4 for multiple shooting.

/// Tolerances and limits of the adaptive integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances<const N: usize> {
    /// Relative tolerance, applied to each component times its `rel_weight`.
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: [f64; N],
    /// Weight of the relative term per component (1 for ordinary states; 0 for a
    /// quadrature that must be accurate in absolute terms, such as an energy ledger).
    pub rel_weight: [f64; N],
    /// Largest step, s.
    pub h_max: f64,
    /// Step budget for one call of [`Dp5::integrate`]; running out is an error.
    pub max_steps: usize,
}

/// Why an integration stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop {
    /// Reached the requested end time.
    End,
    /// Event `index` fired at the returned time.
    Event(usize),
}

pub use crate::error::IntegrationError;

/// An event function this close below zero at the start of a step counts as on its
/// surface (roundoff of a state set exactly onto it).
const EVENT_ZERO: f64 = 1e-9;

/// Counters for benchmarks and reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error estimate too large, or a non-finite trial state).
    pub rejected: usize,
    /// Evaluations of the right-hand side, the first-step estimates included.
    pub rhs_evals: usize,
}

// Dormand–Prince 5(4) coefficients (Dormand & Prince 1980; Hairer, Nørsett & Wanner).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The continuous extension of the last accepted step (4th order).
#[derive(Debug, Clone, Copy)]
pub struct Dense<const N: usize> {
    /// Time at the start of the step.
    pub t0: f64,
    /// Length of the step.
    pub h: f64,
    r: [[f64; N]; 5],
}

impl<const N: usize> Dense<N> {
    /// The interpolated state at `t` in [t0, t0 + h].
    #[inline]
    pub fn at(&self, t: f64) -> [f64; N] {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        let mut y = [0.0; N];
        for i in 0..N {
            y[i] = self.r[0][i]
                + th * (self.r[1][i]
                    + th1 * (self.r[2][i] + th * (self.r[3][i] + th1 * self.r[4][i])));
        }
        y
    }
    /// Only component `i` at `t`.
    #[inline]
    pub fn component(&self, t: f64, i: usize) -> f64 {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        self.r[0][i]
            + th * (self.r[1][i] + th1 * (self.r[2][i] + th * (self.r[3][i] + th1 * self.r[4][i])))
    }
}

/// Dormand–Prince 5(4) integrator. Holds its stage storage; reusable across calls.
#[derive(Debug, Clone)]
pub struct Dp5<const N: usize> {
    /// Tolerances and limits, read on every call.
    pub tol: Tolerances<N>,
    /// Work done, accumulated over every call since [`Dp5::new`].
    pub counters: Counters,
    /// Step size carried over between calls (a good first guess after an event).
    h_next: f64,
}

#[inline]
fn axpy<const N: usize>(y: &[f64; N], h: f64, terms: &[(&[f64; N], f64)]) -> [f64; N] {
    let mut out = *y;
    for (k, a) in terms {
        let ha = h * a;
        for i in 0..N {
            out[i] += ha * k[i];
        }
    }
    out
}

impl<const N: usize> Dp5<N> {
    /// An integrator with these tolerances, counters at zero and no step size carried over.
    pub fn new(tol: Tolerances<N>) -> Self {
        Dp5 {
            tol,
            counters: Counters::default(),
            h_next: 0.0,
        }
    }

    /// Forget the carried-over step size (call when the right-hand side changes).
    pub fn reset_step(&mut self) {
        self.h_next = 0.0;
    }

    fn error_norm(&self, y: &[f64; N], y_new: &[f64; N], err: &[f64; N]) -> f64 {
        let mut acc = 0.0;
        for i in 0..N {
            let sc = self.tol.atol[i]
                + self.tol.rtol * self.tol.rel_weight[i] * y[i].abs().max(y_new[i].abs());
            let e = err[i] / sc;
            acc += e * e;
        }
        (acc / N as f64).sqrt()
    }

    fn initial_step<F>(&mut self, f: &mut F, t: f64, y: &[f64; N], k1: &[f64; N], span: f64) -> f64
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
    {
        // Hairer's starting-step heuristic (HNW I, II.4).
        let mut d0 = 0.0;
        let mut d1 = 0.0;
        for i in 0..N {
            let sc = self.tol.atol[i] + self.tol.rtol * self.tol.rel_weight[i] * y[i].abs();
            d0 += (y[i] / sc).powi(2);
            d1 += (k1[i] / sc).powi(2);
        }
        let (d0, d1) = ((d0 / N as f64).sqrt(), (d1 / N as f64).sqrt());
        let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        h0 = h0.min(span).min(self.tol.h_max);
        let y1 = axpy(y, h0, &[(k1, 1.0)]);
        let mut k2 = [0.0; N];
        f(t + h0, &y1, &mut k2);
        self.counters.rhs_evals += 1;
        let mut d2 = 0.0;
        for i in 0..N {
            let sc = self.tol.atol[i] + self.tol.rtol * self.tol.rel_weight[i] * y[i].abs();
            d2 += ((k2[i] - k1[i]) / sc).powi(2);
        }
        let d2 = (d2 / N as f64).sqrt() / h0;
        let h1 = if d1.max(d2) <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(0.2)
        };
        (100.0 * h0).min(h1).min(span).min(self.tol.h_max)
    }

    /// One step of the 5th-order formula without error control.
    fn plain_step<F>(&mut self, f: &mut F, t: f64, y: &[f64; N], k1: &[f64; N], h: f64) -> [f64; N]
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
    {
        let mut k2 = [0.0; N];
        let mut k3 = [0.0; N];
        let mut k4 = [0.0; N];
        let mut k5 = [0.0; N];
        let mut k6 = [0.0; N];
        f(t + C2 * h, &axpy(y, h, &[(k1, A21)]), &mut k2);
        f(t + C3 * h, &axpy(y, h, &[(k1, A31), (&k2, A32)]), &mut k3);
        f(
            t + C4 * h,
            &axpy(y, h, &[(k1, A41), (&k2, A42), (&k3, A43)]),
            &mut k4,
        );
        f(
            t + C5 * h,
            &axpy(y, h, &[(k1, A51), (&k2, A52), (&k3, A53), (&k4, A54)]),
            &mut k5,
        );
        f(
            t + h,
            &axpy(
                y,
                h,
                &[(k1, A61), (&k2, A62), (&k3, A63), (&k4, A64), (&k5, A65)],
            ),
            &mut k6,
        );
        self.counters.rhs_evals += 5;
        axpy(
            y,
            h,
            &[(k1, A71), (&k3, A73), (&k4, A74), (&k5, A75), (&k6, A76)],
        )
    }

    /// Integrates from (t, y) towards `t_end`, stopping early at the first event: the
    /// first time an event function `g_j`, positive at the start of a step, reaches zero.
    /// `events` writes the M event values for a state; `on_step` sees each accepted
    /// step's dense output. On return, `y` and the returned time are the end point.
    pub fn integrate<F, G, O, const M: usize>(
        &mut self,
        f: &mut F,
        events: &mut G,
        on_step: &mut O,
        t0: f64,
        y: &mut [f64; N],
        t_end: f64,
    ) -> Result<(f64, Stop), IntegrationError>
    where
        F: FnMut(f64, &[f64; N], &mut [f64; N]),
        G: FnMut(f64, &[f64; N], &mut [f64; M]),
        O: FnMut(&Dense<N>, &[f64; N]),
    {
        let mut t = t0;
        if t_end <= t {
            return Ok((t, Stop::End));
        }
        if t_end - t <= 1e-14 * t.abs().max(1.0) {
            // A span below roundoff (an event a hair before a checkpoint): nothing to
            // integrate, and no step could resolve it.
            return Ok((t_end, Stop::End));
        }
        let mut k1 = [0.0; N];
        f(t, y, &mut k1);
        self.counters.rhs_evals += 1;
        let mut h = if self.h_next > 0.0 {
            self.h_next
        } else {
            self.initial_step(f, t, y, &k1, t_end - t)
        };
        let mut g_old = [0.0; M];
        events(t, y, &mut g_old);
        let mut steps = 0usize;
        let mut k2 = [0.0; N];
        let mut k3 = [0.0; N];
        let mut k4 = [0.0; N];
        let mut k5 = [0.0; N];
        let mut k6 = [0.0; N];
        let mut k7 = [0.0; N];
        let mut last_rejected = false;
        loop {
            if steps >= self.tol.max_steps {
                return Err(IntegrationError::StepBudget(self.tol.max_steps, t));
            }
            h = h.min(self.tol.h_max);
            let mut last = false;
            if t + h >= t_end || t + 1.01 * h >= t_end {
                h = t_end - t;
                last = true;
            }
            if h <= 1e-14 * t.abs().max(1.0) {
                return Err(IntegrationError::StepUnderflow(t));
            }
            let y2 = axpy(y, h, &[(&k1, A21)]);
            f(t + C2 * h, &y2, &mut k2);
            let y3 = axpy(y, h, &[(&k1, A31), (&k2, A32)]);
            f(t + C3 * h, &y3, &mut k3);
            let y4 = axpy(y, h, &[(&k1, A41), (&k2, A42), (&k3, A43)]);
            f(t + C4 * h, &y4, &mut k4);
            let y5 = axpy(y, h, &[(&k1, A51), (&k2, A52), (&k3, A53), (&k4, A54)]);
            f(t + C5 * h, &y5, &mut k5);
            let y6 = axpy(
                y,
                h,
                &[(&k1, A61), (&k2, A62), (&k3, A63), (&k4, A64), (&k5, A65)],
            );
            f(t + h, &y6, &mut k6);
            let y_new = axpy(
                y,
                h,
                &[(&k1, A71), (&k3, A73), (&k4, A74), (&k5, A75), (&k6, A76)],
            );
            f(t + h, &y_new, &mut k7);
            self.counters.rhs_evals += 6;
            let mut err = [0.0; N];
            for i in 0..N {
                err[i] = h
                    * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            }
            let en = self.error_norm(y, &y_new, &err);
            if !en.is_finite() {
                if !y_new.iter().all(|v| v.is_finite()) && h < 1e-10 {
                    return Err(IntegrationError::NonFinite(t));
                }
                h *= 0.1;
                self.counters.rejected += 1;
                last_rejected = true;
                steps += 1;
                continue;
            }
            if en > 1.0 {
                let fac = (0.9 * en.powf(-0.2)).max(0.2);
                h *= if last_rejected { fac.min(0.5) } else { fac };
                self.counters.rejected += 1;
                last_rejected = true;
                steps += 1;
                continue;
            }
            steps += 1;
            self.counters.steps += 1;
            last_rejected = false;
            // Dense output of the accepted step.
            let mut r = [[0.0; N]; 5];
            for i in 0..N {
                let ydiff = y_new[i] - y[i];
                let bspl = h * k1[i] - ydiff;
                r[0][i] = y[i];
                r[1][i] = ydiff;
                r[2][i] = bspl;
                r[3][i] = ydiff - h * k7[i] - bspl;
                r[4][i] = h
                    * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
            }
            let dense = Dense { t0: t, h, r };
            // The last step lands on t_end exactly (t + (t_end - t) need not equal t_end).
            let t_new = if last { t_end } else { t + h };
            let mut g_new = [0.0; M];
            events(t_new, &y_new, &mut g_new);
            // The earliest event whose function went from positive to <= 0.
            let mut first: Option<(usize, f64)> = None;
            for j in 0..M {
                if g_old[j] <= 0.0 && g_old[j] >= -EVENT_ZERO && g_new[j] < g_old[j] {
                    // The step started on the event surface (within roundoff, e.g. right
                    // after a jump onto a CVT bound) and leaves it outward: the event is
                    // at the start of the step, not missed.
                    if first.is_none_or(|(_, tf)| t < tf) {
                        first = Some((j, t));
                    }
                } else if g_old[j] > 0.0 && g_new[j] <= 0.0 {
                    let tj = locate(events, &dense, j, t, g_old[j], t_new, g_new[j]);
                    if first.is_none_or(|(_, tf)| tj < tf) {
                        first = Some((j, tj));
                    }
                }
            }
            let fac = if en == 0.0 {
                10.0
            } else {
                (0.9 * en.powf(-0.2)).clamp(0.2, 10.0)
            };
            self.h_next = h * fac;
            if let Some((j, tj)) = first {
                // The state at the event from a full step of length tj - t rather than from
                // the interpolant: states and quadratures stay mutually consistent to the
                // order of the method (this keeps the energy ledger closed).
                let ye = if tj > t {
                    self.plain_step(f, t, y, &k1, tj - t)
                } else {
                    *y
                };
                on_step(&dense_rescaled(&dense, tj), &ye);
                *y = ye;
                return Ok((tj, Stop::Event(j)));
            }
            on_step(&dense, &y_new);
            *y = y_new;
            t = t_new;
            g_old = g_new;
            if last {
                return Ok((t, Stop::End));
            }
            k1 = k7;
            h *= fac;
        }
    }
}

/// The dense output of a step cut short at `t_cut`, for observers: the same polynomial
/// restricted to [t0, t_cut] (reparametrised so that `at` keeps working).
fn dense_rescaled<const N: usize>(d: &Dense<N>, t_cut: f64) -> Dense<N> {
    // Sample the original polynomial (degree 4) at 5 points of the shorter interval and
    // refit in the same basis: simplest is to keep the original and clamp queries, which
    // `Dense::at` does not do; so refit exactly by Newton form on 5 nodes.
    let hc = t_cut - d.t0;
    if hc <= 0.0 {
        return *d;
    }
    // The basis y0 + th (r1 + (1-th)(r2 + th (r3 + (1-th) r4))) is a quartic in th;
    // compute its monomial coefficients in the new variable s = (t - t0)/hc = th * h/hc.
    let q = hc / d.h;
    let mut r = [[0.0; N]; 5];
    for i in 0..N {
        // Quartic p(th) = c0 + c1 th + c2 th² + c3 th³ + c4 th⁴.
        let (r0, r1, r2, r3, r4) = (d.r[0][i], d.r[1][i], d.r[2][i], d.r[3][i], d.r[4][i]);
        let c0 = r0;
        let c1 = r1 + r2;
        let c2 = -r2 + r3 + r4;
        let c3 = -r3 - 2.0 * r4;
        let c4 = r4;
        // In s: coefficients scale by q^k.
        let (b0, b1, b2, b3, b4) = (c0, c1 * q, c2 * q * q, c3 * q.powi(3), c4 * q.powi(4));
        // Convert monomial back to the Hairer basis: r0 = b0, and from
        // c1 = r1 + r2, c2 = -r2 + r3 + r4, c3 = -r3 - 2 r4, c4 = r4.
        let n4 = b4;
        let n3 = -b3 - 2.0 * n4;
        let n2 = n3 + n4 - b2;
        let n1 = b1 - n2;
        r[0][i] = b0;
        r[1][i] = n1;
        r[2][i] = n2;
        r[3][i] = n3;
        r[4][i] = n4;
    }
    Dense { t0: d.t0, h: hc, r }
}

/// Illinois (modified regula falsi) on the dense output; the bracket shrinks to ~1e-13 s.
fn locate<G, const N: usize, const M: usize>(
    events: &mut G,
    dense: &Dense<N>,
    j: usize,
    mut a: f64,
    mut ga: f64,
    mut b: f64,
    mut gb: f64,
) -> f64
where
    G: FnMut(f64, &[f64; N], &mut [f64; M]),
{
    let mut g = [0.0; M];
    let mut side = 0i32;
    for _ in 0..100 {
        if (b - a).abs() <= 1e-13 * b.abs().max(1.0) {
            break;
        }
        let c = (a * gb - b * ga) / (gb - ga);
        let c = if c.is_finite() && c > a && c < b {
            c
        } else {
            0.5 * (a + b)
        };
        events(c, &dense.at(c), &mut g);
        let gc = g[j];
        if gc > 0.0 {
            a = c;
            ga = gc;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            gb = gc;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        }
    }
    // The first time with g <= 0: `b`.
    b
}

/// One fixed-step classical RK4 step of dy/dt = f(t, y).
#[inline]
pub fn rk4_step<F, const N: usize>(f: &mut F, t: f64, y: &[f64; N], h: f64) -> [f64; N]
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
{
    let mut k1 = [0.0; N];
    let mut k2 = [0.0; N];
    let mut k3 = [0.0; N];
    let mut k4 = [0.0; N];
    f(t, y, &mut k1);
    f(t + 0.5 * h, &axpy(y, h, &[(&k1, 0.5)]), &mut k2);
    f(t + 0.5 * h, &axpy(y, h, &[(&k2, 0.5)]), &mut k3);
    f(t + h, &axpy(y, h, &[(&k3, 1.0)]), &mut k4);
    axpy(
        y,
        h,
        &[
            (&k1, 1.0 / 6.0),
            (&k2, 2.0 / 6.0),
            (&k3, 2.0 / 6.0),
            (&k4, 1.0 / 6.0),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tol(rtol: f64) -> Tolerances<2> {
        Tolerances {
            rtol,
            atol: [rtol; 2],
            rel_weight: [1.0; 2],
            h_max: 1.0,
            max_steps: 1_000_000,
        }
    }

    #[test]
    fn dense_rescaled_matches_original() {
        let mut dp = Dp5::new(tol(1e-8));
        let mut f = |_t: f64, y: &[f64; 2], dy: &mut [f64; 2]| {
            dy[0] = y[1];
            dy[1] = -y[0];
        };
        let mut last: Option<Dense<2>> = None;
        let mut y = [1.0, 0.0];
        dp.integrate::<_, _, _, 0>(
            &mut f,
            &mut |_, _, _| {},
            &mut |d, _| last = Some(*d),
            0.0,
            &mut y,
            1.0,
        )
        .unwrap();
        let d = last.unwrap();
        let cut = d.t0 + 0.37 * d.h;
        let r = dense_rescaled(&d, cut);
        for k in 0..=10 {
            let t = d.t0 + (cut - d.t0) * k as f64 / 10.0;
            let a = d.at(t);
            let b = r.at(t);
            assert!((a[0] - b[0]).abs() < 1e-14 && (a[1] - b[1]).abs() < 1e-14);
        }
    }
}

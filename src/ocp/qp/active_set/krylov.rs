//! GMRES on the exact KKT matrix K, preconditioned by the regularised factorisation
//! K_δ⁻¹: what finishes a solve whose iterative refinement converges slowly.
//!
//! Refinement x += K_δ⁻¹ (b − K x) contracts each error component by δ / (λ + δ),
//! where λ is an eigenvalue of the working set's J μ⁻¹ J'. Nearly dependent rows of W
//! (λ ≲ δ) and, at μ = 1e-6, a factorisation with much growth leave a few components
//! that contract slowly or not at all; K K_δ⁻¹ has its other eigenvalues at 1, so GMRES
//! removes those few in as many iterations, where refinement would take hundreds.

/// Krylov vectors per cycle: a few more than the slow components of one working set
/// (one or two in the joint tests' QPs, src/ocp/qp/joint_tests.rs).
pub(super) const KRYLOV_DIM: usize = 4;
/// Cycles of [`KRYLOV_DIM`] iterations at most.
const CYCLES: usize = 2;
/// A new Hessenberg column whose part outside the basis is below this share of its
/// length adds nothing the basis does not hold.
const DEPENDENT: f64 = 1e-12;

/// The Arnoldi basis and the Hessenberg matrix, allocated once per workspace.
pub(super) struct Gmres {
    len: usize,
    /// KRYLOV_DIM + 1 basis vectors of length `len`, one after another.
    basis: Vec<f64>,
    /// (KRYLOV_DIM + 1) × KRYLOV_DIM, column-major.
    h: Vec<f64>,
    /// The Givens rotations (cos, sin) applied to `h`.
    rotations: Vec<(f64, f64)>,
    /// The rotated right-hand side β e₁.
    g: Vec<f64>,
    w: Vec<f64>,
    u: Vec<f64>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn amax(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

impl Gmres {
    pub(super) fn new(len: usize) -> Gmres {
        Gmres {
            len,
            basis: vec![0.0; (KRYLOV_DIM + 1) * len],
            h: vec![0.0; (KRYLOV_DIM + 1) * KRYLOV_DIM],
            rotations: vec![(1.0, 0.0); KRYLOV_DIM],
            g: vec![0.0; KRYLOV_DIM + 1],
            w: vec![0.0; len],
            u: vec![0.0; len],
        }
    }

    /// Improves `x` towards K x = b until ‖b − K x‖∞ ≤ `tol`, the cycles are spent or a
    /// cycle does not halve the residual (a K x = b without solution, whose residual no
    /// method moves): `k(x, y)` writes y = K x, `m(v)` overwrites v with K_δ⁻¹ v. The
    /// residuals ‖b − K x‖∞ before and after.
    pub(super) fn improve(
        &mut self,
        x: &mut [f64],
        b: &[f64],
        mut k: impl FnMut(&[f64], &mut [f64]),
        mut m: impl FnMut(&mut [f64]),
        tol: f64,
    ) -> (f64, f64) {
        let len = self.len;
        let (mut first, mut last) = (None, f64::INFINITY);
        for cycle in 0..=CYCLES {
            k(x, &mut self.w);
            let (v0, _) = self.basis.split_at_mut(len);
            for ((v, b), kx) in v0.iter_mut().zip(b).zip(&self.w) {
                *v = b - kx;
            }
            let residual = amax(v0);
            first.get_or_insert(residual);
            let stalled = residual > 0.5 * last;
            last = residual;
            if residual <= tol || cycle == CYCLES || stalled {
                break;
            }
            let beta = dot(v0, v0).sqrt();
            v0.iter_mut().for_each(|v| *v /= beta);
            let used = self.arnoldi(beta, tol, &mut k, &mut m);
            self.update(x, used, &mut m);
        }
        (first.unwrap_or(last), last)
    }

    /// Builds the basis and the rotated Hessenberg matrix from the unit residual in the
    /// first basis vector; the number of columns used.
    fn arnoldi(
        &mut self,
        beta: f64,
        tol: f64,
        k: &mut impl FnMut(&[f64], &mut [f64]),
        m: &mut impl FnMut(&mut [f64]),
    ) -> usize {
        let (len, rows) = (self.len, KRYLOV_DIM + 1);
        self.g.iter_mut().for_each(|v| *v = 0.0);
        self.g[0] = beta;
        for j in 0..KRYLOV_DIM {
            self.u.copy_from_slice(&self.basis[j * len..(j + 1) * len]);
            m(&mut self.u);
            k(&self.u, &mut self.w);
            let col = &mut self.h[j * rows..(j + 1) * rows];
            for (i, hij) in col.iter_mut().enumerate().take(j + 1) {
                let v = &self.basis[i * len..(i + 1) * len];
                *hij = dot(&self.w, v);
                for (w, v) in self.w.iter_mut().zip(v) {
                    *w -= *hij * v;
                }
            }
            let norm = dot(&self.w, &self.w).sqrt();
            col[j + 1] = norm;
            if norm > 0.0 {
                let next = &mut self.basis[(j + 1) * len..(j + 2) * len];
                for (v, w) in next.iter_mut().zip(&self.w) {
                    *v = w / norm;
                }
            }
            for (i, &(c, s)) in self.rotations.iter().enumerate().take(j) {
                let (a, b) = (col[i], col[i + 1]);
                col[i] = c * a + s * b;
                col[i + 1] = -s * a + c * b;
            }
            let r = col[j].hypot(col[j + 1]);
            // A column the basis nearly spans (K singular, x0 + span nearly dependent)
            // would make the triangular solve blow up: the basis so far is the answer.
            let size = col[..=j + 1].iter().map(|v| v * v).sum::<f64>().sqrt();
            if r <= DEPENDENT * size {
                return j;
            }
            let (c, s) = (col[j] / r, col[j + 1] / r);
            self.rotations[j] = (c, s);
            col[j] = r;
            col[j + 1] = 0.0;
            self.g[j + 1] = -s * self.g[j];
            self.g[j] *= c;
            if self.g[j + 1].abs() <= tol || norm == 0.0 {
                return j + 1;
            }
        }
        KRYLOV_DIM
    }

    /// x += K_δ⁻¹ V y with y solving the rotated Hessenberg system of `used` columns.
    fn update(&mut self, x: &mut [f64], used: usize, m: &mut impl FnMut(&mut [f64])) {
        let (len, rows) = (self.len, KRYLOV_DIM + 1);
        for i in (0..used).rev() {
            let mut v = self.g[i];
            for j in i + 1..used {
                v -= self.h[j * rows + i] * self.g[j];
            }
            let diagonal = self.h[i * rows + i];
            self.g[i] = if diagonal != 0.0 { v / diagonal } else { 0.0 };
        }
        self.u.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..used {
            let y = self.g[j];
            for (u, v) in self.u.iter_mut().zip(&self.basis[j * len..(j + 1) * len]) {
                *u += y * v;
            }
        }
        m(&mut self.u);
        for (x, u) in x.iter_mut().zip(&self.u) {
            *x += u;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// K = [[1, 1], [1, 0]] (a KKT matrix of one variable, μ = 1, and one row)
    /// preconditioned by its regularised K_δ = [[1, 1], [1, -δ]] at δ = 1, inverted
    /// exactly: refinement would contract by δ / (1 + δ) = 1/2 a step, some 50 steps to
    /// rounding level; GMRES finishes at once.
    #[test]
    fn gmres_solves_what_a_poor_preconditioner_leaves() {
        let k = |x: &[f64], y: &mut [f64]| {
            y[0] = x[0] + x[1];
            y[1] = x[0];
        };
        let m = |v: &mut [f64]| {
            let (a, b) = (v[0], v[1]);
            v[0] = (a + b) / 2.0;
            v[1] = (a - b) / 2.0;
        };
        let b = [1.0, 2.0];
        let mut x = [0.0, 0.0];
        let (first, last) = Gmres::new(2).improve(&mut x, &b, k, m, 1e-14);
        assert!(first > 1.0 && last <= 1e-14, "{first:e} → {last:e}");
        // The solution: x0 = 2, x0 + x1 = 1.
        assert!(
            (x[0] - 2.0).abs() < 1e-13 && (x[1] + 1.0).abs() < 1e-13,
            "{x:?}"
        );
    }

    /// K x = b without solution (K = [[1, 0], [0, 0]], b = (1, 1), a preconditioner of
    /// δ = 1e-8 on the empty row): the residual's first component goes, the second no x
    /// moves; GMRES stops with it and x stays finite (the caller keeps its own x when
    /// GMRES made no progress).
    #[test]
    fn gmres_stops_on_a_residual_no_step_moves() {
        let k = |x: &[f64], y: &mut [f64]| {
            y[0] = x[0];
            y[1] = 0.0;
        };
        let m = |v: &mut [f64]| v[1] *= -1e8;
        let b = [1.0, 1.0];
        let mut x = [0.0, 0.0];
        let (first, last) = Gmres::new(2).improve(&mut x, &b, k, m, 1e-14);
        assert!(
            first == 1.0 && (last - 1.0).abs() < 1e-12,
            "{first:e} → {last:e}"
        );
        assert!((x[0] - 1.0).abs() < 1e-12 && x[1].is_finite(), "{x:?}");
    }
}

//! A scalar type for the right-hand side, so that one piece of code gives both values
//! (`f64`) and exact first derivatives (`Dual<N>`, forward-mode dual numbers) for the
//! optimiser's Jacobians.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// What the right-hand side needs of a number.
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// A constant: the value `v` with zero derivatives.
    fn cst(v: f64) -> Self;
    /// The value, derivatives dropped.
    fn value(self) -> f64;
    /// max(self, other) by value; the derivative follows the larger branch.
    fn max_s(self, other: Self) -> Self {
        if self.value() >= other.value() {
            self
        } else {
            other
        }
    }
    /// min(self, other) by value; the derivative follows the smaller branch.
    fn min_s(self, other: Self) -> Self {
        if self.value() <= other.value() {
            self
        } else {
            other
        }
    }
}

impl Scalar for f64 {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn value(self) -> f64 {
        self
    }
}

/// A value with its gradient with respect to N inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const N: usize> {
    /// The value (what the same computation in `f64` gives).
    pub v: f64,
    /// The gradient: `d[i]` is the derivative with respect to input i.
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// The i-th input variable with value `v`.
    pub fn var(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Dual { v, d }
    }
}

impl<const N: usize> Scalar for Dual<N> {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }
    #[inline(always)]
    fn value(self) -> f64 {
        self.v
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a += b;
        }
        Dual { v: self.v + o.v, d }
    }
}
impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (a, b) in d.iter_mut().zip(o.d) {
            *a -= b;
        }
        Dual { v: self.v - o.v, d }
    }
}
impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for i in 0..N {
            d[i] = self.d[i] * o.v + self.v * o.d[i];
        }
        Dual { v: self.v * o.v, d }
    }
}
impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        // The value divides, as f64 does (v · (1/o) differs in the last bit).
        let inv = 1.0 / o.v;
        let q = self.v / o.v;
        let mut d = [0.0; N];
        for i in 0..N {
            d[i] = (self.d[i] - q * o.d[i]) * inv;
        }
        Dual { v: q, d }
    }
}
impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut d = self.d;
        for a in d.iter_mut() {
            *a = -*a;
        }
        Dual { v: -self.v, d }
    }
}
impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: f64) -> Self {
        Dual {
            v: self.v + o,
            d: self.d,
        }
    }
}
impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        let mut d = self.d;
        for a in d.iter_mut() {
            *a *= o;
        }
        Dual { v: self.v * o, d }
    }
}
impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        let inv = 1.0 / o;
        let mut d = self.d;
        for a in d.iter_mut() {
            *a *= inv;
        }
        Dual { v: self.v / o, d }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dual_product_and_quotient_rules() {
        let x = Dual::<2>::var(3.0, 0);
        let y = Dual::<2>::var(2.0, 1);
        let f = x * x / y + x * 2.0; // x²/y + 2x
        assert!((f.v - 10.5).abs() < 1e-15);
        assert!((f.d[0] - (2.0 * 3.0 / 2.0 + 2.0)).abs() < 1e-15);
        assert!((f.d[1] - (-9.0 / 4.0)).abs() < 1e-15);
    }
}

/// A value with its gradient and Hessian with respect to N inputs (second-order
/// forward mode), for the optimiser's Lagrangian Hessians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual2<const N: usize> {
    /// The value (what the same computation in `f64` gives).
    pub v: f64,
    /// The gradient: `d[i]` is the derivative with respect to input i.
    pub d: [f64; N],
    /// The Hessian, symmetric: `h[i][j]` is the second derivative with respect to inputs
    /// i and j.
    pub h: [[f64; N]; N],
}

impl<const N: usize> Dual2<N> {
    /// The i-th input variable with value `v` (unit gradient, zero Hessian).
    pub fn var(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Dual2 {
            v,
            d,
            h: [[0.0; N]; N],
        }
    }
    fn recip(self) -> Self {
        let inv = 1.0 / self.v;
        let inv2 = inv * inv;
        let mut d = [0.0; N];
        let mut h = [[0.0; N]; N];
        for i in 0..N {
            d[i] = -self.d[i] * inv2;
            for j in 0..N {
                h[i][j] = -self.h[i][j] * inv2 + 2.0 * self.d[i] * self.d[j] * inv2 * inv;
            }
        }
        Dual2 { v: inv, d, h }
    }
}

impl<const N: usize> Scalar for Dual2<N> {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Dual2 {
            v,
            d: [0.0; N],
            h: [[0.0; N]; N],
        }
    }
    #[inline(always)]
    fn value(self) -> f64 {
        self.v
    }
}

impl<const N: usize> Add for Dual2<N> {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        for i in 0..N {
            self.d[i] += o.d[i];
            for j in 0..N {
                self.h[i][j] += o.h[i][j];
            }
        }
        self
    }
}
impl<const N: usize> Sub for Dual2<N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        self + (-o)
    }
}
impl<const N: usize> Neg for Dual2<N> {
    type Output = Self;
    fn neg(self) -> Self {
        self * -1.0
    }
}
impl<const N: usize> Mul for Dual2<N> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        let mut h = [[0.0; N]; N];
        for i in 0..N {
            d[i] = self.d[i] * o.v + self.v * o.d[i];
            for j in 0..N {
                h[i][j] = self.h[i][j] * o.v
                    + self.v * o.h[i][j]
                    + self.d[i] * o.d[j]
                    + o.d[i] * self.d[j];
            }
        }
        Dual2 {
            v: self.v * o.v,
            d,
            h,
        }
    }
}
impl<const N: usize> Div for Dual2<N> {
    type Output = Self;
    #[allow(clippy::suspicious_arithmetic_impl)] // a / b = a · (1/b), with the chain rule in recip
    fn div(self, o: Self) -> Self {
        self * o.recip()
    }
}
impl<const N: usize> Add<f64> for Dual2<N> {
    type Output = Self;
    fn add(mut self, o: f64) -> Self {
        self.v += o;
        self
    }
}
impl<const N: usize> Mul<f64> for Dual2<N> {
    type Output = Self;
    fn mul(mut self, o: f64) -> Self {
        self.v *= o;
        for i in 0..N {
            self.d[i] *= o;
            for j in 0..N {
                self.h[i][j] *= o;
            }
        }
        self
    }
}
impl<const N: usize> Div<f64> for Dual2<N> {
    type Output = Self;
    fn div(self, o: f64) -> Self {
        self * (1.0 / o)
    }
}

/// num-dual's forward-mode dual numbers as a [`Scalar`], only for the benchmark that
/// compares them with [`Dual`] (`cargo bench --features num-dual --bench dual`).
#[cfg(feature = "num-dual")]
impl<const N: usize> Scalar for num_dual::DualSVec64<N> {
    fn cst(v: f64) -> Self {
        num_dual::DualSVec64::from_re(v)
    }
    fn value(self) -> f64 {
        self.re
    }
}

#[cfg(test)]
mod second_order_tests {
    use super::*;

    #[test]
    fn dual2_hessian_of_x2_over_y() {
        let x = Dual2::<2>::var(3.0, 0);
        let y = Dual2::<2>::var(2.0, 1);
        let f = x * x / y;
        // d²/dx² = 2/y, d²/dxdy = -2x/y², d²/dy² = 2x²/y³.
        assert!((f.h[0][0] - 1.0).abs() < 1e-14);
        assert!((f.h[0][1] + 1.5).abs() < 1e-14);
        assert!((f.h[1][1] - 2.25).abs() < 1e-14);
    }
}

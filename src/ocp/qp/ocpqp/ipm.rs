//! [`RiccatiIpm`]: the Riccati interior point of `qp::riccati` on an [`OcpQp`], each
//! stage padded to one of two fixed sizes, with clarabel as the fallback.
//!
//! A QP whose stages all have at most 1 control, 5 states and 4 general rows (the
//! transcription's, and the SQP's stage form) runs on the kernel of those sizes; any
//! other on the kernel of [`MAX_NU`], [`MAX_NX`] and [`MAX_NG`]. Stage k's w = [u; x]
//! holds u_i in slot i and x_i in slot NU + i; its rows are the bounds of w, then the
//! general rows [D C]; the Hessian is [R S; Sᵀ Q] (R and Q symmetrised).

use nalgebra::SVector;

use super::super::riccati::{Complementarity, End, FixedIpm, FixedStage, Settings, Tolerances};
use super::problem::{OcpQp, Stage, MAX_NG, MAX_NU, MAX_NX};
use super::solution::{IpmSettings, OcpQpSolution, SolvedBy, Status};

/// The cold start's least slack (a side starts at its gap, or at this).
const SLACK_FLOOR: f64 = 1.0;

/// The small kernel's sizes: those of the SQP's stage form.
type Small = Padded<1, 5, 4, 6, 10>;
/// The large kernel's sizes: every stage [`OcpQp::new`] accepts.
type Large = Padded<MAX_NU, MAX_NX, MAX_NG, { MAX_NU + MAX_NX }, { MAX_NU + MAX_NX + MAX_NG }>;

/// A kernel and its padded stages.
#[derive(Debug, Clone)]
struct Padded<const NU: usize, const NX: usize, const NG: usize, const NW: usize, const NR: usize> {
    ipm: FixedIpm<NU, NX, NG, NW, NR>,
    stages: Vec<FixedStage<NU, NX, NG, NW, NR>>,
}

#[derive(Debug, Clone)]
enum Kernel {
    Small(Small),
    Large(Large),
}

/// The structured interior point solver: a workspace for one QP structure (the stage
/// dimensions and general rows), reused across solves without allocation. With the
/// fallback on (the default), a solve the method does not finish cleanly goes to
/// clarabel, which alone reports infeasibility.
#[derive(Debug, Clone)]
pub struct RiccatiIpm {
    settings: IpmSettings,
    shape: Vec<(usize, usize, usize)>,
    kernel: Kernel,
    solution: OcpQpSolution,
}

impl<const NU: usize, const NX: usize, const NG: usize, const NW: usize, const NR: usize>
    Padded<NU, NX, NG, NW, NR>
{
    fn fits(qp: &OcpQp) -> bool {
        qp.stages()
            .iter()
            .all(|s| s.nu() <= NU && s.nx() <= NX && s.ng() <= NG)
    }

    fn new(qp: &OcpQp, settings: &IpmSettings) -> Self {
        let kernel = Settings {
            aim: Tolerances {
                stationarity: settings.tol_stationarity,
                feasibility: settings.tol_feasibility,
                complementarity: settings.tol_complementarity,
            },
            max_iterations: settings.max_iterations as usize,
            regularization: settings.regularization,
            step_fraction: settings.step_fraction,
            slack_floor: SLACK_FLOOR,
            complementarity: Complementarity::OnThePoint,
        };
        Padded {
            ipm: FixedIpm::new(qp.len(), kernel),
            stages: vec![FixedStage::empty(); qp.len()],
        }
    }

    /// Writes the QP's stages into the padded ones.
    fn fill(&mut self, qp: &OcpQp) {
        for (d, st) in self.stages.iter_mut().zip(qp.stages()) {
            *d = FixedStage::empty();
            d.diagonal = false;
            let (nx, nu) = (st.nx, st.nu);
            for i in 0..nu {
                for j in 0..nu {
                    d.h[(i, j)] = 0.5 * (st.r[(i, j)] + st.r[(j, i)]);
                }
                for j in 0..nx {
                    d.h[(i, NU + j)] = st.s[(i, j)];
                    d.h[(NU + j, i)] = st.s[(i, j)];
                }
                d.g[i] = st.r_lin[i];
                (d.lo[i], d.hi[i]) = (st.lbu[i], st.ubu[i]);
            }
            for i in 0..nx {
                for j in 0..nx {
                    d.h[(NU + i, NU + j)] = 0.5 * (st.q[(i, j)] + st.q[(j, i)]);
                }
                d.g[NU + i] = st.q_lin[i];
                (d.lo[NU + i], d.hi[NU + i]) = (st.lbx[i], st.ubx[i]);
            }
            for c in 0..st.a.nrows() {
                for j in 0..nu {
                    d.ba[(c, j)] = st.b[(c, j)];
                }
                for j in 0..nx {
                    d.ba[(c, NU + j)] = st.a[(c, j)];
                }
                d.b[c] = st.b_off[c];
            }
            for r in 0..st.ng() {
                for j in 0..nu {
                    d.gr[(r, j)] = st.d[(r, j)];
                }
                for j in 0..nx {
                    d.gr[(r, NU + j)] = st.c[(r, j)];
                }
                (d.lo[NW + r], d.hi[NW + r]) = (st.lg[r], st.ug[r]);
            }
        }
    }

    /// Runs the interior point on `qp`, from `start` or cold, into `sol`.
    fn solve(
        &mut self,
        qp: &OcpQp,
        settings: &IpmSettings,
        start: Option<&OcpQpSolution>,
        sol: &mut OcpQpSolution,
    ) -> Status {
        self.fill(qp);
        match start {
            Some(s) => self.ipm.start_warm(
                &self.stages,
                |k| warm_point::<NU, NX, NW, NR>(qp.stages(), s, k),
                settings.warm_start_margin,
            ),
            None => self.ipm.start(&self.stages),
        };
        let stop = Tolerances {
            stationarity: settings.tol_stationarity,
            feasibility: settings.tol_feasibility,
            complementarity: settings.tol_complementarity,
        };
        let status = match self.ipm.advance(&self.stages, &stop) {
            End::Converged => Status::Solved,
            End::OutOfIterations => Status::MaxIterations,
            End::Failed => Status::NumericalError,
        };
        self.read(qp, sol);
        sol.status = status;
        status
    }

    /// Copies the iterate into the solution (multipliers per bound and row).
    fn read(&self, qp: &OcpQp, sol: &mut OcpQpSolution) {
        for (k, st) in qp.stages().iter().enumerate() {
            let w = self.ipm.w(k);
            for i in 0..st.nu {
                sol.u[k][i] = w[i];
                sol.lam_u[k][i] = self.ipm.lambda(k, i);
            }
            for i in 0..st.nx {
                sol.x[k][i] = w[NU + i];
                sol.lam_x[k][i] = self.ipm.lambda(k, NU + i);
            }
            for r in 0..st.ng() {
                sol.lam_g[k][r] = self.ipm.lambda(k, NW + r);
            }
            if let Some(pi) = sol.pi.get_mut(k) {
                for i in 0..pi.len() {
                    pi[i] = self.ipm.pi(k)[i];
                }
            }
        }
        sol.solved_by = SolvedBy::Riccati;
        sol.iterations = self.ipm.iterations() as u32;
        sol.objective = qp.objective(&sol.x, &sol.u);
    }
}

/// Stage k of a warm start in the padded layout: w, π and the net row multipliers.
fn warm_point<const NU: usize, const NX: usize, const NW: usize, const NR: usize>(
    stages: &[Stage],
    start: &OcpQpSolution,
    k: usize,
) -> (SVector<f64, NW>, SVector<f64, NX>, SVector<f64, NR>) {
    let st = &stages[k];
    let mut w = SVector::<f64, NW>::zeros();
    let mut lam = SVector::<f64, NR>::zeros();
    for i in 0..st.nu {
        w[i] = start.u[k][i];
        lam[i] = start.lam_u[k][i];
    }
    for i in 0..st.nx {
        w[NU + i] = start.x[k][i];
        lam[NU + i] = start.lam_x[k][i];
    }
    for r in 0..st.ng() {
        lam[NW + r] = start.lam_g[k][r];
    }
    let mut pi = SVector::<f64, NX>::zeros();
    if let Some(p) = start.pi.get(k) {
        for i in 0..p.len() {
            pi[i] = p[i];
        }
    }
    (w, pi, lam)
}

impl RiccatiIpm {
    /// A solver with its workspace for the structure of `qp`.
    pub fn new(qp: &OcpQp, settings: IpmSettings) -> RiccatiIpm {
        let kernel = if Small::fits(qp) {
            Kernel::Small(Small::new(qp, &settings))
        } else {
            Kernel::Large(Large::new(qp, &settings))
        };
        RiccatiIpm {
            settings,
            shape: qp.stages().iter().map(|s| (s.nx, s.nu, s.ng())).collect(),
            kernel,
            solution: OcpQpSolution::zeros(qp),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &IpmSettings {
        &self.settings
    }

    /// The last solve's solution.
    pub fn solution(&self) -> &OcpQpSolution {
        &self.solution
    }

    /// Solves `qp` (of the structure the solver was built for) from a cold start: w = 0,
    /// π = 0, slacks max(gap, 1), multipliers 1.
    pub fn solve(&mut self, qp: &OcpQp) -> Result<Status, super::OcpQpError> {
        self.check(qp)?;
        Ok(self.run(qp, None))
    }

    /// Solves `qp` starting from `start` (a previous solution of the same structure, e.g.
    /// the last sample's, shifted or not): its primal and dynamics multipliers, slacks and
    /// inequality multipliers pushed at least the warm-start margin into the cone.
    pub fn solve_warm(
        &mut self,
        qp: &OcpQp,
        start: &OcpQpSolution,
    ) -> Result<Status, super::OcpQpError> {
        self.check(qp)?;
        if !start.matches(qp) {
            return Err(super::OcpQpError::StructureMismatch);
        }
        Ok(self.run(qp, Some(start)))
    }

    fn check(&self, qp: &OcpQp) -> Result<(), super::OcpQpError> {
        let stages = qp.stages();
        let same = stages.len() == self.shape.len()
            && stages
                .iter()
                .zip(&self.shape)
                .all(|(st, &shape)| (st.nx, st.nu, st.ng()) == shape);
        if same {
            Ok(())
        } else {
            Err(super::OcpQpError::StructureMismatch)
        }
    }

    /// The interior point, then clarabel where it did not solve and the fallback is on.
    fn run(&mut self, qp: &OcpQp, start: Option<&OcpQpSolution>) -> Status {
        let (s, sol) = (&self.settings, &mut self.solution);
        let status = match &mut self.kernel {
            Kernel::Small(k) => k.solve(qp, s, start, sol),
            Kernel::Large(k) => k.solve(qp, s, start, sol),
        };
        if status != Status::Solved && s.fallback {
            let riccati_iterations = sol.iterations;
            *sol = super::clarabel_qp::solve_with_clarabel(qp, s.clarabel_tolerance, 200);
            sol.iterations += riccati_iterations;
        }
        sol.status
    }
}

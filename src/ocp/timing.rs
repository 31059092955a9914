//! Where an SQP run's time went, by part: the NLP's evaluations, the QPs' assembly and
//! each QP method.

/// Where the time went (also the per-combination timing of `solve --json`).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct SqpTiming {
    /// Constraint values and exact Jacobians (the RK4 sensitivities).
    pub evaluation_s: f64,
    /// Filling the QPs' data (the linearisation, the trust-region bounds), s.
    pub qp_assembly_s: f64,
    /// QP time, clarabel, the active-set prediction and the structured QP together.
    pub qp_solve_s: f64,
    /// Of `qp_solve_s`, the time in the active-set prediction (failed attempts included).
    pub qp_active_set_s: f64,
    /// Interior-point iterations of clarabel, over all QPs.
    pub qp_iterations: u32,
    /// QPs solved (second-order corrections and plain-QP attempts included).
    pub qp_solves: u32,
    /// Of those, in the plain form (no elastic slack).
    pub qp_plain_solves: u32,
    /// Of the plain ones, solved by the active-set prediction (one LDL solve, no
    /// interior-point run).
    pub qp_active_set_solves: u32,
    /// Of `qp_solve_s`, the time in the structured (Riccati) interior point and the
    /// prediction's solve on its active set (failed attempts included).
    pub qp_structured_s: f64,
    /// Of the plain QPs, solved that way: the structured interior point's active set,
    /// certified by the prediction (the rest of the plain QPs that are not the
    /// prediction's went to clarabel).
    pub qp_structured_solves: u32,
}

impl SqpTiming {
    /// Books a plain-QP attempt of the prediction, on its own guess or on the
    /// structured interior point's active set.
    pub(crate) fn book_prediction(&mut self, spent: f64, solved: bool, structured: bool) {
        self.qp_solve_s += spent;
        if structured {
            self.qp_structured_s += spent;
        } else {
            self.qp_active_set_s += spent;
        }
        if solved {
            self.qp_solves += 1;
            self.qp_plain_solves += 1;
            if structured {
                self.qp_structured_solves += 1;
            } else {
                self.qp_active_set_solves += 1;
            }
        }
    }

    /// Books an elastic-QP attempt of the active-set method (a real-time step's).
    pub(crate) fn book_elastic_active_set(&mut self, spent: f64, solved: bool) {
        self.qp_solve_s += spent;
        self.qp_active_set_s += spent;
        self.qp_solves += u32::from(solved);
    }

    /// Adds another run's time (a fallback solve).
    pub fn add(&mut self, o: &SqpTiming) {
        self.evaluation_s += o.evaluation_s;
        self.qp_assembly_s += o.qp_assembly_s;
        self.qp_solve_s += o.qp_solve_s;
        self.qp_active_set_s += o.qp_active_set_s;
        self.qp_iterations += o.qp_iterations;
        self.qp_solves += o.qp_solves;
        self.qp_plain_solves += o.qp_plain_solves;
        self.qp_active_set_solves += o.qp_active_set_solves;
        self.qp_structured_s += o.qp_structured_s;
        self.qp_structured_solves += o.qp_structured_solves;
    }
}

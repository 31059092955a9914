//! Studies that combine the optimiser, the tuner and the simulator: the comparison
//! table ([`compare`]), the time-versus-loss front ([`pareto`]) and the report's
//! comparison figures ([`seed_figures`]).

pub mod closed_loop;
pub mod compare;
pub mod design;
pub mod pareto;
pub mod seed_figures;

use std::sync::Arc;

use rayon::prelude::*;

use crate::error::KersError;
use crate::sim::controller::Controller;
use crate::tune::cost::Evaluator;
use crate::tune::gains::ControllerKind;
use crate::tune::optimise::{tune, GainAtBound, Silent, TuneSettings};

/// The baselines every study sets against the optimum: the P, PI and constant-force
/// controllers the optimum must dominate, and the report's nonlinear errors (report
/// §7.1.1, §7.2.1; docs/model.md §6).
pub const BASELINES: [&str; 10] = [
    "p:10",
    "p:25",
    "p:50",
    "p:100",
    "pi:50,1",
    "const:2500",
    "const:5000",
    "const:10000",
    "p2:10",
    "p3:10",
];

/// What a row of a study is: the optimum, a fixed baseline controller, or a controller
/// tuned on the problem (JSON: "optimum", "baseline", "tuned").
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RowKind {
    /// The OCP's optimal profile, re-simulated by the simulator.
    Optimum,
    /// One of the fixed controllers of [`BASELINES`].
    Baseline,
    /// A P, PI or PID controller tuned on the problem by Nelder–Mead.
    Tuned,
}

impl RowKind {
    /// The kind's name, as in the JSON: `optimum`, `baseline` or `tuned`.
    pub fn name(self) -> &'static str {
        match self {
            RowKind::Optimum => "optimum",
            RowKind::Baseline => "baseline",
            RowKind::Tuned => "tuned",
        }
    }
}

/// A controller shown next to the optimum.
#[derive(Debug, Clone)]
pub struct Named {
    /// The row's name: the spec for a baseline (`p:50`), `tuned p`, `tuned pi`, ... for a
    /// tuned one.
    pub name: String,
    /// Baseline or tuned.
    pub kind: RowKind,
    /// The family a tuned controller was tuned in.
    pub tuned: Option<ControllerKind>,
    /// The controller to simulate.
    pub controller: Controller,
    /// A tuned controller's gains that ended on a bound of the search box.
    pub at_bounds: Vec<GainAtBound>,
}

/// [`BASELINES`], then each of `kinds` tuned by Nelder–Mead on `tuner` (in parallel).
pub fn study_controllers(
    tuner: &Evaluator,
    kinds: &[ControllerKind],
) -> Result<Vec<Named>, KersError> {
    let mut named: Vec<Named> = BASELINES
        .iter()
        .map(|s| {
            Ok(Named {
                name: s.to_string(),
                kind: RowKind::Baseline,
                tuned: None,
                controller: s.parse::<Controller>()?,
                at_bounds: Vec::new(),
            })
        })
        .collect::<Result<_, KersError>>()?;
    let tuned: Vec<Named> = kinds
        .par_iter()
        .map(|&k| {
            let run = tune(tuner, k, &[], &TuneSettings::default(), Arc::new(Silent))?;
            Ok(Named {
                name: format!("tuned {k}"),
                kind: RowKind::Tuned,
                tuned: Some(k),
                controller: k.controller(&run.gain_vector),
                at_bounds: run.at_bounds,
            })
        })
        .collect::<Result<_, KersError>>()?;
    named.extend(tuned);
    Ok(named)
}

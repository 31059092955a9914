//! The CFT ratio and gear a command runs on, when it runs one combination: the one rule
//! every command (simulate, tune, sweep, compare, pareto, closed-loop, design) and the
//! Python package follow.
//!
//! `--cft` and `--gear` are taken as given. What is not given is the optimum's: the best
//! solved combination of the problem's OCP over its choices (within what was given), so
//! that every command scores the same ratio `solve` and `tune` call best. A problem
//! without an objective has no optimum: the scenario's `scenario.cft_index` and
//! `scenario.gear` then, as they are when no combination of the OCP solves.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::KersError;
use crate::ocp::solve::{Combination, Solution, SolveObserver};
use crate::problem::Problem;
use crate::tune::job::optimum_for_observed;

/// Where the ratio, or the gear, of a run came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// Given: `--cft` or `--gear` (`cft=`, `gear=` in Python).
    Asked,
    /// The optimum's: the best solved combination of the problem's OCP.
    Optimum,
    /// The scenario's (`scenario.cft_index`, `scenario.gear`): the problem has no
    /// objective.
    Scenario,
    /// The scenario's, because no combination of the problem's OCP solved.
    ScenarioOptimumUnsolved,
}

impl Source {
    /// The name, as the JSON and CSV write it (`asked`, `optimum`, `scenario`,
    /// `scenario-optimum-unsolved`).
    pub fn name(self) -> &'static str {
        match self {
            Source::Asked => "asked",
            Source::Optimum => "optimum",
            Source::Scenario => "scenario",
            Source::ScenarioOptimumUnsolved => "scenario-optimum-unsolved",
        }
    }

    /// Whose choice it is, as a phrase ("the optimum's").
    fn whose(self) -> &'static str {
        match self {
            Source::Asked => "as asked",
            Source::Optimum => "the optimum's",
            Source::Scenario | Source::ScenarioOptimumUnsolved => "the scenario's",
        }
    }

    /// Why the scenario's, where it is ("the problem has no objective").
    fn why(self) -> Option<&'static str> {
        match self {
            Source::Scenario => Some("the problem has no objective"),
            Source::ScenarioOptimumUnsolved => Some("no combination of the optimum solved"),
            Source::Asked | Source::Optimum => None,
        }
    }
}

/// Where the ratio and the gear of a run came from (JSON: `cft_source`, `gear_source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChosenBy {
    /// Where the CFT ratio index j came from.
    #[serde(rename = "cft_source")]
    pub cft: Source,
    /// Where the gear came from.
    #[serde(rename = "gear_source")]
    pub gear: Source,
}

impl ChosenBy {
    /// Both given.
    pub const ASKED: ChosenBy = ChosenBy {
        cft: Source::Asked,
        gear: Source::Asked,
    };

    /// The run's combination and where it came from, for a summary line: "j = 3
    /// (tau_k = 0.2329), gear 7: the optimum's ratio and gear".
    pub fn describe(&self, cft_index: usize, tau_k: f64, gear: usize) -> String {
        format!("j = {cft_index} (tau_k = {tau_k:.4}), gear {gear}: {self}")
    }
}

impl fmt::Display for ChosenBy {
    /// "the optimum's ratio and gear", "ratio as asked (--cft), the optimum's gear on
    /// it", ...
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (c, g) = (self.cft, self.gear);
        let words = if c == g && c == Source::Asked {
            "ratio and gear as asked (--cft, --gear)".to_string()
        } else if c == g {
            format!("{} ratio and gear", c.whose())
        } else {
            let ratio = match (c, g) {
                (Source::Asked, _) => "ratio as asked (--cft)".to_string(),
                (Source::Optimum, Source::Asked) => "the optimum's ratio in that gear".into(),
                _ => format!("{} ratio", c.whose()),
            };
            let gear = match (g, c) {
                (Source::Asked, _) => "gear as asked (--gear)".to_string(),
                (Source::Optimum, Source::Asked) => "the optimum's gear on that ratio".into(),
                _ => format!("{} gear", g.whose()),
            };
            format!("{ratio}, {gear}")
        };
        let why = c.why().or(g.why());
        match why {
            Some(w) => write!(f, "{words} ({w})"),
            None => f.write_str(&words),
        }
    }
}

/// The combination a run is on: the ratio and gear, where they came from, and the OCP
/// solved to choose them.
#[derive(Debug, Clone)]
pub struct Chosen {
    /// The CFT ratio index j.
    pub cft_index: usize,
    /// Its CFT ratio tau_k,j (−).
    pub tau_k: f64,
    /// The gear.
    pub gear: usize,
    /// Where the ratio and the gear came from.
    pub by: ChosenBy,
    /// The OCP solved to choose them (None: both were given, or the problem has no
    /// objective).
    pub solution: Option<Solution>,
}

impl Chosen {
    /// "j = 3 (tau_k = 0.2329), gear 7: the optimum's ratio and gear".
    pub fn describe(&self) -> String {
        self.by.describe(self.cft_index, self.tau_k, self.gear)
    }

    /// The ratio and gear as arguments of the functions that default to the
    /// scenario's ([`Problem::plant`], [`crate::tune::Evaluator::new`]): None where they
    /// are the scenario's, so that an error names the scenario's field rather than an
    /// option the user did not give.
    pub fn args(&self) -> (Option<usize>, Option<usize>) {
        let given = |v: usize, s: Source| matches!(s, Source::Asked | Source::Optimum).then_some(v);
        (
            given(self.cft_index, self.by.cft),
            given(self.gear, self.by.gear),
        )
    }

    /// The problem's OCP solved on this combination and the combination in it (None
    /// without an objective): the solve that chose it, or a solve of this one alone.
    pub fn optimum(
        &self,
        problem: &Problem,
        observer: &dyn SolveObserver,
    ) -> Result<Option<(Solution, Combination)>, KersError> {
        let here = |s: &Solution| {
            s.combinations
                .iter()
                .find(|c| c.cft_index == self.cft_index && c.gear == self.gear)
                .cloned()
        };
        if let Some(c) = self.solution.as_ref().and_then(here) {
            return Ok(self.solution.clone().map(|s| (s, c)));
        }
        let Some(sol) =
            optimum_for_observed(problem, Some(self.cft_index), Some(self.gear), observer)?
        else {
            return Ok(None);
        };
        let c = here(&sol).ok_or_else(|| {
            KersError::Numerical("the solve has no result for its one combination".into())
        })?;
        Ok(Some((sol, c)))
    }
}

/// The ratio and gear to run `problem` on: `cft` and `gear` where given, else the
/// optimum's (see the module documentation).
///
/// # Errors
///
/// A failed solve, or nothing the car can be in at the trigger among the combinations
/// asked for.
pub fn choose(
    problem: &Problem,
    cft: Option<usize>,
    gear: Option<usize>,
) -> Result<Chosen, KersError> {
    choose_observed(problem, cft, gear, &())
}

/// [`choose`], the optimum's solve (when it runs) watched by `observer`.
pub fn choose_observed(
    problem: &Problem,
    cft: Option<usize>,
    gear: Option<usize>,
    observer: &dyn SolveObserver,
) -> Result<Chosen, KersError> {
    let no_objective = problem.file().objective.is_none();
    let solution = if (cft.is_some() && gear.is_some()) || no_objective {
        None
    } else {
        optimum_for_observed(problem, cft, gear, observer)?
    };
    let best = solution
        .as_ref()
        .and_then(|s| s.best.as_ref())
        .filter(|b| b.status.is_solved());
    let fallback = if no_objective {
        Source::Scenario
    } else {
        Source::ScenarioOptimumUnsolved
    };
    let pick = |asked: Option<usize>, optimum: Option<usize>| match (asked, optimum) {
        (Some(v), _) => (Some(v), Source::Asked),
        (None, Some(v)) => (Some(v), Source::Optimum),
        (None, None) => (None, fallback),
    };
    let (j, cft_source) = pick(cft, best.map(|b| b.cft_index));
    let (g, gear_source) = pick(gear, best.map(|b| b.gear));
    let plant = problem.plant(j, g)?;
    Ok(Chosen {
        cft_index: plant.cft_index,
        tau_k: plant.tau_k,
        gear: plant.gear,
        by: ChosenBy {
            cft: cft_source,
            gear: gear_source,
        },
        solution,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_json_names() {
        use Source::*;
        for s in [Asked, Optimum, Scenario, ScenarioOptimumUnsolved] {
            assert_eq!(
                serde_json::to_string(&s).unwrap(),
                format!("\"{}\"", s.name())
            );
        }
    }

    #[test]
    fn descriptions_name_each_source() {
        let d = |cft, gear| ChosenBy { cft, gear }.to_string();
        use Source::*;
        assert_eq!(d(Optimum, Optimum), "the optimum's ratio and gear");
        assert_eq!(d(Asked, Asked), "ratio and gear as asked (--cft, --gear)");
        assert_eq!(
            d(Scenario, Scenario),
            "the scenario's ratio and gear (the problem has no objective)"
        );
        assert_eq!(
            d(Asked, Optimum),
            "ratio as asked (--cft), the optimum's gear on that ratio"
        );
        assert_eq!(
            d(Optimum, Asked),
            "the optimum's ratio in that gear, gear as asked (--gear)"
        );
        assert_eq!(
            d(Asked, ScenarioOptimumUnsolved),
            "ratio as asked (--cft), the scenario's gear (no combination of the optimum solved)"
        );
    }
}

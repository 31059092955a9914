//! The MPC's real-time step allocates nothing: its vectors, the QP workspaces and the
//! factorisation are made before the event (or at its first sample) and reused. Counted
//! by the test binary's counting allocator (`counting`).

use kers_opt::control::mpc::Mpc;
use kers_opt::control::{run_loop, LoopSettings, Measurement, SampledController, ScenarioSet};
use kers_opt::ocp::solve::CombinationSolver;
use kers_opt::problem::{load_problem, Objective};

use crate::counting::allocations;

/// The MPC, with the allocations of each sample that ran its real-time step.
struct Counted {
    mpc: Mpc,
    qp_samples: Vec<usize>,
}

impl SampledController for Counted {
    fn prepare(&mut self, m: &Measurement) {
        self.mpc.prepare(m);
    }
    fn command(&mut self, m: &Measurement) -> f64 {
        let before = allocations();
        let u = self.mpc.command(m);
        let made = allocations() - before;
        if self.mpc.last_step_ran_qp() == Some(true) {
            self.qp_samples.push(made);
        }
        u
    }
}

/// On min-dissipation-charge and min-time-charge, j = 3, with the estimator, on the
/// nominal plant and on the robust set's first and last plants: after the first sample
/// (which makes the SQP workspace when the plan at the trigger did not leave one), no
/// sample that runs the real-time step allocates.
#[test]
fn the_real_time_step_allocates_nothing() {
    for (name, goal) in [
        ("min-dissipation-charge", Objective::MinDissipation),
        ("min-time-charge", Objective::MinTime),
    ] {
        let p = load_problem(name, &[]).unwrap();
        let set = CombinationSolver::new(&p, 3, 7).unwrap().constraints();
        let at = p.trigger_state().unwrap();
        let mpc = Mpc::new(&p, 3, 7, set, 1e-3, 1).unwrap().with_estimator();
        let nominal = ScenarioSet::Nominal.build(&p, 3, 7, &at, &set).unwrap();
        let robust = ScenarioSet::Robust.build(&p, 3, 7, &at, &set).unwrap();
        let plants = [&nominal[0], &robust[0], &robust[robust.len() - 1]];
        for sc in plants {
            let mut c = Counted {
                mpc: mpc.clone(),
                qp_samples: Vec::new(),
            };
            run_loop(sc, &mut c, &LoopSettings::default(), &set, goal).unwrap();
            let tag = format!("{name}, {}", sc.name);
            assert!(c.qp_samples.len() > 100, "{tag}: {}", c.qp_samples.len());
            let allocating: Vec<_> = c.qp_samples[1..]
                .iter()
                .enumerate()
                .filter(|(_, n)| **n > 0)
                .take(5)
                .collect();
            assert!(
                allocating.is_empty(),
                "{tag}: (sample, allocations) {allocating:?}"
            );
        }
    }
}

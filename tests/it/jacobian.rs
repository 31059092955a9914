//! The transcription's exact Jacobian (dual numbers) against central finite differences,
//! on every constraint row, for the six built-in optimal-control problems, at seeded
//! random points near the SQP solution of the best combination (and, on discharge, of one
//! more combination with a slip phase), to 1e-6 relative to each row's scale.
//!
//! The locked dynamics contain a `min` (the clutch capacity), the phase-3 CVT ratio is
//! clamped to its range, and the engine's rev limiter has kinks, so a point can sit within a step of a kink. An entry that misses at
//! the step h is checked again at h / 100; one that still misses is skipped as a kink only
//! when its one-sided differences disagree with each other and the exact value matches one
//! of them. Every such entry is counted, and their share must stay below 1 % of the
//! Jacobian's nonzeros, so that the test can still fail.

use kers_opt::model::plant::Direction;
use kers_opt::ocp::solve::{combination_nlp, solve_problem};
use kers_opt::ocp::sqp::{self, Nlp, SqpSettings, SqpStatus};
use kers_opt::ocp::transcription::Transcription;
use kers_opt::problem::{load_problem, Problem};
use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Agreement asked of every entry, relative to max(1, max_j |J_ij|) of its row.
const TOL: f64 = 1e-6;
/// Random points per combination.
const POINTS: usize = 3;
/// Half-width of the uniform perturbation of z*, in scaled variables.
const PERTURBATION: f64 = 1e-3;
/// Central-difference step, relative to max(1, |z_j|). Of 1e-4 ... 1e-8, 1e-5 is the most
/// accurate here (worst 1.4e-10 of the row scale; 1e-6 gives 1.0e-9, roundoff-bound).
const STEP: f64 = 1e-5;
/// The finer step a missed entry is checked again at, relative to STEP.
const REFINE: f64 = 1e-2;
/// Largest share of the nonzeros that may be skipped as kinks.
const MAX_KINK_SHARE: f64 = 0.01;

/// One compared entry.
#[derive(Debug, Clone, Copy)]
struct Entry {
    combination: (usize, usize),
    point: usize,
    row: usize,
    col: usize,
    exact: f64,
    fd: f64,
    /// |fd - exact| / row scale.
    rel: f64,
}

impl std::fmt::Display for Entry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "cft {} gear {} point {}: row {} col {}: exact {:.12e}, central difference {:.12e} \
             (|diff| / row scale = {:.3e})",
            self.combination.0,
            self.combination.1,
            self.point,
            self.row,
            self.col,
            self.exact,
            self.fd,
            self.rel
        )
    }
}

#[derive(Debug, Default)]
struct Report {
    points: usize,
    /// Structural nonzeros of the Jacobian, summed over the points.
    nonzeros: usize,
    /// Dense entries compared (every row × every column).
    compared: usize,
    /// Entries that missed at STEP and agreed at the refined step.
    refined: usize,
    /// Entries skipped as kinks (one-sided differences disagree, the exact value is one),
    /// with the forward and backward differences.
    kinks: Vec<(Entry, f64, f64)>,
    /// The worst accepted entry.
    worst: Option<Entry>,
    /// Real mismatches.
    failures: Vec<Entry>,
    slip_combinations: usize,
    locked_only_combinations: usize,
}

impl Report {
    fn accept(&mut self, e: Entry) {
        if self.worst.is_none_or(|w| e.rel > w.rel) {
            self.worst = Some(e);
        }
    }
}

/// Constraint values at z.
fn values(tr: &Transcription, z: &[f64], jac: &mut Vec<(usize, usize, f64)>) -> Vec<f64> {
    let mut c = vec![0.0; tr.m_eq() + tr.m_ineq()];
    tr.eval(z, &mut c, jac);
    c
}

/// Constraint values at z with z_j moved to v.
fn values_at(
    tr: &Transcription,
    z: &mut [f64],
    j: usize,
    v: f64,
    jac: &mut Vec<(usize, usize, f64)>,
) -> Vec<f64> {
    let old = z[j];
    z[j] = v;
    let c = values(tr, z, jac);
    z[j] = old;
    c
}

/// Checks every entry of the Jacobian at z.
fn check_point(
    tr: &Transcription,
    z: &[f64],
    combination: (usize, usize),
    point: usize,
    rep: &mut Report,
) {
    let n = tr.n();
    let m = tr.m_eq() + tr.m_ineq();
    let mut scratch = Vec::new();
    let mut triplets = Vec::new();
    let c0 = values(tr, z, &mut triplets);
    // The values-only evaluation a real-time step's trial point takes is the same
    // arithmetic without the derivatives: the same numbers, to the bit.
    let mut plain = vec![f64::NAN; m];
    tr.values(z, &mut plain);
    for (r, (a, b)) in plain.iter().zip(&c0).enumerate() {
        assert!(
            a.to_bits() == b.to_bits(),
            "{combination:?}, point {point}: row {r} ({}): values {a:e}, eval {b:e}",
            tr.describe_row(r, z)
        );
    }
    // Dense Jacobian, duplicates summed.
    let mut jd = vec![vec![0.0; n]; m];
    let mut pattern = std::collections::HashSet::new();
    for &(r, c, v) in &triplets {
        assert!(r < m && c < n, "triplet ({r}, {c}) outside {m} x {n}");
        jd[r][c] += v;
        pattern.insert((r, c));
    }
    rep.points += 1;
    rep.nonzeros += pattern.len();
    rep.compared += m * n;
    let scale: Vec<f64> = jd
        .iter()
        .map(|row| row.iter().fold(1.0f64, |a, v| a.max(v.abs())))
        .collect();
    let mut zz = z.to_vec();
    for j in 0..n {
        let h = STEP * z[j].abs().max(1.0);
        let (zp, zm) = (z[j] + h, z[j] - h);
        let cp = values_at(tr, &mut zz, j, zp, &mut scratch);
        let cm = values_at(tr, &mut zz, j, zm, &mut scratch);
        // The finer evaluations, made once per column when some row needs them.
        let mut fine: Option<(f64, f64, Vec<f64>, Vec<f64>)> = None;
        for i in 0..m {
            let exact = jd[i][j];
            let fd = (cp[i] - cm[i]) / (zp - zm);
            let entry = |fd: f64| Entry {
                combination,
                point,
                row: i,
                col: j,
                exact,
                fd,
                rel: (fd - exact).abs() / scale[i],
            };
            let e = entry(fd);
            if e.rel <= TOL {
                rep.accept(e);
                continue;
            }
            let (zp2, zm2, cp2, cm2) = fine.get_or_insert_with(|| {
                let hs = h * REFINE;
                let (zp2, zm2) = (z[j] + hs, z[j] - hs);
                let cp2 = values_at(tr, &mut zz, j, zp2, &mut scratch);
                let cm2 = values_at(tr, &mut zz, j, zm2, &mut scratch);
                (zp2, zm2, cp2, cm2)
            });
            let e2 = entry((cp2[i] - cm2[i]) / (*zp2 - *zm2));
            if e2.rel <= TOL {
                // A kink between h / 100 and h from z (or a large third derivative): the
                // finer central difference agrees.
                rep.refined += 1;
                rep.accept(e2);
                continue;
            }
            let fwd = entry((cp2[i] - c0[i]) / (*zp2 - z[j]));
            let bwd = entry((c0[i] - cm2[i]) / (z[j] - *zm2));
            let sides_disagree = (fwd.fd - bwd.fd).abs() / scale[i] > 10.0 * TOL;
            if sides_disagree && fwd.rel.min(bwd.rel) <= TOL {
                rep.kinks.push((e, fwd.fd, bwd.fd));
            } else {
                rep.failures.push(e);
            }
        }
    }
}

/// The solver settings `solve` uses for this problem.
fn settings(p: &Problem) -> SqpSettings {
    SqpSettings::of(&p.file().solver).expect("a valid problem's solver settings")
}

/// Random points near the solution of each combination, checked.
fn check_problem(name: &str, overrides: &[&str], seed: u64) {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let p = load_problem(name, &o).expect("built-in problem loads");
    let sol = solve_problem(&p, None, None).expect("solve runs");
    let best = sol.best.as_ref().expect("a best combination");
    assert!(best.status.is_solved(), "{name}: best not solved");
    let mut combos = vec![(best.cft_index, best.gear)];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut rep = Report::default();
    for k in 0.. {
        let Some(&(cft, gear)) = combos.get(k) else {
            break;
        };
        let (tr, z0) = combination_nlp(&p, cft, gear)
            .unwrap_or_else(|e| panic!("{name}: cft {cft} gear {gear}: {e}"));
        // On discharge the best combination may have no slip phase (min-dissipation's
        // does not): one more, with a slip phase.
        if k == 0 && tr.plant.direction == Direction::Discharge && (cft, gear) != (7, 7) {
            combos.push((7, 7));
        }
        let res = sqp::solve(&tr, &z0, &settings(&p), &mut ());
        assert_eq!(
            res.status,
            SqpStatus::Solved,
            "{name}: cft {cft} gear {gear}: the SQP does not solve"
        );
        if tr.layout.has_slip {
            rep.slip_combinations += 1;
        } else {
            rep.locked_only_combinations += 1;
        }
        let (lb, ub) = tr.bounds();
        for point in 0..POINTS {
            let z: Vec<f64> = res
                .z
                .iter()
                .enumerate()
                .map(|(j, v)| {
                    // Uniform in [-1, 1) from the top 53 bits.
                    let u = (rng.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0;
                    (v + PERTURBATION * u).clamp(lb[j], ub[j])
                })
                .collect();
            check_point(&tr, &z, (cft, gear), point, &mut rep);
        }
    }
    let share = rep.kinks.len() as f64 / rep.nonzeros as f64;
    let worst = rep.worst.map_or("none".into(), |w| w.to_string());
    let name = if overrides.is_empty() {
        name.to_string()
    } else {
        format!("{name} with {}", overrides.join(", "))
    };
    eprintln!(
        "{name}: {} combinations ({} with slip), {} points, {} nonzeros, {} entries compared; \
         worst accepted: {worst}; {} agreed only at the finer step; {} skipped as kinks \
         ({:.4} % of the nonzeros)",
        combos.len(),
        rep.slip_combinations,
        rep.points,
        rep.nonzeros,
        rep.compared,
        rep.refined,
        rep.kinks.len(),
        100.0 * share,
    );
    for (k, fwd, bwd) in rep.kinks.iter().take(5) {
        eprintln!("  kink: {k}; one-sided: forward {fwd:.12e}, backward {bwd:.12e}");
    }
    assert!(
        rep.slip_combinations > 0,
        "{name}: no combination with a slip phase was checked"
    );
    if let Some(w) = rep.failures.iter().max_by(|a, b| a.rel.total_cmp(&b.rel)) {
        panic!(
            "{name}: {} Jacobian entries disagree with central differences beyond {TOL:e} \
             (relative to the row scale); worst: {w}",
            rep.failures.len()
        );
    }
    assert!(
        share < MAX_KINK_SHARE,
        "{name}: {} of {} nonzeros ({:.3} %) skipped as kinks, more than {} %; first: {}",
        rep.kinks.len(),
        rep.nonzeros,
        100.0 * share,
        100.0 * MAX_KINK_SHARE,
        rep.kinks[0].0
    );
}

#[test]
fn jacobian_min_time_charge() {
    check_problem("min-time-charge", &[], 1);
}

#[test]
fn jacobian_min_dissipation_charge() {
    check_problem("min-dissipation-charge", &[], 2);
}

#[test]
fn jacobian_max_recovery_charge() {
    check_problem("max-recovery-charge", &[], 3);
}

#[test]
fn jacobian_min_time_discharge() {
    check_problem("min-time-discharge", &[], 4);
}

#[test]
fn jacobian_min_dissipation_discharge() {
    check_problem("min-dissipation-discharge", &[], 5);
}

#[test]
fn jacobian_max_boost_discharge() {
    check_problem("max-boost-discharge", &[], 6);
}

/// None of the six sets a power cap, so neither the PowerCap rows nor the cap's `min`
/// inside the locked dynamics are exercised there; two charge problems with a cap that
/// binds (on 20 to 30 of the 50 locked start nodes at the checked points) do both.
#[test]
fn jacobian_with_a_binding_power_cap() {
    check_problem(
        "max-recovery-charge",
        &["constraints.power_cap_w=100000"],
        7,
    );
    check_problem("min-time-charge", &["constraints.power_cap_w=200000"], 8);
}

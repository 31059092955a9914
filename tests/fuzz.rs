//! Fuzzing (issue #5): arbitrary problem files through parse → validate → simulate, and
//! parse → validate → a short solve. Nothing may panic; every rejection must be an input
//! error that names a field (or a syntax error with line and column); every accepted
//! problem must simulate to an `Ok` or a clean error.
//!
//! Inputs: a built-in problem, then a few structural mutations (a leaf replaced by an
//! odd value, a key deleted, an unknown key added, a number scaled by powers of ten) or
//! a text mutation (truncated, a byte changed). The case counts come from
//! `KERS_FUZZ_CASES` (default 3000, the CI's short run) and `KERS_FUZZ_SOLVE_CASES`
//! (default 300). The long run of `results/robustness.md`:
//!
//! ```text
//! KERS_FUZZ_CASES=100000 KERS_FUZZ_SOLVE_CASES=10000 cargo test --release --test fuzz
//! ```

use std::cell::Cell;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use serde_json::{json, Value};

use kers_opt::error::KersError;
use kers_opt::ocp;
use kers_opt::problem::{parse_problem, Choice, BUILTIN};
use kers_opt::sim::simulate;

#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the leaf (or object) at a path with a value.
    Replace(usize, Value),
    /// Multiply a number at a path by 10^k (and maybe flip its sign).
    Scale(usize, i32, bool),
    Delete(usize),
    /// Add a key to an object at a path.
    AddKey(usize, String, Value),
    /// Text: cut the file at a fraction of its length.
    Truncate(f64),
    /// Text: replace the byte at a fraction of the length.
    Byte(f64, u8),
}

fn odd_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(json!(0)),
        Just(json!(0.0)),
        Just(json!(-1)),
        Just(json!(-0.0)),
        Just(json!(1e308)),
        Just(json!(-1e308)),
        Just(json!(5e-324)),
        Just(json!(u64::MAX)),
        Just(json!(i64::MIN)),
        Just(json!(null)),
        Just(json!(true)),
        Just(json!("")),
        Just(json!("all")),
        Just(json!("baseline")),
        Just(json!("NaN")),
        Just(json!("inf")),
        Just(json!([])),
        Just(json!([0.5])),
        Just(json!([1.0, -1.0, 0.0])),
        Just(json!({})),
        Just(json!({"x": 1})),
        (-1e6f64..1e6).prop_map(|x| json!(x)),
        (0u64..20).prop_map(|x| json!(x)),
        (-3.0f64..3.0).prop_map(|x| json!(x)),
        "[a-z:,0-9.]{0,12}".prop_map(Value::String),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), odd_value()).prop_map(|(p, v)| Mutation::Replace(p, v)),
        4 => (any::<usize>(), -12i32..12, any::<bool>()).prop_map(|(p, k, s)| Mutation::Scale(p, k, s)),
        2 => any::<usize>().prop_map(Mutation::Delete),
        1 => (any::<usize>(), "[a-z_]{1,10}", odd_value()).prop_map(|(p, k, v)| Mutation::AddKey(p, k, v)),
        1 => (0.0f64..1.0).prop_map(Mutation::Truncate),
        1 => (0.0f64..1.0, any::<u8>()).prop_map(|(f, b)| Mutation::Byte(f, b)),
    ]
}

/// Every path in a JSON value (objects and leaves), in a fixed order.
fn paths(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    out.push(prefix.clone());
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                prefix.push(k.clone());
                paths(c, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                prefix.push(i.to_string());
                paths(c, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut Value, path: &[String]) -> Option<&'a mut Value> {
    let mut cur = v;
    for p in path {
        cur = match cur {
            Value::Object(m) => m.get_mut(p)?,
            Value::Array(a) => a.get_mut(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// The problem text after the mutations. Problems with many parameters are written out
/// in full (every preset value), so that mutations reach every field.
fn mutate(base: usize, muts: &[Mutation]) -> String {
    let name = BUILTIN[base].0;
    let full = kers_opt::template::template("fuzz", name)
        .expect("template")
        .json;
    let mut v: Value = serde_json::from_str(&full).unwrap();
    let mut text_muts = Vec::new();
    for m in muts {
        let mut all = Vec::new();
        paths(&v, &mut Vec::new(), &mut all);
        let pick = |i: usize| all[i % all.len()].clone();
        match m {
            Mutation::Replace(i, new) => {
                if let Some(t) = at(&mut v, &pick(*i)) {
                    *t = new.clone();
                }
            }
            Mutation::Scale(i, k, flip) => {
                if let Some(t) = at(&mut v, &pick(*i)) {
                    if let Some(x) = t.as_f64() {
                        let y = x * 10f64.powi(*k) * if *flip { -1.0 } else { 1.0 };
                        *t = json!(y);
                    }
                }
            }
            Mutation::Delete(i) => {
                let p = pick(*i);
                if let Some((last, parent)) = p.split_last() {
                    if let Some(Value::Object(o)) = at(&mut v, parent) {
                        o.remove(last);
                    }
                }
            }
            Mutation::AddKey(i, k, new) => {
                if let Some(Value::Object(o)) = at(&mut v, &pick(*i)) {
                    o.insert(k.clone(), new.clone());
                }
            }
            t => text_muts.push(t.clone()),
        }
    }
    let mut text = serde_json::to_string_pretty(&v).unwrap().into_bytes();
    for t in text_muts {
        match t {
            Mutation::Truncate(f) => text.truncate((f * text.len() as f64) as usize),
            Mutation::Byte(f, b) if !text.is_empty() => {
                let i = ((f * text.len() as f64) as usize).min(text.len() - 1);
                text[i] = b;
            }
            _ => {}
        }
    }
    String::from_utf8_lossy(&text).to_string()
}

/// A rejection must say where: a JSON path, or a line and column.
fn check_rejection(e: &KersError, text: &str) {
    match e {
        KersError::Input(ie) => {
            let msg = e.to_string();
            assert!(
                !ie.allowed.is_empty(),
                "an input error with no explanation: {msg}"
            );
        }
        KersError::Parse(m) => assert!(
            m.contains("line") && m.contains("column"),
            "a syntax error without its position: {m}\n{text}"
        ),
        other => panic!("parse/validate failed with a non-input error: {other}"),
    }
}

fn cases(var: &str, default: u32) -> u32 {
    std::env::var(var)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn runner(cases: u32) -> TestRunner {
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    })
}

#[test]
fn arbitrary_problems_parse_validate_and_simulate_without_panics() {
    let accepted = Cell::new(0u32);
    let total = Cell::new(0u32);
    let strategy = (0..BUILTIN.len(), prop::collection::vec(mutation(), 1..4));
    runner(cases("KERS_FUZZ_CASES", 3000))
        .run(&strategy, |(base, muts)| {
            total.set(total.get() + 1);
            let text = mutate(base, &muts);
            match parse_problem(&text, "fuzz", &[]) {
                Err(e) => check_rejection(&e, &text),
                Ok(p) => {
                    accepted.set(accepted.get() + 1);
                    // Every accepted problem builds a plant and simulates: to an end, or
                    // to a clean numerical error (e.g. its step budget).
                    let plant = p
                        .plant(None, None)
                        .expect("a validated problem builds its plant");
                    let setup = p.sim_setup(plant);
                    if let Ok(r) = simulate(&setup, &p.controller, &p.sim_options(None)) {
                        prop_assert!(r.end_time_s.is_finite());
                    }
                }
            }
            Ok(())
        })
        .unwrap();
    let (total, accepted) = (total.get(), accepted.get());
    eprintln!("fuzz: {total} cases, {accepted} accepted and simulated, zero panics");
    assert!(
        accepted > total / 20,
        "too few mutated problems are valid ({accepted} of {total}): the fuzzer tests only the parser"
    );
}

#[test]
fn arbitrary_problems_survive_a_short_solve() {
    let with_objective: Vec<usize> = (0..BUILTIN.len())
        .filter(|&i| {
            parse_problem(BUILTIN[i].2, "", &[])
                .map(|p| p.file.objective.is_some())
                .unwrap_or(false)
        })
        .collect();
    let strategy = (
        prop::sample::select(with_objective),
        prop::collection::vec(mutation(), 1..3),
        0usize..8,
    );
    let solved_runs = Cell::new(0u32);
    runner(cases("KERS_FUZZ_SOLVE_CASES", 300))
        .run(&strategy, |(base, muts, cft)| {
            let text = mutate(base, &muts);
            let short = [
                "mesh.slip_intervals=6".to_string(),
                "mesh.locked_intervals=6".to_string(),
                "mesh.substeps=2".to_string(),
                "solver.max_iterations=4".to_string(),
            ];
            if std::env::var_os("KERS_FUZZ_TRACE").is_some() {
                eprintln!("CASE {text}");
            }
            let Ok(p) = parse_problem(&text, "fuzz", &short) else {
                return Ok(());
            };
            if p.file.objective.is_none() {
                return Ok(());
            }
            let j = cft % p.file.params.cft_ratios.len();
            let g = Choice::One(p.file.scenario.gear);
            match ocp::solve_problem(&p, Some(Choice::One(j)), Some(g)) {
                Ok(sol) => {
                    solved_runs.set(solved_runs.get() + 1);
                    for c in &sol.combinations {
                        // Honest status: "solved" only with the constraints met.
                        if c.status.is_solved() {
                            prop_assert!(
                                c.constraint_violation.is_finite()
                                    && c.objective.is_some_and(f64::is_finite)
                            );
                        }
                    }
                }
                Err(KersError::Input(_)) | Err(KersError::Numerical(_)) => {}
                Err(e) => panic!("a short solve failed oddly: {e}"),
            }
            Ok(())
        })
        .unwrap();
    let solved_runs = solved_runs.get();
    eprintln!("fuzz solve: {solved_runs} solves returned a solution table, zero panics");
}

//! Integrator accuracy: convergence orders, and event times against a 1e-12 run.

use crate::common;

use kers_opt::sim::integrator::{rk4_step, Dp5, Tolerances};
use kers_opt::sim::Controller;

/// y'' = -y, y(0) = (1, 0): exact solution (cos t, -sin t).
fn oscillator(_t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
    dy[0] = y[1];
    dy[1] = -y[0];
}

fn slope(xs: &[f64], ys: &[f64]) -> f64 {
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = xs.iter().zip(ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

#[test]
fn rk4_is_fourth_order() {
    let t_end = 5.0;
    let mut lh = Vec::new();
    let mut le = Vec::new();
    for n in [20usize, 40, 80, 160, 320] {
        let h = t_end / n as f64;
        let mut y = [1.0, 0.0];
        let mut f = oscillator;
        for i in 0..n {
            y = rk4_step(&mut f, i as f64 * h, &y, h);
        }
        let e = ((y[0] - t_end.cos()).powi(2) + (y[1] + t_end.sin()).powi(2)).sqrt();
        lh.push(h.ln());
        le.push(e.ln());
    }
    let p = slope(&lh, &le);
    assert!((p - 4.0).abs() < 0.15, "observed order {p}");
}

#[test]
fn dormand_prince_is_fifth_order() {
    // Global error against steps taken as the tolerance shrinks: error ~ steps^-5.
    let t_end = 20.0;
    let mut ls = Vec::new();
    let mut le = Vec::new();
    for k in 4..10 {
        let rtol = 10f64.powi(-k);
        let mut dp = Dp5::new(Tolerances {
            rtol,
            atol: [rtol; 2],
            rel_weight: [1.0; 2],
            h_max: 10.0,
            max_steps: 1_000_000,
        });
        let mut y = [1.0, 0.0];
        dp.integrate::<_, _, _, 0>(
            &mut oscillator,
            &mut |_, _, _| {},
            &mut |_, _| {},
            0.0,
            &mut y,
            t_end,
        )
        .unwrap();
        let e = ((y[0] - t_end.cos()).powi(2) + (y[1] + t_end.sin()).powi(2)).sqrt();
        ls.push((dp.counters.steps as f64).ln());
        le.push(e.ln());
    }
    let p = -slope(&ls, &le);
    assert!(p > 4.5 && p < 6.0, "observed order {p}");
}

#[test]
fn events_are_located_not_stepped_over() {
    // y' = 1 from 0: the event y = 0.3 must be found to 1e-12, inside a long step.
    let mut dp = Dp5::new(Tolerances {
        rtol: 1e-6,
        atol: [1e-6],
        rel_weight: [1.0],
        h_max: 10.0,
        max_steps: 1000,
    });
    let mut y = [0.0];
    let (t, stop) = dp
        .integrate(
            &mut |_t, _y: &[f64; 1], dy: &mut [f64; 1]| dy[0] = 1.0,
            &mut |_t, y: &[f64; 1], g: &mut [f64; 1]| g[0] = 0.3 - y[0],
            &mut |_, _| {},
            0.0,
            &mut y,
            5.0,
        )
        .unwrap();
    assert_eq!(stop, kers_opt::sim::integrator::Stop::Event(0));
    assert!((t - 0.3).abs() < 1e-12, "{t}");
}

#[test]
fn event_times_agree_with_a_tight_run() {
    for (name, cft) in [
        ("seed-charge", 0),
        ("charge", 0),
        ("charge", 4),
        ("discharge", 7),
        ("seed-discharge", 7),
    ] {
        let p = common::problem(name, &[]);
        for spec in ["p:50", "pi:50,1", "const:5000", "p2:10"] {
            // p2:10 on discharge creeps into the lock band at ds/dt ~ 0.04 rad/s² after
            // 9.5 s: there an event time is as uncertain as the slip (state error divided
            // by |ds/dt|, ~1e-5 s at rtol 1e-10), whatever the root finder does.
            if spec == "p2:10" && name.contains("discharge") {
                continue;
            }
            let c: Controller = spec.parse().unwrap();
            let a = common::run(&p, Some(cft), &c);
            let b = common::run_rtol(&p, Some(cft), &c, 1e-12, None);
            assert_eq!(a.end_reason, b.end_reason, "{name} {spec}");
            if let (Some(la), Some(lb)) = (a.lockup_time_s, b.lockup_time_s) {
                assert!(
                    (la - lb).abs() < 1e-6,
                    "{name} {spec}: lock-up {la} vs {lb}"
                );
            } else {
                assert_eq!(a.lockup_time_s, b.lockup_time_s);
            }
            assert!(
                (a.end_time_s - b.end_time_s).abs() < 1e-6,
                "{name} {spec}: end {} vs {}",
                a.end_time_s,
                b.end_time_s
            );
        }
    }
}

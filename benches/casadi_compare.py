#!/usr/bin/env python3
"""kers-opt against CasADi + IPOPT and CasADi + fatrop on the same transcription.

    python3 -m venv /tmp/casadi-venv && /tmp/casadi-venv/bin/pip install casadi==3.8.2
    /tmp/casadi-venv/bin/python benches/casadi_compare.py [--kers-opt BINARY]
        [--problem P ...] [--cft J] [--gear G] [--intervals N] [--runs R]

Not run in CI (it needs CasADi from PyPI and a C compiler for the JIT; written against
CasADi 3.8.2). It installs nothing.

For each event problem, one CFT ratio (and gear) at a time, it poses in CasADi the NLP
that `kers-opt solve P --cft J --gear G --intervals N` solves (src/ocp/transcription.rs,
docs/model.md §7): direct multiple shooting, a slip phase (state w_w, w_f, Q; F_N
piecewise linear) and a locked phase (w_w, w_f; T_kw piecewise constant), N + N
intervals, each integrated by the same RK4 sub-steps of the same right-hand side, the
free durations T1 and T2, the lock-up row and the momentum jump between the phases, the
same bounds and rows, in the same scaled variables and the same objective. Max-boost's
clutch-open phase after the event (N/2 intervals, at least 2) is posed too.

Every number comes from kers-opt: the parameters from `kers-opt init` (every field
written out), the trigger state from the first node of the optimum's profile, the limits
it solved under (the deadline "baseline" resolved, the target, the horizon) from
`solve --json`, and the starting point from `kers-opt simulate` of the run kers-opt
itself starts from where `simulate` can run it: the fastest engagement (const:F_N,max
behind the actuator) for min-time, the baseline controller otherwise. kers-opt starts a
min-dissipation problem with a deadline from the least-loss engagement instead, which
`simulate` cannot run; CasADi starts there from the baseline (said in the table).

IPOPT solves the NLP with one T1 and one T2, as kers-opt does (MUMPS, the exact Hessian
CasADi gives). fatrop needs stages: it gets the stage form kers-opt's QP layer uses (a
slip node holds w_w, w_f, Q, F_N, T1, its control the next node's F_N; a locked node
w_w, w_f, T1, T2, its control T_kw; the durations carried as constant states), found by
`structure_detection: 'auto'`; once in SX as CasADi's virtual machine evaluates it, once
JIT-compiled by gcc -O2 from the same NLP in MX, each interval map a function (the SX
form, every interval inlined, takes minutes and gigabytes to compile). Each solver first
with the exact Hessian, at its default tolerances and at most MAX_ITER iterations; where
that does not converge, with its remedy (IPOPT's L-BFGS; fatrop's exact Hessian
convexified block by block), both attempts listed.

Agreement first: each objective against kers-opt's, to REL_TOL relative; a different
local optimum is reported as such, not hidden. Then the time, the median of --runs
calls of each solver from the same start (the JIT compile time apart), against the
median of --runs `solve --json` runs' `timing.combinations[0].solve_time_s` (the SQP
alone, from its start: no bounds, baseline or re-simulation) and `timing.wall_time_s`
(the whole solve of the one combination). Each kers-opt figure is a fresh process's
first solve, its workspaces allocated inside the timer; each CasADi figure a repeated
call of a solver built once. Exit code 0 when every solver agrees with
kers-opt, 1 otherwise.
"""

import argparse
import csv
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import casadi as ca

EVENT_OBJECTIVES = ("min-time", "min-dissipation", "max-recovery", "max-boost")
# The figures are on j = 3; on discharge j = 3 engages locked at the trigger
# (no slip phase), so the default there is j = 6, which slips.
DEFAULT_CFT = {"charge": 3, "discharge": 6}
DEFAULT_GEAR = 7
REL_TOL = 1e-5
INF = ca.inf
# kers-opt's "no bound" on a variable (src/ocp/transcription.rs, build_bounds): a real
# bound for IPOPT, whose own infinity is 1e19.
NO_BOUND = 1e6


def rpm(x):
    return x * math.pi / 30.0


class KersOpt:
    """The kers-opt binary: what it says about one combination."""

    def __init__(self, binary, tmp):
        self.binary, self.tmp = binary, tmp

    def run(self, *args):
        run = subprocess.run([self.binary, *args], capture_output=True, text=True)
        if run.returncode not in (0, 3):
            sys.exit(f"{self.binary} {' '.join(args)}: exit code {run.returncode}\n{run.stderr}")
        return run.stdout

    def event_problems(self):
        """The built-in problems `solve` takes: those `kers-opt problems` lists with an
        event objective."""
        names = []
        for line in self.run("problems").splitlines():
            if not line.strip():
                break
            names.append(line.split()[0])
        return [n for n in names if self.problem_file(n).get("objective") in EVENT_OBJECTIVES]

    def problem_file(self, problem):
        """Every field of the problem written out (`kers-opt init`)."""
        out = os.path.join(self.tmp, "init")
        self.run("init", "p", "--from", problem, "--out", out, "--force")
        with open(os.path.join(out, "p.json")) as f:
            return json.load(f)

    def solve(self, problem, cft, gear, intervals, out_name="solve"):
        out = os.path.join(self.tmp, out_name)
        d = json.loads(self.run("solve", problem, "--cft", str(cft), "--gear", str(gear),
                                "--intervals", str(intervals), "--json", "--quiet",
                                "--out", out, "--force"))
        return d, out

    def simulate(self, problem, cft, gear, controller):
        out = os.path.join(self.tmp, "simulate")
        args = ["simulate", problem, "--cft", str(cft), "--gear", str(gear), "--json",
                "--out", out, "--force"]
        if controller:
            args += ["--controller", controller]
        summary = json.loads(self.run(*args))
        with open(os.path.join(out, "trajectory.csv")) as f:
            rows = [r for r in csv.DictReader(f) if float(r["t_since_trigger_s"]) >= 0.0]
        return summary, rows


class Plant:
    """The constants of one (ratio, gear) configuration (src/model/plant.rs)."""

    def __init__(self, pf, cft, gear):
        p = pf["params"]
        if pf["formulation"] != "consistent":
            raise ValueError("only the consistent formulation is posed here")
        sc = pf["scenario"]
        self.direction = sc["direction"]
        self.braking = sc.get("braking") or "additive"
        self.tau_f = p["final_drive_ratio"]
        self.tau_gb = p["gear_ratios"][gear - 1]
        self.tau_k = p["cft_ratios"][cft]
        self.tau_min, self.tau_max = p["cvt_ratio_min"], p["cvt_ratio_max"]
        inertia = p["inertia"]
        r = self.tau_f * self.tau_gb
        self.j_veh = inertia["vehicle_override_kgm2"] or (
            p["mass_kg"] * p["wheel_radius_m"] ** 2 + 4 * inertia["wheel_kgm2"]
            + inertia["engine_kgm2"] / (r * r))
        self.j_c, self.j_f = inertia["clutch_plate_kgm2"], inertia["flywheel_kgm2"]
        cl = p["clutch"]
        self.k = 4.0 / 3.0 * cl["plate_radius_m"] * cl["friction_coefficient"]
        aero = p["aero"]
        self.d = (0.5 * aero["air_density_kg_m3"] * aero["drag_coefficient"]
                  * aero["frontal_area_m2"] * p["wheel_radius_m"] ** 3)
        tb = p["braking_torque_override_nm"]
        if tb is None:
            tb = -p["braking_fraction_of_weight"] * p["mass_kg"] * p["gravity_m_s2"] * p["wheel_radius_m"]
        self.brake_demand = -tb
        self.kers_torque = p["kers_torque_nm"]
        self.f_max = cl["normal_force_max_n"]
        self.lock_band = cl["lock_band_rad_s"]
        self.wf_max = rpm(p["flywheel_max_rpm"])
        self.wf_discharge_end = p["discharge_end_fraction"] * self.wf_max
        e = p["engine"]
        self.engine = (e["a0_nm"], e["a1_nm_s"], e["a2_nm_s2"])
        self.engine_speed_max = rpm(p["engine_rev_limit_rpm"])
        self.wheel_radius = p["wheel_radius_m"]
        self.charge = self.direction == "charge"
        self.tau_slip = self.tau_max if self.charge else self.tau_min

    def tau_kin(self, w_w, w_f):
        return w_w / (self.tau_f * self.tau_k * w_f) if w_f > 0 else math.inf

    def inertias(self, phase, tau):
        if phase == "locked":
            return self.j_veh, self.j_f + 2 * self.j_c * self.tau_k ** 2
        r = tau * self.tau_f
        return self.j_c / (r * r) + self.j_veh, self.j_f + self.j_c * self.tau_k ** 2

    def clutch_axis_inertias(self):
        j_v, j_k = self.inertias("slip", self.tau_slip)
        r = self.tau_f * self.tau_slip
        return j_v * r * r, j_k / self.tau_k ** 2

    def slip(self, w_w, w_f):
        s = w_w / (self.tau_f * self.tau_slip) - w_f * self.tau_k
        return s if self.charge else -s

    def engine_torque_at_wheels(self, w_w):
        r = self.tau_f * self.tau_gb
        w_e = w_w / r
        a0, a1, a2 = self.engine
        t_e = ca.fmax(a2 * w_e * w_e + a1 * w_e + a0, 0.0)
        ramp = 0.01 * self.engine_speed_max
        limiter = ca.fmin(ca.fmax((self.engine_speed_max - w_e) / ramp, 0.0), 1.0)
        return t_e * limiter / r

    def rates(self, phase, tau, w_w, w_f, u):
        """(dw_w/dt, dw_f/dt, slip loss power) of src/model/dynamics.rs, consistent."""
        aero = self.d * w_w * w_w
        engine = 0.0 if self.charge else self.engine_torque_at_wheels(w_w)
        demand = self.brake_demand
        j_v, j_k = self.inertias(phase, tau)
        if phase == "slip":
            t_cl = self.k * u
            t_cl_w = t_cl / (self.tau_f * tau)
            p_clutch = t_cl * self.slip(w_w, w_f)
            if self.charge:
                brake = demand if self.braking == "additive" else ca.fmax(demand - t_cl_w, 0.0)
                return (-brake - aero - t_cl_w) / j_v, t_cl * self.tau_k / j_k, p_clutch
            return (engine - aero + t_cl_w) / j_v, -t_cl * self.tau_k / j_k, p_clutch
        if phase == "locked":
            if self.charge:
                return (-aero - demand) / j_v, u * w_w / (w_f * j_k), 0.0
            return (engine + u - aero) / j_v, -u * w_w / (w_f * j_k), 0.0
        return ((-aero - demand) if self.charge else (engine - aero)) / j_v, 0.0, 0.0


def rk4(x, h, f):
    """One RK4 step of dx/dt = f(x, fraction of the step)."""
    k1 = f(x, 0.0)
    k2 = f([a + 0.5 * h * b for a, b in zip(x, k1)], 0.5)
    k3 = f([a + 0.5 * h * b for a, b in zip(x, k2)], 0.5)
    k4 = f([a + h * b for a, b in zip(x, k3)], 1.0)
    return [a + h / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]


class Transcription:
    """The NLP of src/ocp/transcription.rs for one combination, in scaled variables.

    `staged`: the durations carried as constant states of every stage (fatrop's form);
    otherwise one T1, one T2, one T3 (kers-opt's NLP, for IPOPT)."""

    def __init__(self, plant, goal, limits, mesh, x0, staged, sym=ca.SX):
        self.p, self.goal, self.lim, self.staged, self.sym = plant, goal, limits, staged, sym
        self.n1, self.n2, self.m = mesh
        p = plant
        self.has_slip = not (p.tau_min <= p.tau_kin(*x0) <= p.tau_max)
        self.n3 = max(self.n2 // 2, 2) if goal == "max-boost" else 0
        jv, jk = p.clutch_axis_inertias()
        s0 = abs(p.slip(*x0))
        self.torque_max = limits["torque_max"]
        self.sc = dict(w_w=max(x0[0], 1.0), w_f=p.wf_max, q=max(0.5 * jv * jk / (jv + jk) * s0 * s0, 1e3),
                       force=p.f_max, torque=max(self.torque_max, 1.0))
        self.jump_loss = 0.5 * jv * jk / (jv + jk) * p.lock_band ** 2
        self.x0 = x0
        self.z, self.lbz, self.ubz, self.rows, self.stage = [], [], [], [], 0
        self.interval_functions()
        self.build()
        self.rows.sort(key=lambda r: (r[0], r[1]))
        self.g = [r[2] for r in self.rows]
        self.lbg = [r[3] for r in self.rows]
        self.ubg = [r[4] for r in self.rows]
        self.eq = [r[3] == r[4] for r in self.rows]

    # --- variables and rows, appended in stage order -------------------------------
    def var(self, name, lb, ub):
        s = self.sym.sym(name)
        self.z.append(s)
        self.lbz.append(lb)
        self.ubz.append(ub)
        return s

    def new_stage(self):
        """The next node's variables start (their stage's states come first)."""
        self.stage += 1

    def row(self, expr, lb, ub, gap=False):
        """A row of the current stage, or (`gap`) one that joins the previous stage to
        it; fatrop wants each stage's gap rows first, then the stage's own rows."""
        key = (self.stage - 1, 0) if gap else (self.stage, 1)
        self.rows.append((key, len(self.rows), expr, lb, ub))

    def duration(self, name, lb, ub, prev):
        """A duration: a new constant state of the stage (staged, bounded once, at its
        first copy), else the one symbol."""
        if prev is None:
            return self.var(name, lb, ub)
        if self.staged:
            t = self.var(name, -INF, INF)
            self.row(t - prev, 0.0, 0.0, gap=True)
            return t
        return prev

    # --- interval maps ---------------------------------------------------------------
    def slip_interval(self, x, f0, f1, dt):
        p, m = self.p, self.m
        h = dt / m
        y = x
        for j in range(m):
            a = j / m

            def f(s, frac, a=a):
                force = f0 + (f1 - f0) * (a + frac / m)
                return list(p.rates("slip", p.tau_slip, s[0], s[1], force))
            y = rk4(y, h, f)
        return y

    def locked_interval(self, x, u, dt):
        p, m = self.p, self.m
        kc = p.k * p.f_max * p.tau_k

        def f(s, _):
            # The clutch capacity caps T_kw inside every interval, as in the simulator.
            return list(p.rates("locked", 0.0, s[0], s[1], ca.fmin(u, s[1] * kc / s[0]))[:2])
        y = x
        for _ in range(m):
            y = rk4(y, dt / m, f)
        return y

    def off_interval(self, w_w, end, dt):
        p, m = self.p, self.m
        tau = ca.fmin(ca.fmax(end[0] / (end[1] * p.tau_f * p.tau_k), p.tau_min), p.tau_max)

        def f(s, _):
            return [p.rates("off", tau, s[0], end[1], 0.0)[0]]
        y = [w_w]
        for _ in range(m):
            y = rk4(y, dt / m, f)
        return y[0]

    def interval_functions(self):
        """The interval maps as CasADi functions: inlined into an SX NLP, called from an
        MX one (whose generated code then holds each map once, not once per interval)."""
        x3, x2, f0, f1, dt = ca.SX.sym("x", 3), ca.SX.sym("x", 2), ca.SX.sym("f0"), ca.SX.sym("f1"), ca.SX.sym("dt")
        y = self.slip_interval([x3[0], x3[1], x3[2]], f0, f1, dt)
        self.phi1 = ca.Function("slip_interval", [x3, f0, f1, dt], [ca.vertcat(*y)])
        y = self.locked_interval([x2[0], x2[1]], f0, dt)
        self.phi2 = ca.Function("locked_interval", [x2, f0, dt], [ca.vertcat(*y)])
        y = self.off_interval(f0, [x2[0], x2[1]], dt)
        self.phi3 = ca.Function("off_interval", [f0, x2, dt], [y])

    # --- the NLP ---------------------------------------------------------------------
    def build(self):
        p, sc, lim = self.p, self.sc, self.lim
        wf_cap = 1.0
        wf_floor = 0.0 if p.charge else p.wf_discharge_end / sc["w_f"]
        ww_cap = p.engine_speed_max * p.tau_f * p.tau_gb / sc["w_w"]
        self.t1 = self.t2 = self.t3 = None
        self.q_end = None
        if self.has_slip:
            self.build_slip(ww_cap, wf_cap, wf_floor)
        self.build_locked(ww_cap, wf_cap, wf_floor)
        if self.n3:
            self.build_off(ww_cap)
        goal = self.goal
        if goal == "min-time":
            # Read at the last locked stage, where both durations are (staged).
            t1, t2 = self.locked_last
            self.f = (t1 if t1 is not None else 0.0) + t2
        elif goal == "min-dissipation":
            self.f = self.q_end if self.has_slip else 0.0 * self.t2
        elif goal == "max-recovery":
            self.f = -self.wf_end
        else:
            self.f = -(self.ww_off_end if self.n3 else self.ww_end)

    def build_slip(self, ww_cap, wf_cap, wf_floor):
        p, sc, lim, n1 = self.p, self.sc, self.lim, self.n1
        wf_slip_floor = -NO_BOUND if p.charge else wf_floor
        a = 1.0 / (p.tau_f * p.tau_slip)
        sa, sb = (a, -p.tau_k) if p.charge else (-a, p.tau_k)
        rl = lim["rate_limit"]
        deadline = lim["lockup_deadline_s"]
        # Node 0: the trigger state, fixed; F_N(0) = 0 under a rate limit.
        ww = self.var("ww1_0", self.x0[0] / sc["w_w"], self.x0[0] / sc["w_w"])
        wf = self.var("wf1_0", self.x0[1] / sc["w_f"], self.x0[1] / sc["w_f"])
        q = self.var("q1_0", 0.0, 0.0)
        force = self.var("f1_0", 0.0, 0.0 if rl is not None else 1.0)
        t1 = self.duration("T1_0", 0.0, deadline if deadline is not None else NO_BOUND, None)
        self.t1 = t1
        for i in range(n1):
            last = i + 1 == n1
            f_ub = 1.0
            if last and lim["smooth_lockup_force_n"] is not None:
                f_ub = max(lim["smooth_lockup_force_n"] / sc["force"], 0.0)
            f_next = self.var(f"f1_{i + 1}", 0.0, f_ub)
            if rl is not None:
                r = rl / sc["force"] / n1
                self.row(f_next - force - r * t1, -INF, 0.0)
                self.row(-(f_next - force) - r * t1, -INF, 0.0)
            y = ca.vertsplit(self.phi1(ca.vertcat(ww * sc["w_w"], wf * sc["w_f"], q * sc["q"]),
                                       force * sc["force"], f_next * sc["force"], t1 / n1))
            self.new_stage()
            ww_n = self.var(f"ww1_{i + 1}", 0.0, ww_cap)
            wf_n = self.var(f"wf1_{i + 1}", wf_slip_floor, wf_cap)
            q_n = self.var(f"q1_{i + 1}", -NO_BOUND, NO_BOUND)
            self.row(ww_n - y[0] / sc["w_w"], 0.0, 0.0, gap=True)
            self.row(wf_n - y[1] / sc["w_f"], 0.0, 0.0, gap=True)
            self.row(q_n - y[2] / sc["q"], 0.0, 0.0, gap=True)
            if self.staged:
                # The next node's F_N is a state of that node (the control's copy).
                f_state = self.var(f"f1s_{i + 1}", 0.0, f_ub)
                self.row(f_state - f_next, 0.0, 0.0, gap=True)
                f_next = f_state
            t1 = self.duration(f"T1_{i + 1}", 0.0, NO_BOUND, t1)
            ww, wf, q, force = ww_n, wf_n, q_n, f_next
            if not last:
                self.row(-sa * ww - sb * sc["w_f"] / sc["w_w"] * wf, -INF, 0.0)
        # Lock-up: the slip reaches the lock band; the budget on Q(T1).
        self.row(sa * ww + sb * sc["w_f"] / sc["w_w"] * wf - p.lock_band / sc["w_w"], 0.0, 0.0)
        if lim["clutch_energy_budget_j"] is not None:
            self.row(q + (self.jump_loss - lim["clutch_energy_budget_j"]) / sc["q"], -INF, 0.0)
        self.q_end, self.t1_last = q, t1
        self.slip_end = (ww, wf)

    def jump(self, ww, wf):
        """The lock-up jump (scaled in, scaled out): linear, momentum-conserving."""
        p, sc = self.p, self.sc
        jv, jk = p.clutch_axis_inertias()
        a = 1.0 / (p.tau_f * p.tau_slip)
        js = jv + jk
        m = [[jv / js, jk * p.tau_k / a / js], [jv * a / p.tau_k / js, jk / js]]
        s2 = [sc["w_w"], sc["w_f"]]
        return [m[k][0] * sc["w_w"] / s2[k] * ww + m[k][1] * sc["w_f"] / s2[k] * wf for k in range(2)]

    def tau_rows(self, ww, wf):
        p, sc = self.p, self.sc
        k = p.tau_f * p.tau_k * sc["w_f"] / sc["w_w"]
        self.row(-ww + p.tau_min * k * wf, -INF, 0.0)
        self.row(ww - p.tau_max * k * wf, -INF, 0.0)

    def build_locked(self, ww_cap, wf_cap, wf_floor):
        p, sc, lim, n2 = self.p, self.sc, self.lim, self.n2
        wf_lb = max(wf_floor, 1e-6)
        t2_ub = 3600.0
        # T2 enters as the last slip stage's control (staged), as in kers-opt's stages.
        t2_control = self.var("T2_c", 1e-3, t2_ub) if self.staged and self.has_slip else None
        if self.has_slip:
            self.new_stage()
            ww = self.var("ww2_0", 0.0, ww_cap)
            wf = self.var("wf2_0", wf_lb, wf_cap)
            j = self.jump(*self.slip_end)
            self.row(ww - j[0], 0.0, 0.0, gap=True)
            self.row(wf - j[1], 0.0, 0.0, gap=True)
            t1 = self.duration("T1_l0", 0.0, INF, self.t1_last)
        else:
            v = [self.x0[0] / sc["w_w"], self.x0[1] / sc["w_f"]]
            ww = self.var("ww2_0", v[0], v[0])
            wf = self.var("wf2_0", v[1], v[1])
            t1 = None
        t2 = self.duration("T2_0", 1e-3, t2_ub, t2_control)
        self.t2 = t2
        u_ub = self.torque_max / sc["torque"]
        for i in range(n2):
            self.tau_rows(ww, wf)
            u = self.var(f"u2_{i}", 0.0, u_ub)
            y = ca.vertsplit(self.phi2(ca.vertcat(ww * sc["w_w"], wf * sc["w_f"]), u * sc["torque"], t2 / n2))
            self.new_stage()
            ww_n = self.var(f"ww2_{i + 1}", 0.0, ww_cap)
            wf_n = self.var(f"wf2_{i + 1}", wf_lb, wf_cap)
            self.row(ww_n - y[0] / sc["w_w"], 0.0, 0.0, gap=True)
            self.row(wf_n - y[1] / sc["w_f"], 0.0, 0.0, gap=True)
            if t1 is not None:
                t1 = self.duration(f"T1_l{i + 1}", 0.0, INF, t1)
            t2 = self.duration(f"T2_{i + 1}", 1e-3, t2_ub, t2)
            ww, wf = ww_n, wf_n
        self.tau_rows(ww, wf)
        if lim["target_w_f"] is not None:
            self.row(wf - lim["target_w_f"] / sc["w_f"], 0.0, 0.0)
        total = t2 + (t1 if t1 is not None else 0.0)
        if not self.n3:
            self.row(total - lim["horizon_s"], -INF, 0.0)
        self.ww_end, self.wf_end, self.locked_last = ww, wf, (t1, t2)

    def build_off(self, ww_cap):
        """Max-boost's clutch-open phase to the end of the window."""
        sc, n3, window = self.sc, self.n3, self.lim["horizon_s"]
        t1, t2 = self.locked_last
        # T3 enters as the last locked stage's control (staged).
        t3 = self.var("T3_c", 0.0, window) if self.staged else None
        self.new_stage()
        ww = self.var("ww3_0", 0.0, ww_cap)
        self.row(ww - self.ww_end, 0.0, 0.0, gap=True)
        end = [self.ww_end, self.wf_end]
        if self.staged:
            # The frozen end state of the event, carried as constant states.
            end = [self.duration("e3w_0", -INF, INF, end[0]), self.duration("e3f_0", -INF, INF, end[1])]
            t1 = self.duration("T1_o0", -INF, INF, t1) if t1 is not None else None
            t2 = self.duration("T2_o0", -INF, INF, t2)
        t3 = self.duration("T3_0", 0.0, window, t3)
        for i in range(n3):
            y = self.phi3(ww * sc["w_w"], ca.vertcat(end[0] * sc["w_w"], end[1] * sc["w_f"]), t3 / n3)
            self.new_stage()
            ww_n = self.var(f"ww3_{i + 1}", 0.0, ww_cap)
            self.row(ww_n - y / sc["w_w"], 0.0, 0.0, gap=True)
            if self.staged:
                end = [self.duration(f"e3w_{i + 1}", -INF, INF, end[0]),
                       self.duration(f"e3f_{i + 1}", -INF, INF, end[1])]
                t1 = self.duration(f"T1_o{i + 1}", -INF, INF, t1) if t1 is not None else None
                t2 = self.duration(f"T2_o{i + 1}", -INF, INF, t2)
            t3 = self.duration(f"T3_{i + 1}", 0.0, window, t3)
            ww = ww_n
        total = t2 + t3 + (t1 if t1 is not None else 0.0)
        self.row(total - window, 0.0, 0.0)
        self.ww_off_end = ww

    # --- the physical objective of a solution (src/ocp/solve.rs, objective_of) -------
    def objective(self, zval):
        value = ca.Function("v", [ca.vertcat(*self.z)], [ca.vertcat(
            self.t1 if self.has_slip else 0.0, self.t2,
            self.q_end if self.has_slip else 0.0, self.wf_end,
            self.ww_off_end if self.n3 else self.ww_end)])
        t1, t2, q, wf, ww = [float(v) for v in value(zval).full().ravel()]
        sc, p = self.sc, self.p
        if self.goal == "min-time":
            return t1 + t2
        if self.goal == "min-dissipation":
            return q * sc["q"] + self.jump_loss if self.has_slip else 0.0
        if self.goal == "max-recovery":
            return 0.5 * p.j_f * (wf * sc["w_f"]) ** 2
        return ww * sc["w_w"] * p.wheel_radius * 3.6

    # --- the starting point: a simulated run at the nodes (src/ocp/solve.rs) ----------
    def guess(self, summary, rows, horizon):
        t = [float(r["t_since_trigger_s"]) for r in rows]

        def at(name, tt):
            col = [float(r[name]) for r in rows]
            if tt <= t[0]:
                return col[0]
            for i in range(1, len(t)):
                if t[i] >= tt:
                    w = (tt - t[i - 1]) / (t[i] - t[i - 1]) if t[i] > t[i - 1] else 1.0
                    return col[i - 1] + w * (col[i] - col[i - 1])
            return col[-1]
        lock = summary["lockup_time_s"]
        end = summary["end_time_s"]
        completed = end is not None and end < horizon - 1e-9
        t1 = (lock if lock is not None else horizon) if self.has_slip else 0.0
        event_end = end if completed else horizon
        t2 = max(end - t1, 0.05) if completed else max(horizon - t1, 0.5)
        t3 = 0.0
        if self.goal in ("max-recovery", "max-boost"):
            if t1 >= horizon:
                t1 = 0.5 * horizon
            t2 = max(min(event_end, horizon) - t1, 1e-3)
            if self.n3:
                t3 = max(horizon - t1 - t2, 0.0)
        last_locked = max([t[i] for i, r in enumerate(rows) if r["phase"] == "locked"], default=t1)
        return {"t1": t1, "t2": t2, "t3": t3, "at": at, "last_locked": last_locked}

    def initial_point(self, summary, rows, horizon):
        """z0 in the order of self.z, from each symbol's name."""
        g = self.guess(summary, rows, horizon)
        t1, t2, t3, at, last = g["t1"], g["t2"], g["t3"], g["at"], g["last_locked"]
        sc = self.sc
        z0 = []
        for s in self.z:
            name = s.name()
            kind, _, idx = name.partition("_")
            i = int(idx.lstrip("lo")) if idx.lstrip("lo").isdigit() else 0
            if kind in ("ww1", "wf1", "q1", "f1", "f1s"):
                tt = t1 * i / self.n1
                v = {"ww1": at("w_w_rad_s", tt) / sc["w_w"], "wf1": at("w_f_rad_s", tt) / sc["w_f"],
                     "q1": at("clutch_loss_j", tt) / sc["q"]}.get(kind)
                if v is None:
                    v = at("normal_force_n", min(tt, t1 * 0.999999)) / sc["force"]
            elif kind in ("ww2", "wf2"):
                tt = min(t1 + t2 * i / self.n2, last)
                v = at("w_w_rad_s" if kind == "ww2" else "w_f_rad_s", tt) / sc["w_w" if kind == "ww2" else "w_f"]
            elif kind == "u2":
                tt = min(t1 + t2 * (i + 0.5) / self.n2, last)
                v = max(at("kers_torque_nm", tt), 0.0) / sc["torque"]
            elif kind == "ww3":
                v = at("w_w_rad_s", t1 + t2 + t3 * i / self.n3) / sc["w_w"]
            elif kind in ("e3w", "e3f"):
                v = at("w_w_rad_s" if kind == "e3w" else "w_f_rad_s", min(t1 + t2, last)) / sc[
                    "w_w" if kind == "e3w" else "w_f"]
            else:
                v = {"T1": t1, "T2": t2, "T3": t3}[kind]
            z0.append(v)
        return z0

    def profile_point(self, rows, comb):
        """kers-opt's optimum as a point of this NLP, from its profile at the nodes."""
        sc = self.sc
        phase = {ph: [r for r in rows if r["phase"] == ph] for ph in ("slip", "locked", "off")}
        t1, t2 = comb["phase_durations_s"]
        value = {"ww1": ("slip", "w_w_rad_s", "w_w"), "wf1": ("slip", "w_f_rad_s", "w_f"),
                 "q1": ("slip", "clutch_loss_j", "q"), "f1": ("slip", "normal_force_n", "force"),
                 "f1s": ("slip", "normal_force_n", "force"), "ww2": ("locked", "w_w_rad_s", "w_w"),
                 "wf2": ("locked", "w_f_rad_s", "w_f"), "u2": ("locked", "kers_torque_nm", "torque"),
                 "ww3": ("off", "w_w_rad_s", "w_w")}
        z = []
        for s in self.z:
            kind, _, idx = s.name().partition("_")
            i = int(idx.lstrip("lo")) if idx.lstrip("lo").isdigit() else 0
            if kind in value:
                ph, col, scale = value[kind]
                z.append(float(phase[ph][i][col]) / sc[scale])
            elif kind in ("e3w", "e3f"):
                col, scale = ("w_w_rad_s", "w_w") if kind == "e3w" else ("w_f_rad_s", "w_f")
                z.append(float(phase["locked"][-1][col]) / sc[scale])
            else:
                z.append({"T1": t1, "T2": t2, "T3": comb["after_event_s"]}[kind])
        return z

    def residual(self, z):
        """The largest violation of a row or a bound at z (scaled)."""
        g = ca.Function("g", [ca.vertcat(*self.z)], [ca.vertcat(*self.g)])(z).full().ravel()
        worst = 0.0
        for v, lo, hi in list(zip(g, self.lbg, self.ubg)) + list(zip(z, self.lbz, self.ubz)):
            worst = max(worst, lo - v, v - hi)
        return worst

    def nlp(self):
        return {"x": ca.vertcat(*self.z), "f": self.f, "g": ca.vertcat(*self.g)}


def limits_of(pf, combination, plant):
    """The limits kers-opt solved the combination under (`imposed`), in SI."""
    imp = combination["imposed"]
    target = imp["target_flywheel_rpm"]
    locked = pf["scenario"].get("locked_torque_nm")
    if imp["power_cap_w"] is not None:
        raise ValueError("a power cap is not posed here")
    return {
        "rate_limit": imp["rate_limit_n_per_s"],
        "clutch_energy_budget_j": imp["clutch_energy_budget_j"],
        "lockup_deadline_s": imp["lockup_deadline_s"],
        "smooth_lockup_force_n": imp["smooth_lockup_force_n"],
        "target_w_f": rpm(target) if target is not None else None,
        "horizon_s": imp["horizon_s"],
        "torque_max": locked if locked is not None else (
            plant.brake_demand if plant.charge else plant.kers_torque),
    }


def trigger_state(out, cft, gear):
    """(w_w, w_f) at the first node of kers-opt's optimum: the state after the entry."""
    with open(os.path.join(out, f"profile_cft{cft}_gear{gear}.csv")) as f:
        first = next(csv.DictReader(f))
    return float(first["w_w_rad_s"]), float(first["w_f_rad_s"])


# Each solver first with the exact Hessian CasADi gives; where that does not converge
# (the capacity cap min(T_kw, k F_N,max / (tau_f tau_kin)) inside the locked dynamics is
# a kink that the exact-Hessian Newton steps cycle on), with the remedy each solver has:
# IPOPT's L-BFGS, fatrop's exact Hessian convexified block by block (eigenvalues clipped).
MAX_ITER = 1000
IPOPT = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
         "ipopt.linear_solver": "mumps", "ipopt.max_iter": MAX_ITER}
IPOPT_REMEDY = ("L-BFGS", {"ipopt.hessian_approximation": "limited-memory"})
FATROP = {"structure_detection": "auto", "print_time": False, "fatrop.print_level": 0,
          "fatrop.max_iter": MAX_ITER}
FATROP_REMEDY = ("convexified", {"convexify_strategy": "eigen-clip"})
JIT = {"jit": True, "compiler": "shell", "jit_options": {"compiler": "gcc", "flags": ["-O2"], "verbose": False}}


class Run:
    """One solver on one NLP: objective, status, iterations, median time, build time."""

    def __init__(self, name, hessian, objective, status, iterations, converged, time_s, build_s, cpu_s=None):
        self.name, self.hessian, self.objective, self.status = name, hessian, objective, status
        self.iterations, self.converged, self.time_s, self.build_s = iterations, converged, time_s, build_s
        self.cpu_s = cpu_s


def run_solver(name, hessian, tr, plugin, opts, z0, runs):
    """Builds the solver (timed: the JIT compile is in it) and solves from z0, `runs`
    times where it converges (once where it does not), the median call time."""
    opts = dict(opts)
    if plugin == "fatrop":
        opts["equality"] = tr.eq
    t0 = time.perf_counter()
    solver = ca.nlpsol(name.replace("-", "_"), plugin, tr.nlp(), opts)
    build = time.perf_counter() - t0
    args = dict(x0=z0, lbx=tr.lbz, ubx=tr.ubz, lbg=tr.lbg, ubg=tr.ubg)
    times, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        res = solver(**args)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        if not solver.stats()["success"]:
            break
    st = solver.stats()
    return Run(name, hessian, tr.objective(res["x"]), str(st.get("return_status")),
               st.get("iter_count"), bool(st["success"]), statistics.median(times), build,
               statistics.median(cpu))


def casadi_solvers(tr_flat, tr_staged, tr_jit, z0s, runs, jit=True):
    """IPOPT on kers-opt's NLP, fatrop on its stage form, fatrop JIT-compiled (from the
    MX form, whose code holds each interval map once): each run tried, the one that
    counts last."""
    out = {}
    for name, tr, plugin, base, remedy in (
            ("ipopt", tr_flat, "ipopt", IPOPT, IPOPT_REMEDY),
            ("fatrop", tr_staged, "fatrop", FATROP, FATROP_REMEDY)):
        z0 = z0s[tr.staged]
        progress(f"  {name}, exact Hessian")
        tried = [run_solver(name, "exact", tr, plugin, base, z0, runs)]
        if not tried[0].converged:
            progress(f"  {name}, {remedy[0]}")
            tried.append(run_solver(name, remedy[0], tr, plugin, dict(base, **remedy[1]), z0, runs))
        out[name] = tried
        if name == "fatrop" and jit:
            opts = dict(base, **JIT)
            if tried[-1].hessian != "exact":
                opts.update(remedy[1])
            progress("  fatrop, JIT (compiling)")
            out["fatrop-jit"] = [run_solver("fatrop-jit", tried[-1].hessian, tr_jit, plugin, opts, z0, runs)]
    return out


def kers_opt_times(k, problem, cft, gear, intervals, runs):
    """Medians of the SQP's and the whole solve's wall time (from the JSON), and of the
    process's CPU time (user + system: start-up, parsing and output included)."""
    solve, wall, cpu = [], [], []
    for r in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        d, _ = k.solve(problem, cft, gear, intervals, out_name=f"time{r}")
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        solve.append(d["timing"]["combinations"][0]["solve_time_s"])
        wall.append(d["timing"]["wall_time_s"])
    return statistics.median(solve), statistics.median(wall), statistics.median(cpu)


def agree(a, b):
    if a is None or b is None:
        return False
    return abs(a - b) <= REL_TOL * max(abs(a), abs(b), 1.0)


def progress(line):
    print(line, file=sys.stderr, flush=True)


def compare_problem(k, problem, args):
    progress(problem)
    pf = k.problem_file(problem)
    direction = pf["scenario"]["direction"]
    cft = args.cft if args.cft is not None else DEFAULT_CFT[direction]
    gear = args.gear or DEFAULT_GEAR
    d, out = k.solve(problem, cft, gear, args.intervals)
    comb = d["combinations"][0]
    if comb["status"] != "solved":
        return {"problem": problem, "cft": cft, "gear": gear, "note": f"kers-opt: {comb['status']}"}
    try:
        plant = Plant(pf, cft, gear)
        limits = limits_of(pf, comb, plant)
    except ValueError as e:
        return {"problem": problem, "cft": cft, "gear": gear, "note": f"not posed: {e}"}
    x0 = trigger_state(out, cft, gear)
    mesh = (pf["mesh"]["slip_intervals"], pf["mesh"]["locked_intervals"], pf["mesh"]["substeps"])
    mesh = (args.intervals, args.intervals, mesh[2])
    goal = pf["objective"]
    tr = {s: Transcription(plant, goal, limits, mesh, x0, staged=s) for s in (False, True)}
    tr_jit = Transcription(plant, goal, limits, mesh, x0, staged=True, sym=ca.MX)
    # The start: the run kers-opt starts from, where `simulate` can run it.
    if goal == "min-time":
        controller, start = f"const:{plant.f_max:g}", "fastest engagement"
    else:
        controller, start = None, f"baseline {pf['controller']}"
    if goal == "min-dissipation" and limits["lockup_deadline_s"] is not None and tr[False].has_slip:
        start += " (kers-opt: least-loss engagement)"
    with open(os.path.join(out, f"profile_cft{cft}_gear{gear}.csv")) as f:
        profile = list(csv.DictReader(f))
    residual = max(t.residual(t.profile_point(profile, comb)) for t in tr.values())
    summary, rows = k.simulate(problem, cft, gear, controller)
    z0s = {s: tr[s].initial_point(summary, rows, limits["horizon_s"]) for s in (False, True)}
    solvers = casadi_solvers(tr[False], tr[True], tr_jit, z0s, args.runs, jit=not args.no_jit)
    progress("  kers-opt")
    k_solve, k_wall, k_cpu = kers_opt_times(k, problem, cft, gear, args.intervals, args.runs)
    return {"problem": problem, "cft": cft, "gear": gear, "objective": comb["objective"],
            "iterations": comb["iterations"], "solve": k_solve, "wall": k_wall, "cpu": k_cpu,
            "solvers": solvers, "start": start, "has_slip": tr[False].has_slip,
            "n": (len(tr[False].z), len(tr[True].z)), "residual": residual}


def ms(t):
    return f"{1e3 * t:9.2f}" if t is not None else "        -"


def rel(a, b):
    return abs(a - b) / max(abs(a), abs(b), 1.0)


def print_runs(results):
    print(f"\nEvery run (objective in kers-opt's unit; agreement with kers-opt to {REL_TOL:.0e} "
          "relative):")
    for r in results:
        head = f"{r['problem']} j={r['cft']} gear {r['gear']}"
        if "note" in r:
            print(f"{head}: {r['note']}")
            continue
        print(f"{head}: kers-opt {r['objective']:.10g} in {r['iterations']} SQP iterations; "
              f"n = {r['n'][0]} (staged {r['n'][1]}); start: {r['start']}"
              f"{'' if r['has_slip'] else '; locked at the trigger (no slip phase)'}; kers-opt's "
              f"optimum meets this NLP's rows to {r['residual']:.1e}")
        for name, tried in r["solvers"].items():
            for run in tried:
                verdict = ("agrees" if agree(run.objective, r["objective"]) else "DIFFERS") \
                    if run.converged else "not converged"
                print(f"    {name:10} {run.hessian:12} {run.status:28} {run.iterations:5} it. "
                      f"{run.objective:.10g} (rel {rel(run.objective, r['objective']):.1e}) {verdict}; "
                      f"{ms(run.time_s).strip()} ms, built in {run.build_s:.2f} s")


def print_table(results):
    names = ["ipopt", "fatrop", "fatrop-jit"]
    print("\nSide by side (medians, ms; kers SQP = timing.combinations[0].solve_time_s, the SQP "
          "from its start; kers all = timing.wall_time_s, the combination's whole solve: trigger "
          "state, baseline, bounds, start, SQP, re-simulation; each CasADi solver's call from its "
          "start, built beforehand; x = solver time / kers SQP; * = not the exact Hessian, see "
          "above; ! = objective differs or not converged; jit s = the JIT build):")
    print(f"{'problem':26} {'objective':>13} {'ipopt':>13} {'fatrop':>13} | {'kers SQP':>9} "
          f"{'kers all':>9} {'ipopt':>9} {'fatrop':>9} {'f-jit':>9} | {'x ipopt':>7} "
          f"{'x fatrop':>8} {'x f-jit':>7} | {'jit s':>5}")
    for r in results:
        if "note" in r:
            print(f"{r['problem']:26} {r['note']}")
            continue
        last = {n: r["solvers"][n][-1] for n in names if n in r["solvers"]}
        if "fatrop-jit" not in last:
            last["fatrop-jit"] = Run("fatrop-jit", "-", math.nan, "skipped", None, False, None, math.nan)

        def mark(run):
            ok = run.converged and agree(run.objective, r["objective"])
            return ("" if run.hessian == "exact" else "*") + ("" if ok else "!")
        objs = " ".join(f"{last[n].objective:.7g}{mark(last[n]):>2}".rjust(13) for n in ("ipopt", "fatrop"))
        times = " ".join(ms(last[n].time_s) for n in names)
        ratios = " ".join(f"{(last[n].time_s or math.nan) / r['solve']:{w}.1f}" for n, w in zip(names, (7, 8, 7)))
        print(f"{r['problem']:26} {r['objective']:13.7g} {objs} | {ms(r['solve'])} {ms(r['wall'])} "
              f"{times} | {ratios} | {last['fatrop-jit'].build_s:5.1f}")


def print_cpu(results):
    """CPU time, which a loaded host inflates less than wall time. kers-opt's JSON has no
    CPU time of the SQP, so its whole process stands in (start-up, the baseline, the
    results folder and its plots included): the ratios are lower bounds."""
    names = ["ipopt", "fatrop", "fatrop-jit"]
    print("\nCPU time, ms (medians): kers-opt's whole process (solve --json, user + system, "
          "writing its results folder and plots included) and each CasADi solver's call "
          "(this process); x = solver / kers-opt process, a lower bound of the SQP's ratio")
    print(f"{'problem':26} {'kers proc':>9} {'ipopt':>9} {'fatrop':>9} {'f-jit':>9} | "
          f"{'x ipopt':>7} {'x fatrop':>8} {'x f-jit':>7}")
    for r in results:
        if "note" in r:
            continue
        cpu = [r["solvers"][n][-1].cpu_s if n in r["solvers"] else None for n in names]
        ratios = " ".join(f"{(c or math.nan) / r['cpu']:{w}.1f}" for c, w in zip(cpu, (7, 8, 7)))
        print(f"{r['problem']:26} {ms(r['cpu'])} {' '.join(ms(c) for c in cpu)} | {ratios}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kers-opt", default="target/release/kers-opt", help="the binary")
    ap.add_argument("--problem", action="append", help="only this problem (repeatable)")
    ap.add_argument("--cft", type=int, help="CFT ratio index (default: 3 on charge, 6 on discharge)")
    ap.add_argument("--gear", type=int, help=f"gear (default {DEFAULT_GEAR})")
    ap.add_argument("--intervals", type=int, default=50, help="intervals in each phase (default 50)")
    ap.add_argument("--runs", type=int, default=7, help="timed runs of each solver (default 7)")
    ap.add_argument("--no-jit", action="store_true", help="skip fatrop with JIT (its compile takes a minute)")
    args = ap.parse_args()
    binary = os.path.abspath(args.kers_opt)
    version = subprocess.run([binary, "--version"], capture_output=True, text=True).stdout.strip()
    print(f"{version}; CasADi {ca.__version__}; {args.intervals} + {args.intervals} intervals; "
          f"load average {os.getloadavg()[0]:.2f} (of {os.cpu_count()} cores)")
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="kers-casadi-") as tmp:
        # The JIT writes its sources and objects in the current folder: the temporary one.
        os.chdir(tmp)
        k = KersOpt(binary, tmp)
        results = [compare_problem(k, p, args) for p in args.problem or k.event_problems()]
        os.chdir(cwd)
    print_runs(results)
    print_table(results)
    print_cpu(results)
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    ok = all("note" not in r and all(t[-1].converged and agree(t[-1].objective, r["objective"])
                                     for t in r["solvers"].values()) for r in results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

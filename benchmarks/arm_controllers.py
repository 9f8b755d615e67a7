"""Benchmark: the 7-DOF arm's controller calls against qpsolvers + OSQP and qpsolvers + DAQP on the same QPs.

``python benchmarks/arm_controllers.py [--problems 1000] [--rounds 5]``

One run, one machine, interleaved rounds so that every method sees the same load:

1. A closed-loop trajectory of each controller on ``ArmTrack-v0`` at mass scale 2 (its feedforward needs
   128 % of joint 2's limit, so the torque box and the CLF row bind in a good share of the calls), 3 s,
   ``terminate_at_limits=False`` so that every trajectory is complete.
2. Per controller, on those states: the whole call ``ctrl(t, q, qd)`` (reference, model terms, QP,
   diagnostics), and the QP alone with the project's solver and with ``qpsolvers.solve_qp(...,
   solver="osqp")`` (default settings: the anchor) and ``solver="daqp"`` (the accuracy reference). The
   error columns are max |z − z_daqp| over all the states and over the states where a torque limit *and*
   the CLF row bind.
3. The model-free PD-QP with the joint-limit barrier rows (14 rows, DAQP on the dense form), on the same
   states with the policy-like u_ref of a safety filter (uniform in ±u_max, seeded).
4. Closed-loop steps per second (env step + controller at 1 kHz, nominal arm) for each controller.

Prints a table; the last lines are the goals' ratios, each against its anchor in the same run.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import qpsolvers

import pdqp_gym  # noqa: F401  (registers the envs)
from pdqp_gym.baselines import make
from pdqp_gym.baselines.joint_limits import JointLimitBarrier
from pdqp_gym.qp import QPError, solve

sys.path.insert(0, str(Path(__file__).resolve().parent))
from qp_solvers import closed_loop_rate, record_states, solution_vector, solver_case, stats, time_calls  # noqa: E402  (what every controller benchmark shares)

ENV = "pdqp_gym/ArmTrack-v0"
CONTROLLERS = ("mf_pdqp", "mb_pdqp", "io_qp", "robust_io_qp")
SOLVER = {"mf_pdqp": "exact clf_box", "mb_pdqp": "exact clf_box", "io_qp": "closed form / DAQP",
          "robust_io_qp": "DAQP native", "barrier": "DAQP, 14 barrier rows"}  # fmt: skip


def trajectory(name: str, mass_scale: float = 2.0, horizon: float = 3.0):
    env = gym.make(ENV, mass_scale=mass_scale, horizon=horizon, terminate_at_limits=False)
    return record_states(env, make(name, env))


def dense_args(problem):
    return solver_case(problem)[1]


def try_solve(problem):
    """The project's solver; a QPError (the controller then falls back to clip(u_ref)) returns None."""
    try:
        return solve(problem)
    except QPError:
        return None


def measure(name, ctrl, picked, problems, rounds):
    timings = {"call": [], "exact": [], "osqp": [], "daqp": []}
    args = [dense_args(p) for p in problems]
    for _ in range(rounds):
        if name != "barrier":
            timings["call"].append(time_calls(lambda s: ctrl(*s), picked))
        timings["exact"].append(time_calls(try_solve, problems))
        timings["osqp"].append(time_calls(lambda a: qpsolvers.solve_qp(*a, solver="osqp"), args))
        timings["daqp"].append(time_calls(lambda a: qpsolvers.solve_qp(*a, solver="daqp"), args))
    err_all = err_bind = err_osqp = 0.0
    binding = failures = 0
    for problem, a in zip(problems, args):
        ref = qpsolvers.solve_qp(*a, solver="daqp")
        if try_solve(problem) is None or ref is None:
            failures += 1
            continue
        z = solution_vector(problem)
        if name == "barrier":
            ref = ref[:-1]  # without the barrier slack
        err = float(np.abs(z - ref).max())
        err_all = max(err_all, err)
        x_osqp = qpsolvers.solve_qp(*a, solver="osqp")
        err_osqp = max(err_osqp, np.inf if x_osqp is None else float(np.abs(x_osqp[: len(ref)] - ref).max()))
        _, u, delta, _, status = solve(problem)
        limits = np.asarray(problem.u_max, dtype=float)
        at_limit = bool(np.any(np.abs(u) >= limits * (1 - 1e-12)))
        if at_limit and (status == "clf_active" or delta > 0):
            binding += 1
            err_bind = max(err_bind, err)
    med = {k: stats(np.concatenate(v)) for k, v in timings.items() if v}
    return med, err_all, err_bind, binding, err_osqp, failures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=1000, help="states (QPs) per controller")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    parser.add_argument(
        "--loop-seconds", type=float, default=2.0, help="simulated seconds per closed-loop run"
    )
    args = parser.parse_args()
    warnings.filterwarnings("ignore")  # qpsolvers' conversion notice; the gain-guarantee warnings

    overhead = stats(time_calls(lambda s: None, list(range(1000))))[0]
    print(f"{ENV}, mass scale 2, seed 0, 3 s; per-call timer overhead {overhead:.2f} µs (included)\n")
    rows = {}
    for name in (*CONTROLLERS, "barrier"):
        states = trajectory("mf_pdqp" if name == "barrier" else name)
        picked = [states[i] for i in np.linspace(0, len(states) - 1, args.problems).astype(int)]
        env = gym.make(ENV, mass_scale=2.0)
        ctrl = make("mf_pdqp" if name == "barrier" else name, env)
        env.close()
        if name == "barrier":
            ctrl = JointLimitBarrier(ctrl)
            rng = np.random.default_rng(0)
            problems = [ctrl.build(t, q.tolist(), qd.tolist()).with_reference(
                (rng.uniform(-1, 1, 7) * ctrl.u_max).tolist()) for t, q, qd in picked]  # fmt: skip
        else:
            problems = [ctrl.build(t, q.tolist(), qd.tolist()) for t, q, qd in picked]
        rows[name] = measure(name, ctrl, picked, problems, args.rounds)

    print(f"{'controller':13s} {'what':34s} {'median µs':>10s} {'p99 µs':>9s} {'max |z - daqp|':>15s}")
    for name, (med, err_all, err_bind, binding, err_osqp, failures) in rows.items():
        if "call" in med:
            print(
                f"{name:13s} {'whole call ctrl(t, q, qd)':34s} {med['call'][0]:10.2f} {med['call'][1]:9.2f}"
            )
        label = "" if "call" in med else name
        print(f"{label:13s} {'QP: ' + SOLVER[name]:34s} {med['exact'][0]:10.2f} {med['exact'][1]:9.2f} "
              f"{err_all:15.1e}")  # fmt: skip
        print(f"{'':13s} {'QP: qpsolvers osqp (default)':34s} {med['osqp'][0]:10.2f} {med['osqp'][1]:9.2f} "
              f"{err_osqp:15.1e}")  # fmt: skip
        print(f"{'':13s} {'QP: qpsolvers daqp':34s} {med['daqp'][0]:10.2f} {med['daqp'][1]:9.2f} "
              f"{'(reference)':>15s}")  # fmt: skip
        print(f"{'':13s} (a torque limit and the CLF row bind in {binding} of {args.problems} QPs; "
              f"max |z - daqp| there {err_bind:.1e}; {failures} where a solver failed)")  # fmt: skip

    print(f"\n{'controller':13s} {'closed-loop steps/s (nominal arm, env + controller, 1 kHz)':>60s}")
    loops = {}
    for name in ("mf_pdqp", "mb_pdqp", "pd", "io_qp"):
        env = gym.make(ENV, horizon=args.loop_seconds, terminate_at_limits=False)
        ctrl = make(name, env)
        loops[name] = closed_loop_rate(env, ctrl)
        env.close()
        print(f"{name:13s} {loops[name]:60,.0f}")

    mf, mb = rows["mf_pdqp"][0], rows["mb_pdqp"][0]
    print(f"\nmodel-free PD-QP: whole call {mf['call'][0]:.2f} µs (goal <= 5); qpsolvers+OSQP on its QPs "
          f"{mf['osqp'][0]:.0f} µs: ratio {mf['osqp'][0] / mf['call'][0]:.0f}x (goal >= 100x)")  # fmt: skip
    print(f"model-based PD-QP: whole call {mb['call'][0]:.2f} µs (goal <= 20); qpsolvers+OSQP on its QPs "
          f"{mb['osqp'][0]:.0f} µs: ratio {mb['osqp'][0] / mb['call'][0]:.0f}x")  # fmt: skip
    print(f"exactness against qpsolvers+DAQP where a limit and the CLF row bind: mf {rows['mf_pdqp'][2]:.1e},"
          f" mb {rows['mb_pdqp'][2]:.1e} (goal <= 1e-8)")  # fmt: skip
    print(f"closed loop env + model-free PD-QP: {loops['mf_pdqp']:,.0f} steps/s (goal >= 20,000)")


if __name__ == "__main__":
    main()

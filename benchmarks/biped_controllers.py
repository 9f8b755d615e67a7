"""Benchmark: the biped's controller calls (model + Jacobians + QP) against qpsolvers+OSQP on the same QPs.

``python benchmarks/biped_controllers.py [--problems 1000] [--rounds 5]``

One run, one machine, interleaved rounds so that every method sees the same load:

1. A closed-loop trajectory of each controller on ``Biped5Step-v1`` at inertia × 3 (the Fig. 3
   setting: the torque box and the CLF row are active in a good share of the calls).
2. Per controller, on those states: the whole call ``ctrl(t, q, qd)`` (outputs with their Jacobian,
   Pinocchio's D⁻¹, C, G, the projection (21), the QP and the diagnostics), and the QP alone with the
   project's solver and with ``qpsolvers.solve_qp(..., solver="osqp")`` (default settings, the anchor)
   and ``solver="daqp"`` (accuracy reference) on the same QPs.
3. Closed-loop steps per second (env step + controller at 1 kHz) from the gait's start.

Prints a table; the last line is the ratio of qpsolvers+OSQP's median QP time to the model-based
PD-QP's median whole call (goal: that call ≤ 50 µs).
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from qp_solvers import closed_loop_rate, record_states, solver_case, stats, time_calls  # noqa: E402  (what every controller benchmark shares)

ENV = "pdqp_gym/Biped5Step-v1"
CONTROLLERS = ("mb_pdqp", "mf_pdqp", "io_qp", "robust_io_qp")


def trajectory(name: str, mass_scale: float = 3.0) -> list[tuple[float, np.ndarray, np.ndarray]]:
    env = gym.make(ENV, mass_scale=mass_scale)
    return record_states(env, make(name, env))


def qp_of(ctrl, name: str, t, q, qd):
    """The QP the controller solves at a state (ClfPolytopeQP, ClfBoxQP or ClfDenseQP): its
    :func:`solver_case`; the project's solver is the controller's own path (closed form, DAQP when the
    torque box binds)."""
    return solver_case(ctrl.build(t, q.tolist(), qd.tolist()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=1000, help="states (QPs) per controller")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")  # qpsolvers' dense-to-sparse conversion notice for OSQP

    overhead = stats(time_calls(lambda s: None, list(range(1000))))[0]
    print(f"{ENV}, inertia x 3, seed 0; per-call timer overhead {overhead:.2f} µs (included)\n")
    rows, calls = [], {}
    for name in CONTROLLERS:
        states = trajectory(name)
        picked = [states[i] for i in np.linspace(0, len(states) - 1, args.problems).astype(int)]
        env = gym.make(ENV, mass_scale=3.0)
        ctrl = make(name, env)
        env.close()
        problems = [qp_of(ctrl, name, *s) for s in picked]
        timings = {"call": [], "exact": [], "osqp": [], "daqp": []}
        for _ in range(args.rounds):
            timings["call"].append(time_calls(lambda s: ctrl(*s), picked))
            timings["exact"].append(time_calls(lambda p: p[0](), problems))
            timings["osqp"].append(time_calls(lambda p: qpsolvers.solve_qp(*p[1], solver="osqp"), problems))
            timings["daqp"].append(time_calls(lambda p: qpsolvers.solve_qp(*p[1], solver="daqp"), problems))
        err_exact = err_osqp = 0.0
        box = 0
        for (_, qargs, vector), s in zip(problems, picked):
            ref = qpsolvers.solve_qp(*qargs, solver="daqp")
            err_exact = max(err_exact, float(np.abs(vector() - ref).max()))
            x = qpsolvers.solve_qp(*qargs, solver="osqp")
            err_osqp = max(err_osqp, np.inf if x is None else float(np.abs(x - ref).max()))
            ctrl(*s)
            box += bool(ctrl.diagnostics.active_limits.any())
        med = {k: stats(np.concatenate(v)) for k, v in timings.items()}
        calls[name] = med["call"]
        rows.append((name, med, err_exact, err_osqp, box / len(picked), len(states)))

    print(f"{'controller':13s} {'what':34s} {'median µs':>10s} {'p99 µs':>9s} {'max |x - daqp|':>15s}")
    for name, med, e_exact, e_osqp, box, n in rows:
        solver = {"mf_pdqp": "exact clf_box", "robust_io_qp": "DAQP native"}.get(name, "closed form / DAQP")
        print(f"{name:13s} {'whole call ctrl(t, q, qd)':34s} {med['call'][0]:10.2f} {med['call'][1]:9.2f}")
        print(
            f"{'':13s} {'QP: ' + solver:34s} {med['exact'][0]:10.2f} {med['exact'][1]:9.2f} {e_exact:15.1e}"
        )
        print(
            f"{'':13s} {'QP: qpsolvers osqp (default)':34s} {med['osqp'][0]:10.2f} {med['osqp'][1]:9.2f} "
            f"{e_osqp:15.1e}"
        )
        print(
            f"{'':13s} {'QP: qpsolvers daqp':34s} {med['daqp'][0]:10.2f} {med['daqp'][1]:9.2f} "
            f"{'(reference)':>15s}"
        )
        print(f"{'':13s} ({n} states in the step, torque limit active in {100 * box:.0f} % of the calls)")

    print(f"\n{'controller':13s} {'closed-loop steps/s (x 1, env + controller)':>45s}")
    for name in CONTROLLERS:
        env = gym.make(ENV)
        ctrl = make(name, env)
        rate = closed_loop_rate(env, ctrl)
        env.close()
        print(f"{name:13s} {rate:45,.0f}")

    osqp_mb = next(med["osqp"][0] for name, med, *_ in rows if name == "mb_pdqp")
    mb_call = calls["mb_pdqp"][0]
    print(f"\nratio vs qpsolvers+OSQP (median, same model-based PD-QP problems): qpsolvers+OSQP QP alone "
          f"{osqp_mb:.0f} µs / whole model-based PD-QP call {mb_call:.1f} µs = {osqp_mb / mb_call:.1f}x "
          f"(goal: call <= 50 µs)")  # fmt: skip


if __name__ == "__main__":
    main()

"""The cart-pole controllers' QPs: the project's solvers against qpsolvers (OSQP, DAQP), one run.

    python benchmarks/qp_solvers.py [--problems 2000] [--rounds 5]

1. A closed-loop trajectory: ``pdqp_gym/CartPole-v0`` at mass scale 3 from (2 m, 0.8 rad, 0, 0)
   under the model-free PD-QP for 10 s (the torque limits bind early in the transient).
2. The QP sequence of each controller (model-free PD-QP, model-based PD-QP, IO-QP) on
   ``--problems`` states spread over that trajectory, solved by the project's solver and by
   ``qpsolvers.solve_qp(..., solver="osqp")`` (default settings, as a user would call it) and
   ``solver="daqp"``, interleaved round by round; per-call medians and p99 [µs]; the largest
   deviation from qpsolvers+DAQP.
3. The whole controller call ``u = ctrl(t, q, qd)`` (model evaluation + QP + diagnostics) on the
   same states, and closed-loop steps per second (env + controller at 1 kHz, 10 s episodes).

Goals: model-free call ≤ 2.5 µs median and ≥ 300× faster than qpsolvers+OSQP on the
same QPs, agreeing with DAQP to 1e-8; model-based call ≤ 15 µs; closed loop ≥ 50,000 steps/s
with the model-free PD-QP. The last line is the ratio against qpsolvers+OSQP.
"""

from __future__ import annotations

import argparse
import time
import warnings

import gymnasium as gym
import numpy as np
import qpsolvers

import pdqp_gym  # noqa: F401
from pdqp_gym.baselines import make
from pdqp_gym.qp import solve

ENV = "pdqp_gym/CartPole-v0"
X0 = [2.0, 0.8, 0.0, 0.0]
CONTROLLERS = ["mf_pdqp", "mb_pdqp", "io_qp"]
ALL_CONTROLLERS = ["pd", "pd_gravity", "io_linearization", "io_qp", "robust_io_qp", "mb_pdqp", "mf_pdqp"]
clock = time.perf_counter


def record_states(env, ctrl, options=None, steps: int | None = None) -> list:
    """The states ``(t, q, q̇)`` (float, arrays) ``env`` visits under ``ctrl`` from ``reset(seed=0,
    options=options)``: every env step until the episode ends, or the first ``steps`` of them. Closes
    ``env``."""
    _, info = env.reset(seed=0, options=options)
    states = []
    while steps is None or len(states) < steps:
        states.append((info["t"], info["q"].copy(), info["qd"].copy()))
        _, _, terminated, truncated, info = env.step(ctrl(info["t"], info["q"], info["qd"]))
        if terminated or truncated:
            break
    env.close()
    return states


def solution_vector(qp) -> np.ndarray:
    """The project's solution of ``qp`` as one vector (x, δ), the layout of qpsolvers' variable."""
    x, _, delta, _, _ = solve(qp)
    return np.r_[np.asarray(x, dtype=float), delta]


def solver_case(qp) -> tuple:
    """One QP as the benchmarks time it: ``(the project's solver on it, qpsolvers' dense arguments
    (P, q, G, h), its solution as a vector (x, δ))``; the two functions take no argument."""
    dense = qp.to_dense()
    up, lo = np.isfinite(dense.upper), np.isfinite(dense.lower)
    G = np.vstack([dense.A[up], -dense.A[lo]])
    h = np.concatenate([dense.upper[up], -dense.lower[lo]])
    return (lambda: solve(qp)), (dense.H, dense.f, G, h), (lambda: solution_vector(qp))


def trajectory(steps: int = 10_000) -> list[tuple[float, np.ndarray, np.ndarray]]:
    env = gym.make(ENV, mass_scale=3.0)
    return record_states(env, make("mf_pdqp", env), {"initial_state": X0}, steps)


def qp_sequence(name: str, states) -> list:
    """Per state: :func:`solver_case` of the controller's QP (ClfBoxQP for the PD-QPs, ClfPolytopeQP for
    the IO-QP)."""
    env = gym.make(ENV, mass_scale=3.0)
    ctrl = make(name, env)
    env.close()
    return [solver_case(ctrl.build(t, q.tolist(), qd.tolist())) for t, q, qd in states]


def time_calls(fn, items) -> np.ndarray:
    out = np.empty(len(items))
    for i, item in enumerate(items):
        start = clock()
        fn(item)
        out[i] = clock() - start
    return out * 1e6


def stats(us: np.ndarray) -> tuple[float, float]:
    return float(np.median(us)), float(np.percentile(us, 99))


def closed_loop_rate(env, ctrl, options=None, repeats: int = 3) -> float:
    """Median over ``repeats`` episodes (seed 0, reset ``options``) of env steps per second, each step
    the controller's call on the env's state then ``env.step``."""
    rates = []
    for _ in range(repeats):
        _, info = env.reset(seed=0, options=options)
        steps, start, done = 0, clock(), False
        while not done:
            _, _, terminated, truncated, info = env.step(ctrl(info["t"], info["q"], info["qd"]))
            steps += 1
            done = terminated or truncated
        rates.append(steps / (clock() - start))
    return float(np.median(rates))


def batch_mean_us(fn, items, rounds: int = 5) -> float:
    """Median over rounds of the mean time per call in a tight loop (no per-call timer)."""
    means = []
    for _ in range(rounds):
        start = clock()
        for item in items:
            fn(item)
        means.append((clock() - start) / len(items) * 1e6)
    return float(np.median(means))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--problems", type=int, default=2000, help="QPs per controller for the library solvers"
    )
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")  # qpsolvers' dense-to-sparse conversion notice for OSQP

    states = trajectory()
    picked = [states[i] for i in np.linspace(0, len(states) - 1, args.problems).astype(int)]
    overhead = stats(time_calls(lambda s: None, picked))[0]
    print(f"trajectory: {len(states)} states; {len(picked)} QPs per controller; "
          f"per-call timer overhead (empty call) {overhead:.2f} µs, "
          f"included in the per-call figures\n")  # fmt: skip

    rows = []
    osqp_mf = exact_mf = None
    calls = {}
    for name in CONTROLLERS:
        problems = qp_sequence(name, picked)
        env = gym.make(ENV, mass_scale=3.0)
        ctrl = make(name, env)
        env.close()
        timings = {"exact": [], "osqp": [], "daqp": [], "call": []}
        errors = {"exact": 0.0, "osqp": 0.0}
        for _ in range(args.rounds):  # interleaved: every method sees the same load
            timings["exact"].append(time_calls(lambda p: p[0](), problems))
            timings["osqp"].append(time_calls(lambda p: qpsolvers.solve_qp(*p[1], solver="osqp"), problems))
            timings["daqp"].append(time_calls(lambda p: qpsolvers.solve_qp(*p[1], solver="daqp"), problems))
            timings["call"].append(time_calls(lambda s: ctrl(*s), picked))
        for _, qargs, vector in problems:
            ref = qpsolvers.solve_qp(*qargs, solver="daqp")
            errors["exact"] = max(errors["exact"], float(np.abs(vector() - ref).max()))
            x_osqp = qpsolvers.solve_qp(*qargs, solver="osqp")
            err = np.inf if x_osqp is None else float(np.abs(x_osqp - ref).max())
            errors["osqp"] = max(errors["osqp"], err)
        med = {k: stats(np.concatenate(v)) for k, v in timings.items()}
        med["call_batch"] = (batch_mean_us(lambda s: ctrl(*s), picked), float("nan"))
        calls[name] = med["call"]
        rows.append((name, med, errors))
        if name == "mf_pdqp":
            osqp_mf, exact_mf = med["osqp"][0], med["exact"][0]

    print(f"{'controller':12s} {'solver':26s} {'median µs':>10s} {'p99 µs':>9s} {'max |x - daqp|':>15s}")
    for name, med, errors in rows:
        solver = "exact (clf_box)" if name != "io_qp" else "closed form / DAQP"
        print(
            f"{name:12s} {solver:26s} {med['exact'][0]:10.2f} {med['exact'][1]:9.2f} {errors['exact']:15.1e}"
        )
        print(
            f"{'':12s} {'qpsolvers osqp (default)':26s} {med['osqp'][0]:10.2f} {med['osqp'][1]:9.2f} "
            f"{errors['osqp']:15.1e}"
        )
        print(
            f"{'':12s} {'qpsolvers daqp':26s} {med['daqp'][0]:10.2f} {med['daqp'][1]:9.2f} "
            f"{'(reference)':>15s}"
        )
        print(f"{'':12s} {'whole call ctrl(t, q, qd)':26s} {med['call'][0]:10.2f} {med['call'][1]:9.2f}")
        print(f"{'':12s} {'  same, loop mean':26s} {med['call_batch'][0]:10.2f}")

    print(f"\n{'controller':18s} {'call median µs':>15s} {'closed-loop steps/s':>20s}")
    for name in ALL_CONTROLLERS:
        env = gym.make(ENV, mass_scale=3.0)
        ctrl = make(name, env)
        call_us = calls.get(name) or stats(time_calls(lambda s: ctrl(*s), picked))
        rate = closed_loop_rate(env, ctrl, {"initial_state": X0})
        env.close()
        print(f"{name:18s} {call_us[0]:15.2f} {rate:20,.0f}")

    mf_call = calls["mf_pdqp"][0]
    print(f"\nratio vs qpsolvers+OSQP (median per call, same model-free PD-QP problems): whole call "
          f"ctrl(t, q, qd) {osqp_mf / mf_call:.0f}x, exact solver alone {osqp_mf / exact_mf:.0f}x "
          f"(goal >= 300; whole call {mf_call:.2f} µs, goal <= 2.5)")  # fmt: skip


if __name__ == "__main__":
    main()

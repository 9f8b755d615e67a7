"""Throughput of the native vector envs against ``gym.make_vec(..., "sync")``, the single env and the
physics floor, all measured in the same run.

    python benchmarks/vector_envs.py [--num-envs 16] [--rounds 9] [--ids ID ...] [--law]

For each env id, N = ``--num-envs`` sub-envs, interleaved round by round (medians over ``--rounds``):

- ``native``: ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``;
- ``sync``: ``gym.make_vec(id, num_envs=N, vectorization_mode="sync")`` (the anchor);
- ``single``: one ``gym.make(id)`` env stepped in a loop;
- ``subproc`` (residual ids): SB3's ``SubprocVecEnv`` with 2 workers, ``pdqp-train``'s default;
- ``floor``: bare PyBullet on the native env's own N clients: set the torques, step, read the joint
  states, nothing else. For a residual id the floor is per physics step; its agent-steps/s is the
  robot-steps/s divided by the physics steps per agent step.
- ``floor, one client``: the same N robots loaded into one PyBullet client (one ``stepSimulation`` per
  physics step for all of them), to show whether sharing a client would pay.

Rates are agent steps per second summed over the N sub-envs (env steps for the base ids), with seeded
uniform random actions (:func:`scale_of`).
The table gives each rate and its ratio to ``sync``, ``floor`` and ``single``. The last line gives, for
the first id, the issue's three ratios: native / floor, native / single, and native / SubprocVecEnv (for a
residual id; the gain over the single env of each is native / single and subproc / single).

``--law`` first times the residual law of ``CartPoleTrackResidual-v0`` (the model-free PD-QP with a
residual in u_ref) for N robots at N = 4, 16, 64, 256, on seeded states near the reference with residuals
uniform in ±50 N (a fifth to a half of the CLF rows active): one ``ResidualLaw.batch`` call, the vector env's
three laws without per-call checks (numpy columns, Python rows, compiled), and N scalar calls (the anchor).
Medians of 300 calls, in µs per robot; this sets ``ResidualPDQPVectorEnv``'s ``batch_rows``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import gymnasium as gym
import numpy as np
import pybullet as p

import pdqp_gym  # noqa: F401  (registers the envs)

IDS = ["pdqp_gym/CartPoleTrackResidual-v0", "pdqp_gym/CartPole-v0", "pdqp_gym/CartPoleTrack-v0",
       "pdqp_gym/Biped5Step-v1", "pdqp_gym/Biped5StepResidual-v0"]  # fmt: skip
clock = time.perf_counter


def scale_of(env_id: str) -> float:
    """Actions are uniform in ± scale × the action bound: the whole normalised residual range on the residual
    ids, a tenth of the torque limits on the base ids (full-range random torques end a cart-pole episode in
    a few dozen steps, and the benchmark would time resets)."""
    return 1.0 if "Residual" in env_id else 0.1


def run_vector(env, actions) -> float:
    start = clock()
    for a in actions:
        env.step(a)
    return actions.shape[0] * actions.shape[1] / (clock() - start)


def run_single(env, actions) -> float:
    start = clock()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return len(actions) / (clock() - start)


def run_subproc(venv, actions) -> float:
    start = clock()
    for a in actions:
        venv.step(a)
    return actions.shape[0] * actions.shape[1] / (clock() - start)


def run_floor(bases, steps: int) -> float:
    """Robot-steps/s of bare PyBullet on the envs' own clients (torques set, one step, state read)."""
    calls = [(b._set_motors, b._step_simulation, b._get_joint_states, b._body, b._actuated, b._joints,
              [0.0] * b.m) for b in bases]  # fmt: skip
    start = clock()
    for _ in range(steps):
        for set_motors, step, read, body, act, joints, u in calls:
            set_motors(body, act, p.TORQUE_CONTROL, forces=u)
            step()
            states = read(body, joints)
            _ = [s[0] for s in states], [s[1] for s in states]
    return steps * len(calls) / (clock() - start)


def shared_client(bases) -> tuple[int, list[int]]:
    """One PyBullet client holding a copy of each base env's robot, set up as the envs set theirs up."""
    client = p.connect(p.DIRECT)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    p.setPhysicsEngineParameter(fixedTimeStep=bases[0].time_step, numSubSteps=0, physicsClientId=client)
    bodies = []
    for b in bases:
        body = p.loadURDF(str(b._urdf_file), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                          physicsClientId=client)  # fmt: skip
        joints = list(range(p.getNumJoints(body, physicsClientId=client)))
        p.setJointMotorControlArray(body, joints, p.VELOCITY_CONTROL, forces=[0.0] * len(joints),
                                    physicsClientId=client)  # fmt: skip
        bodies.append(body)
    return client, bodies


def run_shared_floor(client: int, bodies: list[int], bases, steps: int) -> float:
    """Robot-steps/s of bare PyBullet with all robots in one client: torques set per robot, one
    ``stepSimulation``, states read per robot."""
    act, joints, u = bases[0]._actuated, bases[0]._joints, [0.0] * bases[0].m
    start = clock()
    for _ in range(steps):
        for body in bodies:
            p.setJointMotorControlArray(body, act, p.TORQUE_CONTROL, forces=u, physicsClientId=client)
        p.stepSimulation(physicsClientId=client)
        for body in bodies:
            states = p.getJointStates(body, joints, physicsClientId=client)
            _ = [s[0] for s in states], [s[1] for s in states]
    return steps * len(bodies) / (clock() - start)


def median_us(fn, calls: int = 300) -> float:
    times = []
    for _ in range(calls):
        start = clock()
        fn()
        times.append(clock() - start)
    return statistics.median(times) * 1e6


def time_law(rng) -> None:
    """µs per robot of the residual law at N robots (module docstring): one ``ResidualLaw.batch`` call (with
    its checks), ``ModelFreePDQP.batch_columns`` (numpy, without them), ``solve_rows`` (Python, row by row),
    ``compiled_rows`` (Numba, when installed), against N scalar ``ResidualLaw`` calls (the anchor)."""
    from pdqp_gym.qp import clf_box_jit

    env = gym.make("pdqp_gym/CartPoleTrackResidual-v0")
    env.reset(seed=0)
    law = env.unwrapped.law
    ctrl = law.controller
    head = ("N", "CLF active", "batch", "columns", "rows", "compiled", "scalar (anchor)", "scalar / best")
    print("residual law, µs per robot, medians of 300 calls")
    print(" ".join(f"{h:>{w}s}" for h, w in zip(head, (5, 11, 8, 8, 8, 9, 16, 14))))
    for n in (4, 16, 64, 256):
        t = np.full(n, 0.5)
        q, qd = rng.normal(0, 0.1, (n, 2)), rng.normal(0, 0.3, (n, 2))
        r = rng.uniform(-50, 50, (n, 2))
        share = ctrl.batch(t, q, qd, r).clf_active.mean()
        q_d, v_d, _ = ctrl.joint_reference.evaluate(0.5)
        cols = np.array(q_d)[:, None], np.array(v_d)[:, None]
        rows = [(q[k].tolist(), qd[k].tolist(), r[k].tolist()) for k in range(n)]
        lists = [v for v in zip(*rows)]
        state = np.ascontiguousarray(np.hstack([q, qd]))
        ref_rows = np.ascontiguousarray(np.tile(q_d, (n, 1))), np.ascontiguousarray(np.tile(v_d, (n, 1)))
        x, xd, rt = q.T.copy(), qd.T.copy(), r.T.copy()
        batch = median_us(lambda t=t, q=q, qd=qd, r=r: law.batch(t, q, qd, r)) / n
        columns = median_us(lambda x=x, xd=xd, rt=rt, cols=cols: ctrl.batch_columns(x, xd, *cols, rt)) / n
        by_rows = median_us(lambda lists=lists, n=n: ctrl.solve_rows(lists[0], lists[1], [q_d] * n, [v_d] * n,
                                                                      lists[2])) / n  # fmt: skip
        compiled = math.nan
        if clf_box_jit.AVAILABLE:
            ctrl.compiled_rows(state, *ref_rows, r)  # compile (or load the cache) first
            compiled = median_us(lambda s=state, ref=ref_rows, r=r: ctrl.compiled_rows(s, *ref, r)) / n
        scalar = median_us(lambda rows=rows: [law(0.5, a, b, c) for a, b, c in rows]) / n
        best = min(batch, columns, by_rows, compiled if math.isfinite(compiled) else math.inf)
        print(f"{n:5d} {share:11.2f} {batch:8.2f} {columns:8.2f} {by_rows:8.2f} {compiled:9.2f} "
              f"{scalar:16.2f} {scalar / best:13.1f}x")  # fmt: skip
    env.close()
    print()


def bench(env_id: str, n: int, rounds: int, agent_steps: int, rng) -> dict[str, float]:
    residual = "Residual" in env_id
    native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync")
    single = gym.make(env_id)
    subproc = None
    if residual:
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import SubprocVecEnv

        from pdqp_gym.agents.train import EnvFactory

        subproc = make_vec_env(EnvFactory(env_id), n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
        subproc.reset()
    native.reset(seed=0)
    sync.reset(seed=0)
    single.reset(seed=0)
    high = native.single_action_space.high * scale_of(env_id)
    substeps = native.unwrapped.substeps if residual else 1
    bases = [env.unwrapped.env.unwrapped if residual else env for env in native.unwrapped.envs]
    client, bodies = shared_client(bases)
    rates: dict[str, list[float]] = {
        "native": [],
        "sync": [],
        "single": [],
        "floor": [],
        "floor, one client": [],
    }
    if subproc is not None:
        rates["subproc"] = []
    for _ in range(rounds):
        acts = rng.uniform(-1, 1, (agent_steps, n, high.size)) * high
        rates["native"].append(run_vector(native, acts))
        rates["sync"].append(run_vector(sync, acts))
        rates["single"].append(run_single(single, acts[:, 0].repeat(max(n // 4, 1), axis=0)))
        if subproc is not None:
            rates["subproc"].append(run_subproc(subproc, acts[:, :2].repeat(max(n // 4, 1), axis=0)))
        rates["floor"].append(run_floor(bases, agent_steps * substeps) / substeps)
        rates["floor, one client"].append(
            run_shared_floor(client, bodies, bases, agent_steps * substeps) / substeps
        )
        native.reset(seed=0)  # the floor moved the robots: the next round starts from a fresh reset
    for env in (native, sync, single):
        env.close()
    p.disconnect(physicsClientId=client)
    if subproc is not None:
        subproc.close()
    return {k: statistics.median(v) for k, v in rates.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--ids", nargs="+", default=IDS)
    parser.add_argument("--agent-steps", type=int, default=0,
                        help="steps per round per sub-env (default 10 residual, 200 base)")  # fmt: skip
    parser.add_argument(
        "--law", action="store_true", help="time the batched law against the scalar one first"
    )
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    if args.law:
        time_law(rng)
    results = {}
    for env_id in args.ids:
        steps = args.agent_steps or (10 if "Residual" in env_id else 200)
        results[env_id] = bench(env_id, args.num_envs, args.rounds, steps, rng)
    print(f"N = {args.num_envs} sub-envs; agent steps/s summed over them (env steps/s for base ids), medians "
          f"of {args.rounds} interleaved rounds")  # fmt: skip
    print(f"{'env':34s} {'variant':17s} {'steps/s':>10s} {'/ sync':>8s} {'/ floor':>8s} {'/ single':>9s}")
    for env_id, r in results.items():
        for name, rate in r.items():
            print(f"{env_id:34s} {name:17s} {rate:10,.0f} {rate / r['sync']:7.2f}x {rate / r['floor']:7.2f}x "
                  f"{rate / r['single']:8.2f}x")  # fmt: skip
    first = args.ids[0]
    r = results[first]
    line = (
        f"{first} at N = {args.num_envs}: native / floor {r['native'] / r['floor']:.2f} (goal >= 0.5), "
        f"native / single {r['native'] / r['single']:.2f}x (goal >= 3)"
    )
    if "subproc" in r:
        line += f", native / SubprocVecEnv {r['native'] / r['subproc']:.2f}x (goal >= 2)"
    print(line + f", native / sync {r['native'] / r['sync']:.2f}x")


if __name__ == "__main__":
    main()

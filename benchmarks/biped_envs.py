"""env.step throughput of the biped envs against Gymnasium's MuJoCo Walker2d-v5 (a planar biped under real
contact) and InvertedPendulum-v5, measured in the same run, and what their per-step kinematics cost.

Every env is made with ``gym.make`` (default wrappers) and stepped in interleaved blocks, so that all see
the same machine load; the table gives the median of the blocks, the last line the ratio of
``Biped5Walk-v0`` against the anchor. Workloads:

- ``random``: pre-sampled uniform random actions over the action space, resetting whenever an episode
  ends (as ``benchmarks/env_throughput.py`` does; the biped falls within a few hundred steps);
- ``walk`` (Biped5Walk-v0 only): the torques of a recorded 20-step walk of ``mb_pdqp`` replayed open loop
  from the same start, so that almost every step has a foot in contact (the controller's own cost is
  excluded: ``benchmarks/biped_controllers.py`` measures it).

Walker2d-v5 steps 4 physics steps of 2 ms per env step (125 Hz control); the pdqp_gym bipeds step one
physics step of 1 ms (1 kHz control), so steps/s compare env-step costs, not simulated seconds. The row
``floor`` is bare PyBullet on ``Biped5Step``'s robot: set the torques, step, read the joint states.

The second table times, per call, the kinematics an env step needs on the pinned biped (hip, both knees,
swing-foot position and the swing foot's vertical velocity) three ways, on the same seeded states and
checked equal to 1e-12: the closed form the envs use (``Biped5Model.points`` and
``swing_foot_velocity``), Pinocchio (``forwardKinematics`` with velocities and a swing-foot frame), and
PyBullet's link states (``getLinkStates`` with velocities and forward kinematics, plus the rotation of the
calf's end point); CPU time of the thread, median of interleaved rounds.

    python benchmarks/biped_envs.py [--blocks 15] [--steps 3000]

Goal: Biped5Walk-v0 / Walker2d-v5 >= 1.5 (random actions).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet as p

import pdqp_gym  # noqa: F401  (registers the envs)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from env_throughput import make_envs, run_block  # noqa: E402  (what every env benchmark shares)

ANCHOR = "Walker2d-v5"
PENDULUM = "InvertedPendulum-v5"
WALK = "pdqp_gym/Biped5Walk-v0"
ENVS = [WALK, "pdqp_gym/Biped5Step-v2", "pdqp_gym/Biped5Step-v1", PENDULUM, ANCHOR]
FLOOR_ENV = "pdqp_gym/Biped5Step-v1"


def recorded_walk() -> np.ndarray:
    """The torques of one 20-step walk of the model-based PD-QP on Biped5Walk-v0, seed 0."""
    from pdqp_gym.baselines import make

    env = gym.make(WALK)
    ctrl = make("mb_pdqp", env)
    ctrl.reset()
    _, info = env.reset(seed=0)
    torques = []
    while True:
        u = ctrl(info["t"], info["q"], info["qd"])
        torques.append(u)
        _, _, terminated, truncated, info = env.step(u)
        if terminated or truncated:
            break
    env.close()
    return np.array(torques)


def floor_block(env: gym.Env, actions: np.ndarray) -> float:
    """Steps per second of bare PyBullet on the env's robot: torques set, one step, joint states read."""
    base = env.unwrapped
    body, motors, joints = base._body, base._actuated, base._joints
    set_motors, step, read = base._set_motors, base._step_simulation, base._get_joint_states
    torque = p.TORQUE_CONTROL
    start = time.perf_counter()
    for u in actions.tolist():
        set_motors(body, motors, torque, forces=u)
        step()
        read(body, joints)
    return len(actions) / (time.perf_counter() - start)


def kinematics(states: int = 2000, rounds: int = 7) -> dict[str, tuple[float, float]]:
    """``{way: (median µs per call, largest deviation from the closed form [m, m/s])}`` for the three ways
    to the kinematics of an env step (module docstring)."""
    import pinocchio as pin

    env = gym.make(FLOOR_ENV)
    env.reset(seed=0)
    base = env.unwrapped
    model = base.model
    rng = np.random.default_rng(0)
    qs = (base.gait.q0 + rng.uniform(-0.3, 0.3, (states, 5))).tolist()
    qds = (base.gait.qd0 + rng.uniform(-2.0, 2.0, (states, 5))).tolist()

    def closed_form(q, qd):
        _, z_hip, z_knee, z_sw_knee, x_sw, z_sw = model.points(q)
        return z_hip, z_knee, z_sw_knee, x_sw, z_sw, model.swing_foot_velocity(q, qd)[1]

    pm = model.pin_model.copy()
    calf = pm.getJointId("nonstance_knee")
    tip = pin.SE3(np.eye(3), np.array([0.0, 0.0, -model.Lc]))  # the calf's end: the swing foot
    foot = pm.addFrame(
        pin.Frame("swing_foot", calf, pm.getFrameId("nonstance_calf"), tip, pin.FrameType.OP_FRAME)
    )
    pdata = pm.createData()
    hip, knee, sw_knee = (pm.getJointId(n) for n in ("stance_hip", "stance_knee", "nonstance_knee"))
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def pinocchio(q, qd):
        pin.forwardKinematics(pm, pdata, np.array(q), np.array(qd))
        p_foot = pin.updateFramePlacement(pm, pdata, foot).translation
        v_foot = pin.getFrameVelocity(pm, pdata, foot, world).linear
        o = pdata.oMi
        z = (o[hip].translation[2], o[knee].translation[2], o[sw_knee].translation[2])
        return (*z, p_foot[0], p_foot[2], v_foot[2])

    client, body = base.client, base._body
    links = [base._link_index[n] for n in ("torso", "stance_thigh", "nonstance_calf")]
    reset, get_states, rotate = client.resetJointState, client.getLinkStates, client.multiplyTransforms
    offset, unit = [0.0, 0.0, -model.Lc], [0.0, 0.0, 0.0, 1.0]

    def link_states(q, qd):
        torso, thigh, calf_ = get_states(body, links, computeLinkVelocity=1, computeForwardKinematics=1)
        p_foot = rotate(calf_[4], calf_[5], offset, unit)[0]
        w, v, com = calf_[7], calf_[6], calf_[0]  # the foot's velocity: v_com + ω × r, r = foot − com
        r = [p_foot[i] - com[i] for i in range(3)]
        return (torso[4][2], thigh[4][2], calf_[4][2], p_foot[0], p_foot[2], v[2] + w[0] * r[1] - w[1] * r[0])

    def set_state(q, qd):  # PyBullet reads its own state: the same (q, q̇) set beforehand, not timed
        for j, a, b in zip(base._joints, q, qd):
            reset(body, j, a, b)

    # PyBullet's link velocity is its centre of mass's (getLinkState's [6], [7]): r from there.
    fns = {
        "closed form (the envs')": closed_form,
        "Pinocchio": pinocchio,
        "PyBullet link states": link_states,
    }
    deviation = dict.fromkeys(fns, 0.0)
    for q, qd in zip(qs[:200], qds[:200]):
        set_state(q, qd)
        want = np.array(closed_form(q, qd))
        for name, fn in fns.items():
            deviation[name] = max(deviation[name], float(np.abs(np.array(fn(q, qd)) - want).max()))
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            start = time.thread_time()  # CPU time of this thread: what the other jobs' load changes least
            for q, qd in zip(qs, qds):
                fn(q, qd)
            times[name].append((time.thread_time() - start) / states * 1e6)
    env.close()
    return {name: (statistics.median(v), deviation[name]) for name, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blocks", type=int, default=15, help="blocks per env (interleaved)")
    parser.add_argument("--steps", type=int, default=3000, help="env steps per block")
    args = parser.parse_args()

    envs, actions = make_envs(ENVS, args.steps)
    walk = recorded_walk()
    walk_env = gym.make(WALK)
    rates: dict[str, list[float]] = {name: [] for name in [*ENVS, "walk", "floor"]}
    for _ in range(args.blocks):
        for env_id in ENVS:
            rates[env_id].append(run_block(envs[env_id], actions[env_id]))
        walk_env.reset(seed=0)
        rates["walk"].append(run_block(walk_env, walk[: args.steps]))
        envs[FLOOR_ENV].reset(seed=0)
        rates["floor"].append(floor_block(envs[FLOOR_ENV], actions[FLOOR_ENV]))
    for env in [*envs.values(), walk_env]:
        env.close()

    anchor, pendulum = statistics.median(rates[ANCHOR]), statistics.median(rates[PENDULUM])
    print(f"{'env':36s} {'workload':>8s} {'median steps/s':>15s} {'min':>9s} {'max':>9s} {'vs anchor':>10s} "
          f"{'vs ' + PENDULUM:>23s}")  # fmt: skip
    for name in [*ENVS, "walk", "floor"]:
        env_id, load = {"walk": (WALK, "walk"), "floor": (f"floor ({FLOOR_ENV} robot)", "random")}.get(
            name, (name, "random")
        )
        med = statistics.median(rates[name])
        print(f"{env_id:36s} {load:>8s} {med:15,.0f} {min(rates[name]):9,.0f} {max(rates[name]):9,.0f} "
              f"{med / anchor:9.2f}x {med / pendulum:22.2f}x")  # fmt: skip

    title = "per-step kinematics (hip, knees, swing foot, its vertical velocity)"
    print(f"\n{title:44s} {'median µs/call':>15s} {'max |deviation| from the closed form':>38s}")
    for name, (us, dev) in kinematics().items():
        print(f"{name:44s} {us:15.2f} {dev:38.1e}")
    print()
    ratio = statistics.median(rates[WALK]) / anchor
    print(f"ratio {WALK} / {ANCHOR} (env.step throughput, random actions, median of {args.blocks} "
          f"interleaved blocks): {ratio:.2f}x  (goal >= 1.5)")  # fmt: skip


if __name__ == "__main__":
    main()

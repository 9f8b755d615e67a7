"""Recorded episodes of the biped envs replay: every observation, reward, flag and numeric info entry.

The episodes of :data:`EPISODES` were recorded on this tree (``python
tests/envs/test_biped_recorded_episodes.py`` rewrites ``tests/data/biped_episodes.npz``): the torques of
a controller in closed loop (or seeded random torques), and what the env returned at the reset and at
every step. The test replays the torques open loop and compares, so it checks the env alone, whatever
the controllers do.

Tolerances:

- the simulated state (``info["q"]``, ``info["qd"]``, ``info["t"]``, ``info["torque"]``, the observation's
  q, q̇ entries), the flags, the termination reasons and the number of steps are **exact**: PyBullet is
  deterministic and nothing the env computes from the state feeds back into the physics;
- every other number (outputs y, ẏ, phase, rewards, kinematics, ground reaction, impact, costs) to
  **1e-12** (absolute and relative): the same formulas evaluated by another library (Pinocchio, the math
  module, numpy) may round the last bits differently.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import pdqp_gym  # noqa: F401

DATA = Path(__file__).resolve().parent.parent / "data" / "biped_episodes.npz"
EPISODES = [
    ("pdqp_gym/Biped5Step-v1", "mb_pdqp", 1.0, 0, {}),
    ("pdqp_gym/Biped5Step-v1", "random", 1.0, 2, {}),
    ("pdqp_gym/Biped5Step-v1", "mb_pdqp", 3.0, 3, {"frame_skip": 4}),
    ("pdqp_gym/Biped5Step-v2", "mb_pdqp", 1.0, 0, {}),
    ("pdqp_gym/Biped5Step-v2", "io_qp", 3.0, 0, {}),
    ("pdqp_gym/Biped5Step-v2", "io_qp", 1.0, 2, {"frame_skip": 2, "init_noise": 0.05}),
    ("pdqp_gym/Biped5Step-v2", "mf_pdqp", 1.0, 2, {"frame_skip": 2, "init_noise": 0.05}),
    ("pdqp_gym/Biped5Step-v2", "mf_pdqp", 3.0, 2, {"frame_skip": 2, "init_noise": 0.05}),
    ("pdqp_gym/Biped5Step-v2", "mb_pdqp", 1.0, 1, {"init_noise": 0.05}),
    ("pdqp_gym/Biped5Step-v2", "random", 1.0, 2, {}),
    ("pdqp_gym/Biped5Walk-v0", "mb_pdqp", 1.0, 0, {"target_steps": 2}),
    ("pdqp_gym/Biped5Walk-v0", "random", 1.0, 2, {}),
    ("pdqp_gym/Biped5StepResidual-v0", "zero", 1.0, 0, {}),
    ("pdqp_gym/Biped5StepResidual-v0", "random", 1.0, 1, {}),
]
"""(env, controller with its documented defaults / ``"random"`` / ``"zero"`` actions, mass scale, seed,
env kwargs): steps that complete, scuff, slip, lift off and overstep, a walk of two steps, frame skips,
and the residual view of ``Biped5Step-v1`` (its observation carries the outputs)."""
MAX_STEPS = 1500
"""Longest recorded episode (the walk's two steps take about 900)."""
EXACT = ("t", "q", "qd", "torque", "limit_hit", "terminated", "truncated", "steps_completed", "stance_leg",
         "contact_violations", "mass_scale")  # fmt: skip
"""Entries compared exactly (see the module docstring); the observation's first 10 entries too, on the
bipeds themselves."""


def _flatten(prefix: str, value, out: dict) -> None:
    """Numeric leaves of ``value`` as float64 arrays under ``prefix`` (dicts nested with dots), strings
    and None as strings under ``"str:" + prefix``."""
    if isinstance(value, dict):
        for key in sorted(value):
            _flatten(f"{prefix}.{key}" if prefix else key, value[key], out)
    elif value is None or isinstance(value, str):
        out["str:" + prefix] = "<None>" if value is None else value
    else:
        out[prefix] = np.asarray(value, dtype=np.float64).ravel()


def _entries(obs, reward, terminated, truncated, info) -> dict:
    out: dict = {"obs": np.asarray(obs, dtype=np.float64).ravel()}
    for key, value in (("reward", reward), ("terminated", terminated), ("truncated", truncated)):
        out[key] = np.float64(value).ravel()
    _flatten("", info, out)
    return {k if k.startswith("str:") else f"num:{k}": v for k, v in out.items()}


def _actions(env, name: str, seed: int):
    """A function (info) -> action."""
    if name == "random":
        rng = np.random.default_rng(seed)
        space = env.action_space
        return lambda info: rng.uniform(space.low, space.high)
    if name == "zero":
        return lambda info: np.zeros(env.action_space.shape)
    from pdqp_gym.baselines import make

    ctrl = make(name, env)
    ctrl.reset()
    return lambda info: ctrl(info["t"], info["q"], info["qd"])


def episode(env_id: str, name: str, mass_scale: float, seed: int, env_kwargs: dict, actions=None):
    """``(actions (K, m), [entries of the reset, then of each step])``; ``actions`` replays given torques."""
    env = gym.make(env_id, mass_scale=mass_scale, **env_kwargs)
    try:
        obs, info = env.reset(seed=seed)
        rows = [_entries(obs, 0.0, False, False, info)]
        policy = None if actions is not None else _actions(env, name, seed)
        taken = []
        for k in range(MAX_STEPS if actions is None else len(actions)):
            u = np.asarray(policy(info) if actions is None else actions[k], dtype=np.float64)
            taken.append(u)
            obs, reward, terminated, truncated, info = env.step(u)
            rows.append(_entries(obs, reward, terminated, truncated, info))
            if terminated or truncated:
                break
    finally:
        env.close()
    return np.array(taken), rows


def _pack(tag: str, actions, rows) -> dict:
    """One episode as npz arrays: per key, the values of every row concatenated and each row's length
    (-1 where the row has no such key)."""
    out = {f"{tag}/actions": actions}
    keys = sorted({k for row in rows for k in row})
    for key in keys:
        if key.startswith("str:"):
            out[f"{tag}/{key}"] = np.array([row.get(key, "<absent>") for row in rows])
        else:
            parts = [row[key] for row in rows if key in row]
            out[f"{tag}/{key}"] = np.concatenate(parts) if parts else np.zeros(0)
            out[f"{tag}/{key}/len"] = np.array([len(row[key]) if key in row else -1 for row in rows])
    return out


def _tag(run) -> str:
    env_id, name, scale, seed, kwargs = run
    extra = "".join(f"-{k}{v}" for k, v in sorted(kwargs.items()))
    return f"{env_id.split('/')[1]}-{name}-x{scale:g}-seed{seed}{extra}"


def _unpack(data, tag: str) -> dict:
    """``{key: [value of each row, None where absent]}`` for one episode."""
    out = {}
    prefix = f"{tag}/"
    for name in data.files:
        if not name.startswith(prefix) or name.endswith("/len") or name == f"{tag}/actions":
            continue
        key = name[len(prefix) :]
        values = data[name]
        if key.startswith("str:"):
            out[key] = values.tolist()
            continue
        lengths = data[f"{name}/len"]
        rows, start = [], 0
        for n in lengths.tolist():
            if n < 0:
                rows.append(None)
            else:
                rows.append(values[start : start + n])
                start += n
        out[key] = rows
    return out


@pytest.fixture(scope="module")
def recorded():
    with np.load(DATA, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


class _Data(dict):
    @property
    def files(self):
        return list(self)


@pytest.mark.parametrize("run", EPISODES, ids=[_tag(r) for r in EPISODES])
def test_a_recorded_biped_episode_replays(run, recorded):
    tag = _tag(run)
    data = _Data(recorded)
    actions = data[f"{tag}/actions"]
    want = _unpack(data, tag)
    _, rows = episode(*run, actions=actions)
    got = _unpack(_Data(_pack(tag, actions, rows)), tag)
    bipeds = "Residual" not in run[0]
    if bipeds:
        assert sorted(got) == sorted(want), "the env reports other info entries than when recorded"
    else:  # the residual view's own info belongs to the wrapper: its observation, reward and flags here
        kept = ("num:obs", "num:reward", "num:terminated", "num:truncated")
        want = {k: v for k, v in want.items() if k in kept}
    for key, want_rows in want.items():
        got_rows = got[key]
        assert len(got_rows) == len(want_rows) == len(actions) + 1, key
        if key.startswith("str:"):
            assert got_rows == want_rows, key
            continue
        name = key[len("num:") :]
        for k, (a, b) in enumerate(zip(got_rows, want_rows)):
            assert (a is None) == (b is None), f"{key} at row {k}: present in one run only"
            if a is None:
                continue
            assert a.shape == b.shape, f"{key} at row {k}"
            if name in EXACT:
                np.testing.assert_array_equal(a, b, err_msg=f"{key} at row {k}")
            elif name == "obs" and bipeds:
                np.testing.assert_array_equal(a[:10], b[:10], err_msg=f"{key} (q, qd) at row {k}")
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=f"{key} at row {k}")
            else:
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=f"{key} at row {k}")


if __name__ == "__main__":  # re-record (a deliberate change of what the envs report)
    arrays: dict = {}
    for run in EPISODES:
        actions, rows = episode(*run)
        arrays.update(_pack(_tag(run), actions, rows))
        print(f"{_tag(run)}: {len(actions)} steps, {rows[-1].get('str:termination_reason')}", file=sys.stderr)
    DATA.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA, **arrays)
    print(f"wrote {DATA} ({len(EPISODES)} episodes, {DATA.stat().st_size / 1024:.0f} KiB)", file=sys.stderr)

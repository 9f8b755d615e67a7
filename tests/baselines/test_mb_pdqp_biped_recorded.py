"""The biped's model-based PD-QP (21)–(25) gives the recorded QPs and inputs on seeded states, to 1e-12.

``python tests/baselines/test_mb_pdqp_biped_recorded.py`` rewrites ``tests/data/mb_pdqp_biped.npz``: for
the one-step gait of ``Biped5Step-v1`` and the walking gait of ``Biped5Step-v2``, with their documented
gains, the QP of :meth:`build` (F_ref, the CLF row a, b, the map M, u_ref) and the call's input u at
seeded states: the gait's start plus U(± 0.2 rad, ± 2 rad/s), and states further out (U(± 0.6 rad,
± 6 rad/s)) where the torque box binds. A faster build path must reproduce them to 1e-12 (absolute and
relative): the same formulas, only their rounding may differ.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import pdqp_gym  # noqa: F401
from pdqp_gym.baselines import make

DATA = Path(__file__).resolve().parent.parent / "data" / "mb_pdqp_biped.npz"
ENVS = ("pdqp_gym/Biped5Step-v1", "pdqp_gym/Biped5Step-v2")
STATES = 200
"""Seeded states per env and spread."""


def states(env, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t (N,), q (N, 5), q̇ (N, 5))``: the gait's start plus near and far seeded noise."""
    rng = np.random.default_rng(seed)
    gait = env.unwrapped.gait
    ts, qs, qds = [], [], []
    for dq, dqd in ((0.2, 2.0), (0.6, 6.0)):
        ts.append(rng.uniform(0.0, gait.duration, STATES))
        qs.append(gait.q0 + rng.uniform(-dq, dq, (STATES, 5)))
        qds.append(gait.qd0 + rng.uniform(-dqd, dqd, (STATES, 5)))
    return np.concatenate(ts), np.concatenate(qs), np.concatenate(qds)


def evaluate(env_id: str, seed: int) -> dict[str, np.ndarray]:
    """The QPs and inputs of ``mb_pdqp`` (documented defaults) at :func:`states`."""
    env = gym.make(env_id)
    try:
        ctrl = make("mb_pdqp", env)
        t, q, qd = states(env, seed)
    finally:
        env.close()
    out: dict[str, list] = {
        "t": [],
        "q": [],
        "qd": [],
        "F_ref": [],
        "a": [],
        "b": [],
        "M": [],
        "u_ref": [],
        "u": [],
    }
    for tk, qk, qdk in zip(t.tolist(), q.tolist(), qd.tolist()):
        qp = ctrl.build(tk, qk, qdk)
        for key, value in (("t", tk), ("q", qk), ("qd", qdk), ("F_ref", qp.x_ref), ("a", qp.a), ("b", qp.b),
                           ("M", qp.M), ("u_ref", qp.u_ref), ("u", ctrl(tk, qk, qdk))):  # fmt: skip
            out[key].append(np.asarray(value, dtype=np.float64))
    return {key: np.array(values) for key, values in out.items()}


@pytest.fixture(scope="module")
def recorded():
    with np.load(DATA, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


@pytest.mark.parametrize("seed, env_id", enumerate(ENVS))
def test_the_model_based_pdqp_reproduces_its_recorded_qps_and_inputs(seed, env_id, recorded):
    got = evaluate(env_id, seed)
    tag = env_id.split("/")[1]
    for key in ("t", "q", "qd"):  # the same seeded states
        np.testing.assert_array_equal(got[key], recorded[f"{tag}/{key}"], err_msg=key)
    for key in ("F_ref", "a", "b", "M", "u_ref", "u"):
        np.testing.assert_allclose(got[key], recorded[f"{tag}/{key}"], rtol=1e-12, atol=1e-12, err_msg=key)
    assert np.any(np.isclose(np.abs(got["u"]), 5.0)), (
        "no state where the torque box binds: the test lost a case"
    )


if __name__ == "__main__":  # re-record (a deliberate change of the QP)
    arrays = {}
    for seed, env_id in enumerate(ENVS):
        for key, value in evaluate(env_id, seed).items():
            arrays[f"{env_id.split('/')[1]}/{key}"] = value
    DATA.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA, **arrays)
    print(f"wrote {DATA} ({DATA.stat().st_size / 1024:.0f} KiB)", file=sys.stderr)

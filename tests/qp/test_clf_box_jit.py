"""The compiled model-free PD-QP law (``pdqp_gym.qp.clf_box_jit``) equals the scalar controller call bit for
bit, on states where the CLF row and the limits bind."""

import gymnasium as gym
import numpy as np
import pytest

import pdqp_gym  # noqa: F401
from pdqp_gym.qp import clf_box_jit

pytestmark = pytest.mark.skipif(not clf_box_jit.AVAILABLE, reason="Numba (the 'fast' extra) is not installed")


@pytest.mark.parametrize("env_id", ["pdqp_gym/CartPoleTrack-v0", "pdqp_gym/ArmTrack-v0"])
def test_compiled_rows_equal_the_scalar_calls_bit_for_bit(env_id):
    from pdqp_gym import baselines

    env = gym.make(env_id)
    try:
        ctrl = baselines.make("mf_pdqp", env.unwrapped)
        n = ctrl.n
        rng = np.random.default_rng(3)
        rows = 400
        t = rng.uniform(0.0, 10.0, rows)
        q = rng.normal(0.0, 0.3, (rows, n))
        qd = rng.normal(0.0, 1.0, (rows, n))
        scale = np.asarray(ctrl._u_max)
        offset = rng.uniform(-1.0, 1.0, (rows, n)) * scale * rng.choice([0.0, 0.3, 1.5], (rows, 1))
        q_d = np.array([ctrl.joint_reference.evaluate(v)[0] for v in t])
        v_d = np.array([ctrl.joint_reference.evaluate(v)[1] for v in t])
        u, delta, active = ctrl.compiled_rows(np.hstack([q, qd]), q_d, v_d, offset)
        want_u, want_delta, want_active = [], [], []
        for k in range(rows):
            want_u.append(ctrl(float(t[k]), q[k], qd[k], u_ref_offset=offset[k]))
            d = ctrl.diagnostics
            want_delta.append(d.delta)
            want_active.append(d.status == "clf_active")
        np.testing.assert_array_equal(u, np.array(want_u))
        np.testing.assert_array_equal(delta, want_delta)
        np.testing.assert_array_equal(active, want_active)
        assert 0.2 < np.mean(want_active) < 0.9  # both branches, the CLF row active and not
        assert (np.abs(u) == scale).any()  # and inputs at their limits
    finally:
        env.close()

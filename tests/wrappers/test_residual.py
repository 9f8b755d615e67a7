"""The residual view's contracts: zero residual = plain PD-QP, filtering, action rates, spaces."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import pdqp_gym  # noqa: F401
from pdqp_gym import baselines
from pdqp_gym.envs.cartpole_v0 import CartPoleTrackEnv
from pdqp_gym.wrappers import ResidualPDQP
from pdqp_gym.wrappers.registration import RESIDUAL_BASES

ID = "pdqp_gym/CartPoleTrackResidual-v0"


@pytest.fixture
def make():
    made = []

    def _make(**kwargs):
        env = gym.make(ID, **kwargs).unwrapped
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


def plain_pdqp_trajectory(mass_scale: float, seed: int, physics_steps: int):
    """q at every physics step of the plain model-free PD-QP loop on the base env."""
    env = CartPoleTrackEnv(mass_scale=mass_scale)
    ctrl = baselines.make("mf_pdqp", env)
    _, info = env.reset(seed=seed)
    qs, torques = [], []
    for _ in range(physics_steps):
        u = ctrl(info["t"], info["q"], info["qd"])
        _, _, terminated, truncated, info = env.step(u)
        qs.append(info["q"].copy())
        torques.append(info["torque"].copy())
    env.close()
    return np.array(qs), np.array(torques)


class Recorder:
    """Stands in for the wrapper's ResidualLaw and records every physics step's call."""

    def __init__(self, law, controller):
        self.law, self.controller, self.calls = law, controller, []

    def __getattr__(self, name):
        return getattr(self.law, name)

    def __call__(self, t, q, qd, r):
        u = self.law(t, q, qd, r)
        qp = self.controller.build(t, [float(v) for v in q], [float(v) for v in qd])
        psi1, psi0 = qp.a, qp.b
        self.calls.append({"t": t, "q": list(q), "qd": list(qd), "u": np.array(u), "r": list(r),
                           "delta": self.law.delta, "clf": psi0 + float(np.dot(psi1, u)),
                           "active": self.law.clf_active})  # fmt: skip
        return u


@pytest.mark.parametrize("mode", ["reference", "torque"])
def test_zero_action_is_the_plain_model_free_pdqp_bit_for_bit(make, mode):
    env = make(mode=mode, mass_scale=2.5)
    env.reset(seed=3)
    qs = []
    for _ in range(25):  # 25 agent steps = 500 physics steps
        _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
        qs.append(info["q"].copy())
    ref_q, _ = plain_pdqp_trajectory(2.5, 3, 500)
    np.testing.assert_array_equal(np.array(qs), ref_q[19::20])


@pytest.mark.parametrize("rate, substeps", [(50.0, 20), (25.0, 40), (1000.0, 1)])
def test_action_rate_holds_the_residual_for_its_period(make, rate, substeps):
    env = make(mode="torque", policy_rate=rate, mass_scale=1.0)
    env.law = rec = Recorder(env.law, env.controller)
    env.reset(seed=0)
    actions = np.random.default_rng(1).uniform(-1, 1, (3, 2)).astype(np.float32)
    for k, a in enumerate(actions):
        _, _, _, _, info = env.step(a)
        assert info["t"] == pytest.approx((k + 1) * substeps * 1e-3, abs=1e-12)
        assert info["substeps"] == substeps
    assert len(rec.calls) == 3 * substeps
    for k, a in enumerate(actions):  # one residual per agent step, r = 0.5 u_max a
        held = {tuple(c["r"]) for c in rec.calls[k * substeps : (k + 1) * substeps]}
        assert held == {tuple((0.5 * 100.0 * a.astype(np.float64)).tolist())}


def test_bad_policy_rate_is_a_clear_error():
    with pytest.raises(ValueError, match="must divide the env's control rate"):
        gym.make(ID, policy_rate=300.0)
    with pytest.raises(ValueError, match="policy_rate must be > 0"):
        gym.make(ID, policy_rate=0.0)
    with pytest.raises(ValueError, match="unknown residual mode"):
        gym.make(ID, mode="residual")


def test_torque_mode_adds_the_residual_to_the_qp_output_then_clips(make):
    env = make(mode="torque", residual_scale=1.0, mass_scale=1.5)
    env.law = rec = Recorder(env.law, env.controller)
    env.reset(seed=2)
    for a in np.random.default_rng(2).choice([-1.0, 0.3, 1.0], (20, 2)).astype(np.float32):
        env.step(a)
    shadow = baselines.make("mf_pdqp", env.base_env)  # a fresh PD-QP on the recorded states
    for c in rec.calls:
        expected = np.clip(shadow(c["t"], c["q"], c["qd"]) + np.array(c["r"]), -100.0, 100.0)
        np.testing.assert_array_equal(c["u"], expected)
    assert any(np.any(np.abs(c["u"]) == 100.0) for c in rec.calls)  # full-range residuals do clip


def test_reference_mode_filters_the_residual_through_the_clf_row_and_limits(make):
    from pdqp_gym.qp import solve_clf_box

    env = make(mode="reference", residual_scale=1.0, mass_scale=3.0)
    env.law = rec = Recorder(env.law, env.controller)
    env.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if terminated or truncated:
            break
    u = np.array([c["u"] for c in rec.calls])
    clf = np.array([c["clf"] for c in rec.calls])
    delta = np.array([c["delta"] for c in rec.calls])
    assert len(rec.calls) == 2000
    assert np.all(np.abs(u) <= 100.0)
    assert np.all(clf <= delta + 1e-9 * (1 + np.abs(clf)))
    active = np.mean([c["active"] for c in rec.calls])
    assert active > 0.2, f"random residuals should bind the CLF row often, bound in {active:.0%}"
    # u is the QP's solution with u_ref = u_PD + r, and differs from the unfiltered u_PD + r.
    shadow = baselines.make("mf_pdqp", env.base_env)
    moved = 0
    for c in rec.calls[::10]:
        qp = shadow.build(c["t"], [float(v) for v in c["q"]], [float(v) for v in c["qd"]])
        u_pd, psi1, psi0 = qp.u_ref, qp.a, qp.b
        u_ref = [a + b for a, b in zip(u_pd, c["r"])]
        expected, *_ = solve_clf_box(u_ref, psi1, psi0, 1000.0, [100.0, 100.0])
        np.testing.assert_allclose(c["u"], expected, rtol=0, atol=1e-9)
        moved += np.linalg.norm(np.clip(u_ref, -100, 100) - c["u"]) > 1e-3
    assert moved > 20
    assert info["delta_max"] >= 0.0


def test_raw_mode_applies_the_scaled_action_without_a_qp(make):
    env = make(mode="raw", mass_scale=1.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5, -2.0], dtype=np.float32))  # -2 clips to -1
    np.testing.assert_array_equal(info["torque"], [50.0, -100.0])
    assert info["clf_active_steps"] == 0 and info["delta_max"] == 0.0


CHECKED = [(env_id, mode) for env_id in (ID, "pdqp_gym/Biped5StepResidual-v0")
           for mode in ("reference", "torque", "raw", "clf")] + [(ID, "io_residual")]  # fmt: skip
"""Every mode on every residual env that has its controller (no IO linearisation for the biped)."""


@pytest.mark.parametrize("env_id, mode", CHECKED)
def test_gymnasium_and_sb3_check_env_pass_without_warnings(env_id, mode):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, mode=mode).unwrapped
    m = env.action_space.shape[0]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env, skip_render_check=True)
            sb3_check_env(env, warn=True)
    finally:
        env.close()
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (m,), np.float32)
    assert np.all(np.isfinite(env.observation_space.high))


def test_observation_is_documented_and_built_from_t_q_qd_and_the_previous_action(make):
    env = make(mass_scale=2.0)
    obs, info = env.reset(seed=5)
    builder = env.observation_builder
    assert obs.dtype == np.float32 and obs.shape == (len(builder.names),) == (25,)
    assert builder.names[:4] == ["q0", "q1", "qd0", "qd1"] and builder.names[-1] == "prev_action1"
    np.testing.assert_array_equal(obs, builder(info["t"], info["q"], info["qd"], [0.0, 0.0]))
    a = np.array([0.3, -0.7], dtype=np.float32)
    obs, _, _, _, info = env.step(a)
    assert obs in env.observation_space
    np.testing.assert_array_equal(
        obs, builder(info["t"], info["q"], info["qd"], a.astype(np.float64).tolist())
    )
    # The error entries are e = q − q_d(t) over the documented scale 0.2.
    e_idx = builder.names.index("e0")
    np.testing.assert_allclose(obs[e_idx : e_idx + 2], info["error"] / 0.2, rtol=1e-6)


def test_reward_terms_sum_to_the_reward_and_track_the_error(make):
    env = make(mass_scale=1.0)
    env.reset(seed=0)
    for a in ([0, 0], [1, 1], [-1, 0.5]):
        _, reward, _, _, info = env.step(np.array(a, dtype=np.float32))
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert reward == pytest.approx(sum(terms), abs=1e-12) and len(terms) == 8
        assert 0.0 < info["reward_tracking"] <= 1.0
        assert "base_reward_tracking" in info  # the base env's terms are kept, renamed
        # sq_error_sum covers every physics step of the agent step, the last one included.
        assert info["sq_error_sum"] >= float(info["error"] @ info["error"])
        expected = math.exp(-float(info["error"] @ info["error"]) / 0.2**2)
        assert info["reward_tracking"] == pytest.approx(expected, abs=0.05)


def test_limit_hit_cost_charges_the_share_of_joint_steps_at_the_limit(make_env):
    """reward_limit_hits = −limit_hit_cost × Σ (inputs at ±u_max) / (physics steps × m), counted from the
    base env's own limit_hit flags at every physics step; 0 by default, and a negative weight is refused."""
    walk = "pdqp_gym/Biped5WalkResidual-v0"
    env = make_env(walk, limit_hit_cost=0.5, mass_scale=2.5).unwrapped
    flags = []
    base_step = env.env.step

    def recording_step(u):
        out = base_step(u)
        flags.append(out[4]["limit_hit"].copy())
        return out

    env.env.step = recording_step
    env.reset(seed=3)
    charged = []
    for _ in range(25):
        _, reward, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        step_flags = np.array(flags[-info["substeps"] :])
        assert step_flags.shape == (info["substeps"], 4)
        expected = -0.5 * step_flags.sum() / step_flags.size
        assert info["reward_limit_hits"] == pytest.approx(expected, abs=1e-12)
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert reward == pytest.approx(sum(terms), abs=1e-12)
        charged.append(info["reward_limit_hits"])
        if terminated or truncated:
            break
    assert min(charged) < -0.1  # the heavy robot's PD-QP sits at its limits: the term is not vacuous
    assert env.config()["limit_hit_cost"] == 0.5
    plain = make_env(walk, mass_scale=2.5).unwrapped
    plain.reset(seed=3)
    assert plain.limit_hit_cost == 0.0
    assert plain.step(np.zeros(4, dtype=np.float32))[4]["reward_limit_hits"] == 0.0
    with pytest.raises(ValueError, match="limit_hit_cost must be finite and >= 0"):
        make_env(walk, limit_hit_cost=-1.0)
    with pytest.raises(ValueError, match="limit_hit_cost must be finite and >= 0"):
        make_env(walk, limit_hit_cost=float("nan"))


@pytest.mark.parametrize("env_id", sorted(RESIDUAL_BASES))
def test_the_limit_hit_share_divides_by_the_inputs_the_base_env_flags(make_env, env_id):
    """reward_limit_hits divides by physics steps × m: m is the action's length and the base env's limit_hit
    flags' on every robot (cart-pole 2, bipeds 4, arm 7)."""
    env = make_env(env_id, mode="torque").unwrapped
    env.reset(seed=0)
    info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))[4]
    assert env.m == env.action_space.shape[0] == len(info["limit_hit"])


def test_mass_scale_is_drawn_from_1_to_3_by_default(make):
    env = make()
    scales = [env.reset(seed=s)[1]["mass_scale"] for s in range(10)]
    assert all(1.0 <= s <= 3.0 for s in scales) and len(set(scales)) == 10


def test_bad_actions_raise_before_the_simulation_moves(make):
    env = make()
    env.reset(seed=0)
    before = env.base_env.state
    for bad in (np.zeros(3), np.full(2, np.nan), "residual"):
        with pytest.raises(ValueError, match="Action"):
            env.step(bad)
    np.testing.assert_array_equal(before[0], env.base_env.state[0])


def test_out_of_range_actions_are_clipped_to_the_unit_box(make):
    a, b = make(mass_scale=1.0, mode="torque"), make(mass_scale=1.0, mode="torque")
    a.reset(seed=1), b.reset(seed=1)
    ia = a.step(np.array([5.0, -5.0], dtype=np.float32))[4]
    ib = b.step(np.array([1.0, -1.0], dtype=np.float32))[4]
    np.testing.assert_array_equal(ia["q"], ib["q"])


def test_seeded_resets_are_reproducible(make):
    env = make()

    def run(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in np.random.default_rng(0).uniform(-1, 1, (10, 2)).astype(np.float32):
            out.append(env.step(a)[0])
        return np.array(out)

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.allclose(run(7), run(8))


def test_the_wrapper_needs_a_pdqp_env():
    with pytest.raises(TypeError, match="pdqp_gym envs"):
        ResidualPDQP(gym.make("Pendulum-v1"))


def test_biped_residual_env_resets_into_its_spaces():
    env = gym.make("pdqp_gym/Biped5StepResidual-v0").unwrapped
    try:
        obs, _ = env.reset(seed=0)
        assert obs in env.observation_space and env.action_space.shape == (4,)
    finally:
        env.close()


def test_biped_zero_action_is_the_plain_pdqp_and_its_step_completes():
    env = gym.make("pdqp_gym/Biped5StepResidual-v0", mass_scale=2.0).unwrapped
    base = env.base_env
    env.reset(seed=1)
    qs = []
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        qs.append(info["q"].copy())
        if terminated or truncated:
            break
    reason, substeps = info["termination_reason"], info["substeps"]
    plain = gym.make(base.spec.id if base.spec else "pdqp_gym/Biped5Step-v1", mass_scale=2.0)
    ctrl = baselines.make("mf_pdqp", plain)
    _, info = plain.reset(seed=1)
    ref = []
    while True:
        _, _, terminated, truncated, info = plain.step(ctrl(info["t"], info["q"], info["qd"]))
        ref.append(info["q"].copy())
        if terminated or truncated:
            break
    plain.close()
    env.close()
    ref = np.array(ref)
    np.testing.assert_array_equal(np.array(qs[:-1]), ref[19::20][: len(qs) - 1])
    np.testing.assert_array_equal(qs[-1], ref[-1])
    assert len(ref) == 20 * (len(qs) - 1) + substeps
    assert reason == info["termination_reason"] == "step_complete"


def test_residual_envs_filter_and_agent_listing_need_no_torch():
    import os
    import subprocess
    import sys

    code = (
        "import sys, gymnasium as gym, pdqp_gym\n"
        "from pdqp_gym.envs.registration import RESIDUAL_ENV_IDS\n"
        "from pdqp_gym.wrappers import PDQPSafetyFilter\n"
        "for env_id in RESIDUAL_ENV_IDS:\n"
        "    env = gym.make(env_id); env.reset(seed=0); env.step(env.action_space.sample()); env.close()\n"
        "env = PDQPSafetyFilter(gym.make('pdqp_gym/CartPole-v0')); env.reset(seed=0); env.step([1.0, 2.0])\n"
        "import pdqp_gym.agents as agents\n"
        "from pdqp_gym import baselines\n"
        "assert agents.available('cartpole') == baselines.available('cartpole', kind='agent')\n"
        "bad = [m for m in ('torch', 'stable_baselines3') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})

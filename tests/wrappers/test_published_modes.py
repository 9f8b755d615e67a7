"""The published learned-CLF-QP baselines as residual modes, and the CLF-shaped reward.

``clf``: Choi et al., RSS 2020 (the agent corrects the CLF row of the model-based QP);
``io_residual``: Castañeda et al., L4DC 2020 (an additive correction on IO linearisation (37));
``reward="clf"``: CLF-RL (Li et al., 2025), built from the model-free PD-QP's V and V̇.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import pdqp_gym  # noqa: F401
from pdqp_gym import baselines
from pdqp_gym.envs.cartpole_v0 import CartPoleTrackEnv
from pdqp_gym.qp import solve_clf_box

ID = "pdqp_gym/CartPoleTrackResidual-v0"
BIPED = "pdqp_gym/Biped5StepResidual-v0"
U_MAX = np.array([100.0, 100.0])


@pytest.fixture
def make(make_env):
    """``make(env_id=ID, **kwargs)``: the residual env itself (closed at teardown)."""
    return lambda env_id=ID, **kwargs: make_env(env_id, **kwargs).unwrapped


class Recorder:
    """Stands in for the env's ResidualLaw and records the state, r and u of every physics step."""

    def __init__(self, law):
        self.law, self.calls = law, []

    def __getattr__(self, name):
        return getattr(self.law, name)

    def __call__(self, t, q, qd, r):
        u = self.law(t, q, qd, r)
        self.calls.append({"t": t, "q": [float(v) for v in q], "qd": [float(v) for v in qd], "r": list(r),
                           "u": np.array(u, dtype=float), "excess": self.law.excess})  # fmt: skip
        return u


def plain_trajectory(name: str, mass_scale: float, seed: int, physics_steps: int) -> np.ndarray:
    """q at every physics step of the registered controller ``name`` alone on CartPoleTrack-v0."""
    env = CartPoleTrackEnv(mass_scale=mass_scale)
    ctrl = baselines.make(name, env)
    _, info = env.reset(seed=seed)
    qs = []
    for _ in range(physics_steps):
        _, _, _, _, info = env.step(ctrl(info["t"], info["q"], info["qd"]))
        qs.append(info["q"].copy())
    env.close()
    return np.array(qs)


def test_action_spaces_of_the_published_modes(make):
    clf, io = make(mode="clf"), make(mode="io_residual")
    # clf: the row's m entries and its constant; io_residual: one correction per input.
    assert clf.action_space == gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert io.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert clf.controller.name == "mb_pdqp" and io.controller.name == "io_linearization"
    # The same observation as the other modes (the model-free PD-QP's reference), plus one more
    # previous-action entry in clf mode.
    ref = make(mode="reference")
    assert clf.observation_builder.names == ref.observation_builder.names[:-2] + [
        "prev_action0", "prev_action1", "prev_action2"]  # fmt: skip
    assert io.observation_builder.names == ref.observation_builder.names
    assert make(BIPED, mode="clf").action_space.shape == (5,)
    with pytest.raises(ValueError, match="Action dimension mismatch. Expected \\(3,\\)"):
        clf.reset(seed=0)
        clf.step(np.zeros(2))


@pytest.mark.parametrize("mode, name", [("clf", "mb_pdqp"), ("io_residual", "io_linearization")])
def test_zero_action_is_the_unmodified_controller(make, mode, name):
    env = make(mode=mode, mass_scale=2.5)
    env.reset(seed=3)
    qs = []
    for _ in range(25):  # 25 agent steps = 500 physics steps
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        qs.append(info["q"].copy())
    np.testing.assert_allclose(np.array(qs), plain_trajectory(name, 2.5, 3, 500)[19::20], rtol=0, atol=1e-12)


def test_clf_mode_solves_the_model_based_qp_with_the_corrected_row(make):
    env = make(mode="clf", mass_scale=2.0)
    env.law = rec = Recorder(env.law)
    env.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(40):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        assert np.all(np.abs(info["torque"]) <= U_MAX)
        if terminated or truncated:
            break
    shadow = baselines.make("mb_pdqp", env.base_env)
    moved = 0
    for c in rec.calls[::7]:
        qp = shadow.build(c["t"], c["q"], c["qd"])
        a = np.asarray(c["r"])  # the clipped action
        psi1, psi0 = np.asarray(qp.a), qp.b
        # ψ1' = ψ1 + s ‖ψ1‖ a_{1:2},  ψ0' = ψ0 + s Σ|ψ1,i| ū_i a_3,  s = 0.5 (by hand)
        psi1_c = psi1 + 0.5 * np.linalg.norm(psi1) * a[:2]
        psi0_c = psi0 + 0.5 * float(np.abs(psi1) @ U_MAX) * a[2]
        expected, *_ = solve_clf_box(list(qp.u_ref), psi1_c.tolist(), psi0_c, 1000.0, U_MAX.tolist())
        np.testing.assert_allclose(c["u"], expected, rtol=0, atol=1e-9)
        plain, *_ = solve_clf_box(list(qp.u_ref), psi1.tolist(), psi0, 1000.0, U_MAX.tolist())
        moved += np.linalg.norm(np.asarray(plain) - c["u"]) > 1e-3
        assert np.all(np.abs(c["u"]) <= U_MAX)
    assert moved > 10, "random corrections of the row should move the QP's solution"


def test_clf_mode_on_the_io_qp_corrects_its_row_on_mu(make):
    env = make(mode="clf", controller="io_qp", mass_scale=2.0)
    assert env.controller.name == "io_qp" and env.action_space.shape == (3,)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(20):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        assert np.all(np.abs(info["torque"]) <= U_MAX)
        d = env.controller.diagnostics
        assert d.clf_constraint <= d.delta + 1e-9 * (1 + abs(d.clf_constraint))  # the corrected row holds
        if terminated or truncated:
            break
    zero = make(mode="clf", controller="io_qp", mass_scale=2.0)
    zero.reset(seed=1)
    _, _, _, _, info = zero.step(np.zeros(3, dtype=np.float32))
    np.testing.assert_allclose(info["q"], plain_trajectory("io_qp", 2.0, 1, 20)[-1], rtol=0, atol=1e-12)


def test_io_residual_adds_the_correction_to_u_io_then_clips_and_charges_the_excess(make):
    env = make(mode="io_residual", residual_scale=1.0, mass_scale=1.5)
    env.law = rec = Recorder(env.law)
    env.reset(seed=2)
    rewards = []
    for a in np.random.default_rng(2).choice([-1.0, 0.3, 1.0], (10, 2)).astype(np.float32):
        _, _, terminated, _, info = env.step(a)
        rewards.append((info["reward_limit"], info["substeps"]))
        if terminated:
            break
    shadow = baselines.make("io_linearization", env.base_env)
    for c in rec.calls:
        u_io = np.asarray(shadow.build(c["t"], c["q"], c["qd"]).u_ref)  # (37) before its clip
        v = u_io + np.asarray(c["r"])
        np.testing.assert_allclose(c["u"], np.clip(v, -U_MAX, U_MAX), rtol=0, atol=1e-9)
        excess = float(np.sum(np.maximum(0.0, np.abs(v) - U_MAX) / U_MAX))
        assert c["excess"] == pytest.approx(excess, abs=1e-9)
    assert any(c["excess"] > 0 for c in rec.calls)  # full-range corrections exceed the limits
    # reward_limit = −limit_cost (1 by default in this mode) × mean excess over the agent step.
    k = rewards[0][1]
    first = np.mean([c["excess"] for c in rec.calls[:k]])
    assert rewards[0][0] == pytest.approx(-first, abs=1e-12)
    assert env.limit_cost == 1.0 and make(mode="torque").limit_cost == 0.0


def test_io_residual_needs_io_linearisation_for_the_robot(monkeypatch):
    from pdqp_gym.baselines import registry

    without_biped = {r: e for r, e in registry._ENTRIES["io_linearization"].items() if r != "biped5"}
    monkeypatch.setitem(registry._ENTRIES, "io_linearization", without_biped)
    with pytest.raises(ValueError, match="io_linearization"):
        gym.make(BIPED, mode="io_residual")


def test_zero_action_on_the_honest_biped_is_io_linearisation_alone(make):
    """``Biped5StepResidual-v1`` in io_residual mode with a = 0: the state at every agent step and the
    episode's end equal IO linearisation (37) alone on ``Biped5Step-v2`` in the harness's loop, to 1e-12."""
    env = make("pdqp_gym/Biped5StepResidual-v1", mode="io_residual", mass_scale=1.5)
    env.reset(seed=4)  # IO linearisation completes this step (424 physics steps)
    qs, info = [], {}
    for _ in range(200):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        qs.append(info["q"].copy())
        if terminated or truncated:
            break
    base = gym.make("pdqp_gym/Biped5Step-v2", mass_scale=1.5)
    ctrl = baselines.make("io_linearization", base)
    _, plain = base.reset(seed=4)
    plain_qs = []
    for k in range(1, 4001):
        _, _, terminated, truncated, plain = base.step(ctrl(plain["t"], plain["q"], plain["qd"]))
        if k % 20 == 0 or terminated or truncated:
            plain_qs.append(plain["q"].copy())
        if terminated or truncated:
            break
    base.close()
    assert len(qs) == 22 and info["termination_reason"] == plain["termination_reason"] == "step_complete"
    np.testing.assert_allclose(np.array(qs), np.array(plain_qs), rtol=0, atol=1e-12)


@pytest.mark.parametrize("mode", ["raw", "reference", "clf"])
def test_clf_reward_is_built_from_the_model_free_pdqps_V_and_Vdot(make, mode):
    env = make(mode=mode, reward="clf", mass_scale=1.5)
    env.law = rec = Recorder(env.law)
    _, info0 = env.reset(seed=6)
    V_fn = baselines.make("mf_pdqp", env.base_env).V
    kp, k0, sigma = 100.0, 1.0, 0.2  # the cart-pole's documented K_p, k0 and error scale σ
    V_sigma = 0.5 * sigma**2 * kp
    states = [(info0["t"], info0["q"], info0["qd"])]
    rng = np.random.default_rng(6)
    for _ in range(5):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        k = info["substeps"]
        terms = {key: v for key, v in info.items() if key.startswith("reward_")}
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
        assert terms["reward_tracking"] == 0.0
        # The states after each physics step are the next calls' states; the last is info's.
        after = [(c["t"], c["q"], c["qd"]) for c in rec.calls[-k + 1 :]]
        after.append((info["t"], info["q"], info["qd"]))
        before = [states[-1], *after[:-1]]
        V0 = [V_fn(*s) for s in before]
        V1 = [V_fn(*s) for s in after]
        value = np.mean([math.exp(-v / V_sigma) for v in V1])
        violation = [max(0.0, (b - a) / 1e-3 + k0 * b) for a, b in zip(V0, V1)]  # V̇ + λV, λ = k0
        dec = np.mean([math.exp(-v / (k0 * V_sigma)) - 1 for v in violation])
        assert terms["reward_clf_value"] == pytest.approx(value, abs=1e-9)
        assert terms["reward_clf_decrease"] == pytest.approx(dec, abs=1e-9)
        assert -1.0 <= terms["reward_clf_decrease"] <= 0.0 < terms["reward_clf_value"] <= 1.0
        states.append((info["t"], info["q"], info["qd"]))
        if terminated or truncated:
            break


def test_clf_reward_and_limit_cost_are_checked(make):
    with pytest.raises(ValueError, match="unknown reward 'lyapunov'; valid: tracking, clf"):
        make(reward="lyapunov")
    with pytest.raises(ValueError, match="limit_cost must be finite and >= 0"):
        make(mode="io_residual", limit_cost=-1.0)
    env = make(mode="raw", reward="clf")
    cfg = env.config()
    assert cfg["reward"] == "clf" and cfg["mode"] == "raw" and cfg["action_dim"] == 2

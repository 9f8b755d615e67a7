"""The residual views of the honest bipeds: ``Biped5StepResidual-v1`` (on ``Biped5Step-v2``) and
``Biped5WalkResidual-v0`` (on ``Biped5Walk-v0``): spaces and checkers, the step clock in the observation,
zero action = the plain model-free PD-QP, and the base env's physical checks unchanged."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import pdqp_gym  # noqa: F401
from pdqp_gym import baselines

STEP_ID, WALK_ID = "pdqp_gym/Biped5StepResidual-v1", "pdqp_gym/Biped5WalkResidual-v0"
BASES = {STEP_ID: "pdqp_gym/Biped5Step-v2", WALK_ID: "pdqp_gym/Biped5Walk-v0"}


@pytest.fixture
def make(make_env):
    return lambda env_id, **kwargs: make_env(env_id, **kwargs).unwrapped


@pytest.mark.parametrize("env_id", [STEP_ID, WALK_ID])
def test_gymnasium_and_sb3_check_env_pass_without_warnings(make, env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)
    assert env.base_env.spec is None or env.base_env.spec.id == BASES[env_id]
    assert type(env.base_env).__name__ == {STEP_ID: "Biped5StepV2Env", WALK_ID: "Biped5WalkEnv"}[env_id]
    scales = [env.reset(seed=s)[1]["mass_scale"] for s in range(6)]
    assert all(1.0 <= s <= 3.0 for s in scales) and len(set(scales)) == 6  # U(1, 3) by default


@pytest.mark.parametrize("env_id", [STEP_ID, WALK_ID])
def test_observation_carries_the_step_clock_and_the_stance_leg(make, env_id):
    env = make(env_id)
    names = env.observation_builder.names
    assert names[-7:-5] == ["step_phase", "stance"] and len(names) == 61
    assert env.observation_builder.clock is env.controller.clock  # the controller's own clock
    obs, _ = env.reset(seed=0)
    assert obs[names.index("step_phase")] == 0.0 and obs[names.index("stance")] == 1.0


def plain_walk(mass_scale: float, seed: int, physics_steps: int):
    """q, steps completed and contact violations at every physics step of the plain mf_pdqp loop."""
    env = gym.make("pdqp_gym/Biped5Walk-v0", mass_scale=mass_scale)
    ctrl = baselines.make("mf_pdqp", env)
    _, info = env.reset(seed=seed)
    out = []
    for _ in range(physics_steps):
        _, _, terminated, truncated, info = env.step(ctrl(info["t"], info["q"], info["qd"]))
        out.append((info["q"].copy(), info["steps_completed"], info["contact_violations"], info["t_step"]))
        if terminated or truncated:
            break
    env.close()
    return out


def test_walk_zero_action_is_the_plain_model_free_pdqp_on_its_step_clock(make):
    """Bit for bit over three steps (mass 1, seed 0: mf_pdqp walks), and the observation's clock entries
    follow the env's own t_step and stance leg (to one agent period: the clock restarts at the first
    observation after the touchdown, 20 ms at most; here the controller's clock sees every physics step)."""
    env = make(WALK_ID, mass_scale=1.0)
    names = env.observation_builder.names
    obs, _ = env.reset(seed=0)
    steps, qs, clock_rows = 0, [], []
    while steps < 3:
        obs, _, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        qs.append(info["q"].copy())
        steps = info["steps_completed"]
        clock_rows.append((obs[names.index("step_phase")], obs[names.index("stance")], info["t_step"],
                           info["stance_leg"], info["contact_violations"], steps))  # fmt: skip
        assert not (terminated or truncated)
    plain = plain_walk(1.0, 0, 20 * len(qs))
    np.testing.assert_array_equal(np.array(qs), np.array([row[0] for row in plain[19::20]]))
    T = env.base_env.gait.duration
    for phase, stance, t_step, leg, _, _ in clock_rows:
        assert stance == (1.0 if leg == 0 else -1.0)
        np.testing.assert_allclose(phase * T, t_step, atol=1e-9)  # the clock saw every physics step
    plain_rows = plain[19::20]
    assert [r[4] for r in clock_rows] == [p[2] for p in plain_rows]  # contact violations as the base env's
    assert [r[5] for r in clock_rows] == [p[1] for p in plain_rows]


@pytest.mark.parametrize("env_id", [STEP_ID, WALK_ID])
def test_info_counts_contact_violations_limit_hits_and_the_safety_cost(make, env_id):
    env = make(env_id, mass_scale=2.5)
    env.reset(seed=3)
    total_cost = 0.0
    terms = ("tracking", "clf_value", "clf_decrease", "limit", "action_rate", "failure", "success")
    while True:
        _, reward, terminated, truncated, info = env.step(np.ones(4, dtype=np.float32))
        total_cost += info["cost"]
        # The reward is the view's own terms: the base env's step bonus (base_reward_step) and its contact
        # are not paid, so neither a touchdown nor a flight earns anything by itself.
        np.testing.assert_allclose(reward, sum(info[f"reward_{k}"] for k in terms), atol=1e-12)
        assert 0 <= info["limit_hit_steps"] <= info["substeps"]
        if terminated or truncated:
            break
    assert "contact_violations" in info and "cost_contact" in info
    assert total_cost >= info["cost_contact"] >= 0.0
    assert not env.is_success(info)  # a constant full residual does not do the task


FLINGS = [(-5.0, -2.5, 5.0, -5.0), (-5.0, 5.0, -2.5, 5.0)]
"""The two constant torques that "complete" ``Biped5Step-v1``'s step by flinging the leg
(docs/biped_walk.md)."""


@pytest.mark.parametrize("env_id", [STEP_ID, WALK_ID])
@pytest.mark.parametrize("u", FLINGS)
def test_the_base_env_physical_checks_stop_the_fling_under_the_residual_view(make, env_id, u):
    """Raw mode, u = 5 N·m × a: the residual view applies the fling torques, and the base env's contact
    and step checks end the episode without success, as they do on the base env."""
    env = make(env_id, mode="raw", mass_scale=1.0)
    env.reset(seed=0)
    a = np.array(u, dtype=np.float32) / 5.0
    while True:
        _, _, terminated, truncated, info = env.step(a)
        np.testing.assert_allclose(info["torque"], u, atol=1e-12)
        if terminated or truncated:
            break
    assert info["termination_reason"] in ("slip", "liftoff", "fell", "scuff", "overstep")
    assert not env.is_success(info) and info["reward_failure"] == -10.0
    assert info.get("steps_completed", 0) == 0


def test_walk_native_vector_env_steps_each_robot_on_its_own_clock():
    vec = gym.make_vec(WALK_ID, num_envs=2, vectorization_mode="vector_entry_point", mass_scale=1.0)
    try:
        assert vec.lockstep is False  # one step clock per robot: no batched law
        vec.reset(seed=[0, 1])
        for _ in range(30):
            obs, _, _, _, info = vec.step(np.zeros((2, 4), dtype=np.float32))
        single = gym.make(WALK_ID, mass_scale=1.0).unwrapped
        single.reset(seed=1)
        for _ in range(30):
            obs1, *_ = single.step(np.zeros(4, dtype=np.float32))
        single.close()
        np.testing.assert_array_equal(obs[1], obs1)
    finally:
        vec.close()


def test_a_walk_agent_as_a_controller_reproduces_its_training_env_bit_for_bit(tmp_path):
    """A barely trained PPO agent (residuals small but not zero) through three touchdowns: the harness's
    loop on ``Biped5Walk-v0`` (controller and observation on their own step clock) and the residual env
    agree bit for bit, and loading it on another biped env names both envs."""
    from pdqp_gym.agents import make_controller
    from pdqp_gym.agents.train import train

    kwargs = {"target_steps": 3}
    path = train(env_id=WALK_ID, algo="ppo", total_timesteps=128, seed=1, out=tmp_path / "walk", n_envs=1,
                 vec="dummy", hyperparams={"n_steps": 128, "batch_size": 64, "n_epochs": 1},
                 env_kwargs=kwargs, eval_every=10_000, eval_seeds=(9000,), progress_bar=False)  # fmt: skip
    base = gym.make("pdqp_gym/Biped5Walk-v0", mass_scale=1.0, **kwargs)
    ctrl = make_controller(f"residual_ppo:{path}", base)
    env = gym.make(WALK_ID, mass_scale=1.0, **kwargs).unwrapped
    obs, _ = env.reset(seed=4)
    wrapper_q = []
    while True:
        action, _ = ctrl.policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        wrapper_q.append(info["q"].copy())
        if terminated or truncated:
            break
    env.close()
    _, info = base.reset(seed=4)
    ctrl.reset()
    qs = []
    while True:
        _, _, terminated, truncated, info = base.step(ctrl(info["t"], info["q"], info["qd"]))
        qs.append(info["q"].copy())
        if terminated or truncated:
            break
    base.close()
    k = len(qs) // 20
    np.testing.assert_array_equal(np.array(qs)[19::20][:k], np.array(wrapper_q)[:k])
    np.testing.assert_array_equal(qs[-1], wrapper_q[-1])
    assert info["steps_completed"] >= 1 and np.any(np.abs(ctrl.diagnostics.residual) > 0)
    with pytest.raises(ValueError, match=r"\[trained on pdqp_gym/Biped5WalkResidual-v0; this env is "
                       r"pdqp_gym/CartPoleTrack-v0\]"):  # fmt: skip
        make_controller(f"residual_ppo:{path}", gym.make("pdqp_gym/CartPoleTrack-v0"))

"""A shipped agent loaded on an env it was not trained for: one clear error that names both sides."""

from __future__ import annotations

import warnings

import pytest

import pdqp_gym  # noqa: F401
from pdqp_gym.agents import make_controller
from pdqp_gym.agents.registry import shipped_path

CARTPOLE_AGENT = f"residual:{shipped_path('residual_ppo', 'cartpole')}"
"""The shipped cart-pole agent (reference mode), by file, so that the env cannot pick its own robot's."""


@pytest.fixture
def envs(make_env):
    return lambda env_id, **kwargs: make_env(env_id, **kwargs).unwrapped


def test_other_robot_names_both_robots(envs):
    with pytest.raises(ValueError, match="trained on robot 'cartpole'; this env is robot 'biped5'"):
        make_controller(CARTPOLE_AGENT, envs("pdqp_gym/Biped5Step-v1"))
    with pytest.raises(ValueError, match="trained on robot 'cartpole'; this env is robot 'biped5'"):
        make_controller(CARTPOLE_AGENT, envs("pdqp_gym/Biped5StepResidual-v0"))
    biped_agent = f"residual:{shipped_path('residual_ppo', 'biped5')}"
    with pytest.raises(ValueError, match="trained on robot 'biped5'; this env is robot 'cartpole'"):
        make_controller(biped_agent, envs("pdqp_gym/CartPoleTrack-v0"))


@pytest.mark.parametrize("mode", ["torque", "raw", "clf", "io_residual"])
def test_other_mode_names_both_modes(envs, mode):
    env = envs("pdqp_gym/CartPoleTrackResidual-v0", mode=mode)
    expected = f"trained in residual mode 'reference'; this env is in mode '{mode}'"
    with pytest.raises(ValueError, match=expected):
        make_controller(CARTPOLE_AGENT, env)


def test_other_observation_space_names_both_shapes(envs):
    env = envs("pdqp_gym/CartPoleTrackResidual-v0", previews=[0.02])  # 6 entries fewer
    with pytest.raises(ValueError, match=r"observation of shape \(25,\); this env's observation space has "
                       r"shape \(19,\)"):  # fmt: skip
        make_controller(CARTPOLE_AGENT, env)


def test_the_env_it_was_trained_in_loads_and_runs(envs):
    env = envs("pdqp_gym/CartPoleTrackResidual-v0")
    ctrl = make_controller(CARTPOLE_AGENT, env)  # the residual env: its base env drives the controller
    obs, info = env.reset(seed=0)
    u = ctrl(info["t"], info["q"], info["qd"])
    assert u.shape == (2,) and ctrl.mode == "reference"


V1_AGENT = f"residual:{shipped_path('residual_ppo', 'biped5')}"
"""The biped agent trained on ``Biped5StepResidual-v0`` (the lenient ``Biped5Step-v1``)."""


TRAINED_ON = r"\[trained on pdqp_gym/Biped5StepResidual-v0; this env is "
SHAPES = r"observation of shape \(59,\); this env's observation space has shape \(61,\) "
LAYOUTS = r"another observation layout .* entry 54 is 'phase' in training, 'step_phase' here.*"


@pytest.mark.parametrize(
    "env_id, expected",
    [("pdqp_gym/Biped5StepResidual-v1", SHAPES), ("pdqp_gym/Biped5WalkResidual-v0", SHAPES),
     ("pdqp_gym/Biped5Step-v2", LAYOUTS), ("pdqp_gym/Biped5Walk-v0", LAYOUTS)],
)  # fmt: skip
def test_v1_biped_agent_on_the_honest_bipeds_names_both_envs(envs, env_id, expected):
    """The residual views: the observation shapes differ; the base envs: the layouts (the step clock)."""
    with pytest.raises(ValueError, match=expected + TRAINED_ON + env_id + r"\]"):
        make_controller(V1_AGENT, envs(env_id))


@pytest.mark.parametrize(
    "env_id, expected",
    [("pdqp_gym/Biped5Step-v1", r"another observation layout .* entry 54 is 'step_phase' in training"),
     ("pdqp_gym/Biped5Step-v0", r"cannot run on this env: .*mf_pdqp.* no actuated-joint reference")],
)  # fmt: skip
def test_honest_step_agent_on_the_pinned_bipeds_names_both_envs(envs, env_id, expected):
    """The shipped agent trained on Biped5Step-v2's view needs the step clock, which v1 does not have; v0's
    placeholder gait has no reference for its model-free PD-QP at all."""
    expected += r".*\[trained on pdqp_gym/Biped5StepResidual-v1; this env is "
    with pytest.raises(ValueError, match=expected + env_id + r"\]"):
        make_controller("residual_ppo_step_v2", envs(env_id))


def test_honest_step_agent_runs_on_the_env_it_was_trained_for(envs):
    env = envs("pdqp_gym/Biped5Step-v2")
    ctrl = make_controller("residual_ppo_step_v2", env)
    _, info = env.reset(seed=0)
    ctrl.reset()
    u = ctrl(info["t"], info["q"], info["qd"])
    assert u.shape == (4,) and bool((abs(u) <= env.unwrapped.u_max + 1e-12).all())


@pytest.mark.parametrize(
    ("name", "env_id", "trained"),
    [("residual_ppo_walk_clf_seed0", "pdqp_gym/Biped5Step-v2", "pdqp_gym/Biped5Walk-v0"),
     ("residual_ppo_step_v2", "pdqp_gym/Biped5Walk-v0", "pdqp_gym/Biped5Step-v2")],
)  # fmt: skip
def test_a_biped_agent_on_the_other_honest_task_warns_naming_both_envs(envs, name, env_id, trained):
    """The walk and the one step share the gait, the observation and the spaces, so the agent loads; a
    warning names the env it trained on and this one. On its own env it loads without one."""
    expected = f"trained on {trained} .*; this env is {env_id}: the agent runs off"
    with pytest.warns(UserWarning, match=expected):
        make_controller(name, envs(env_id))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_controller(name, envs(trained))

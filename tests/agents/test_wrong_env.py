"""A shipped agent loaded on an env it was not trained for: one clear error that names both sides."""

from __future__ import annotations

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

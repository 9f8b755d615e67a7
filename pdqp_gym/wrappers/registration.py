"""The registered residual env ids: the base env built from ``gym.make`` kwargs, then wrapped.

``gym.make("pdqp_gym/CartPoleTrackResidual-v0", mode="torque", mass_scale=2.0)`` sends the
wrapper's kwargs (:data:`WRAPPER_KWARGS`) to :class:`~pdqp_gym.wrappers.ResidualPDQP` and the others
to the base env.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from pdqp_gym.wrappers.residual import ResidualPDQP

WRAPPER_KWARGS = ("mode", "policy_rate", "residual_scale", "controller", "previews", "tracking_scale",
                  "action_rate_cost", "failure_penalty", "reward", "limit_cost",
                  "limit_hit_cost")  # fmt: skip
"""``gym.make`` kwargs that go to :class:`ResidualPDQP`; the others go to the base env."""
RESIDUAL_BASES = {
    "pdqp_gym/CartPoleTrackResidual-v0": "pdqp_gym/CartPoleTrack-v0",
    "pdqp_gym/Biped5StepResidual-v0": "pdqp_gym/Biped5Step-v1",
    "pdqp_gym/Biped5StepResidual-v1": "pdqp_gym/Biped5Step-v2",
    "pdqp_gym/Biped5WalkResidual-v0": "pdqp_gym/Biped5Walk-v0",
    "pdqp_gym/ArmTrackResidual-v0": "pdqp_gym/ArmTrack-v0",
}
"""The base env under each residual id (what its agents were trained on)."""
DEFAULT_MASS_SCALE = (1.0, 3.0)
"""The residual ids train on a mass scale drawn uniformly from (1, 3) at each reset."""


def make_residual_env(base_id: str, **kwargs: Any) -> ResidualPDQP:
    """The base env ``base_id`` built with the non-wrapper ``kwargs`` (mass_scale default (1, 3)), wrapped."""
    from gymnasium.envs.registration import load_env_creator

    if base_id not in gym.registry:
        raise ValueError(f"base env {base_id!r} is not registered; valid: "
                         f"{', '.join(sorted(k for k in gym.registry if k.startswith('pdqp_gym/')))}"
                         )  # fmt: skip
    wrapper_kwargs = {k: kwargs.pop(k) for k in WRAPPER_KWARGS if k in kwargs}
    kwargs.setdefault("mass_scale", DEFAULT_MASS_SCALE)
    spec = gym.registry[base_id]
    creator = load_env_creator(spec.entry_point) if isinstance(spec.entry_point, str) else spec.entry_point
    base = creator(**{**spec.kwargs, **kwargs})
    try:
        return ResidualPDQP(base, **wrapper_kwargs)
    except Exception:
        base.close()
        raise


def cartpole_track_residual(**kwargs: Any) -> ResidualPDQP:
    """``pdqp_gym/CartPoleTrackResidual-v0``: ``CartPoleTrack-v0`` under :class:`ResidualPDQP`."""
    return make_residual_env(RESIDUAL_BASES["pdqp_gym/CartPoleTrackResidual-v0"], **kwargs)


def biped5_step_residual(**kwargs: Any) -> ResidualPDQP:
    """``pdqp_gym/Biped5StepResidual-v0``: ``Biped5Step-v1`` under :class:`ResidualPDQP`."""
    return make_residual_env(RESIDUAL_BASES["pdqp_gym/Biped5StepResidual-v0"], **kwargs)


def biped5_step_residual_v1(**kwargs: Any) -> ResidualPDQP:
    """``pdqp_gym/Biped5StepResidual-v1``: the honest one step ``Biped5Step-v2`` under :class:`ResidualPDQP`
    (contact that cannot pull, finite friction, the step's success conditions: the base env's, unchanged)."""
    return make_residual_env(RESIDUAL_BASES["pdqp_gym/Biped5StepResidual-v1"], **kwargs)


def biped5_walk_residual(**kwargs: Any) -> ResidualPDQP:
    """``pdqp_gym/Biped5WalkResidual-v0``: ``Biped5Walk-v0`` (floating base, PyBullet contact) under
    :class:`ResidualPDQP`; the model-free PD-QP and the observation run on the step clock."""
    return make_residual_env(RESIDUAL_BASES["pdqp_gym/Biped5WalkResidual-v0"], **kwargs)


ARM_RESIDUAL_DEFAULTS = {"mass_scale": 1.0, "payload_mass": (0.0, 3.0)}
"""The arm's residual id trains on the arm's own model error: a payload drawn from U(0, 3) kg at each reset,
the arm's inertia nominal (at mass scale 3 the arm cannot hold itself up: joint 2 would need 192 % of its
limit)."""


def arm_track_residual(**kwargs: Any) -> ResidualPDQP:
    """``pdqp_gym/ArmTrackResidual-v0``: ``ArmTrack-v0`` under :class:`ResidualPDQP`, payload U(0, 3) kg."""
    base = RESIDUAL_BASES["pdqp_gym/ArmTrackResidual-v0"]
    return make_residual_env(base, **{**ARM_RESIDUAL_DEFAULTS, **kwargs})


def cartpole_track_residual_vector(num_envs: int = 1, **kwargs: Any) -> Any:
    """The native vector env of ``pdqp_gym/CartPoleTrackResidual-v0`` (``ResidualPDQPVectorEnv``)."""
    from pdqp_gym.wrappers.residual_vector import make_residual_vector

    return make_residual_vector(RESIDUAL_BASES["pdqp_gym/CartPoleTrackResidual-v0"], num_envs, **kwargs)


def biped5_step_residual_vector(num_envs: int = 1, **kwargs: Any) -> Any:
    """The native vector env of ``pdqp_gym/Biped5StepResidual-v0`` (``ResidualPDQPVectorEnv``)."""
    from pdqp_gym.wrappers.residual_vector import make_residual_vector

    return make_residual_vector(RESIDUAL_BASES["pdqp_gym/Biped5StepResidual-v0"], num_envs, **kwargs)


def biped5_step_residual_v1_vector(num_envs: int = 1, **kwargs: Any) -> Any:
    """The native vector env of ``pdqp_gym/Biped5StepResidual-v1`` (``ResidualPDQPVectorEnv``)."""
    from pdqp_gym.wrappers.residual_vector import make_residual_vector

    return make_residual_vector(RESIDUAL_BASES["pdqp_gym/Biped5StepResidual-v1"], num_envs, **kwargs)


def biped5_walk_residual_vector(num_envs: int = 1, **kwargs: Any) -> Any:
    """The native vector env of ``pdqp_gym/Biped5WalkResidual-v0`` (``ResidualPDQPVectorEnv``)."""
    from pdqp_gym.wrappers.residual_vector import make_residual_vector

    return make_residual_vector(RESIDUAL_BASES["pdqp_gym/Biped5WalkResidual-v0"], num_envs, **kwargs)


def arm_track_residual_vector(num_envs: int = 1, **kwargs: Any) -> Any:
    """The native vector env of ``pdqp_gym/ArmTrackResidual-v0`` (``ResidualPDQPVectorEnv``)."""
    from pdqp_gym.wrappers.residual_vector import make_residual_vector

    base = RESIDUAL_BASES["pdqp_gym/ArmTrackResidual-v0"]
    return make_residual_vector(base, num_envs, **{**ARM_RESIDUAL_DEFAULTS, **kwargs})

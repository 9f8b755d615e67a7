"""Gymnasium registration of the pdqp_gym environments (runs on ``import pdqp_gym``)."""

from __future__ import annotations

from functools import partial

import gymnasium as gym

from pdqp_gym.envs.vector import make_vector

ENV_IDS = {
    "pdqp_gym/CartPole-v0": "pdqp_gym.envs.cartpole_v0:CartPoleEnv",
    "pdqp_gym/CartPoleTrack-v0": "pdqp_gym.envs.cartpole_v0:CartPoleTrackEnv",
    "pdqp_gym/Biped5Step-v0": "pdqp_gym.envs.biped5_step_v0:Biped5StepEnv",
    "pdqp_gym/Biped5Step-v1": "pdqp_gym.envs.biped5_step_v1:Biped5StepV1Env",
    "pdqp_gym/Biped5Step-v2": "pdqp_gym.envs.biped5_step_v2:Biped5StepV2Env",
    "pdqp_gym/Biped5Walk-v0": "pdqp_gym.envs.biped5_walk_v0:Biped5WalkEnv",
    "pdqp_gym/ArmTrack-v0": "pdqp_gym.envs.arm_track_v0:ArmTrackEnv",
}
"""The base envs: actions are torques in physical units."""

RESIDUAL_ENV_IDS = {
    "pdqp_gym/CartPoleTrackResidual-v0": "pdqp_gym.wrappers.registration:cartpole_track_residual",
    "pdqp_gym/Biped5StepResidual-v0": "pdqp_gym.wrappers.registration:biped5_step_residual",
    "pdqp_gym/Biped5StepResidual-v1": "pdqp_gym.wrappers.registration:biped5_step_residual_v1",
    "pdqp_gym/Biped5WalkResidual-v0": "pdqp_gym.wrappers.registration:biped5_walk_residual",
    "pdqp_gym/ArmTrackResidual-v0": "pdqp_gym.wrappers.registration:arm_track_residual",
}
"""The residual RL views (``pdqp_gym.wrappers.ResidualPDQP``): normalised actions at 50 Hz on the PD-QP."""

RESIDUAL_VECTOR_ENTRY_POINTS = {
    "pdqp_gym/CartPoleTrackResidual-v0": "pdqp_gym.wrappers.registration:cartpole_track_residual_vector",
    "pdqp_gym/Biped5StepResidual-v0": "pdqp_gym.wrappers.registration:biped5_step_residual_vector",
    "pdqp_gym/Biped5StepResidual-v1": "pdqp_gym.wrappers.registration:biped5_step_residual_v1_vector",
    "pdqp_gym/Biped5WalkResidual-v0": "pdqp_gym.wrappers.registration:biped5_walk_residual_vector",
    "pdqp_gym/ArmTrackResidual-v0": "pdqp_gym.wrappers.registration:arm_track_residual_vector",
}
"""Their native vector envs (``pdqp_gym.wrappers.ResidualPDQPVectorEnv``: the PD-QP batched)."""


def register_envs() -> None:
    """Register every env id once (idempotent, also the ``gymnasium.envs`` entry point), each with its
    native vector env (``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``,
    :mod:`pdqp_gym.envs.vector`)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, vector_entry_point=partial(make_vector, env_id))
    for env_id, entry_point in RESIDUAL_ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id, entry_point=entry_point, vector_entry_point=RESIDUAL_VECTOR_ENTRY_POINTS[env_id]
            )

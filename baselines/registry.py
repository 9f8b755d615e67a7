"""``make(name, env)``: a controller with its documented defaults for an env (``defaults.py``)."""

from __future__ import annotations

from typing import Any

from pdqp_gym.baselines.base import Controller
from pdqp_gym.baselines.defaults import DEFAULTS

from pdqp_gym import models

# name -> robot -> "module:Class"; imported lazily so that one controller's import cost or
# failure never touches another's.
CONTROLLERS: dict[str, dict[str, str]] = {
    "pd": {"cartpole": "pdqp_gym.baselines.pd:PD"},
    "pd_gravity": {"cartpole": "pdqp_gym.baselines.pd_gravity:PDGravity"},
    "io_linearization": {"cartpole": "pdqp_gym.baselines.io_linearization:IOLinearization"},
    "io_qp": {"cartpole": "pdqp_gym.baselines.io_qp:IOQP", "biped5": "pdqp_gym.baselines.io_qp:IOQP"},
    "robust_io_qp": {
        "cartpole": "pdqp_gym.baselines.robust_io_qp:RobustIOQP",
        "biped5": "pdqp_gym.baselines.robust_io_qp:RobustIOQP",
    },
    "mb_pdqp": {
        "cartpole": "pdqp_gym.baselines.mb_pdqp:ModelBasedPDQP",
        "biped5": "pdqp_gym.baselines.mb_pdqp_underactuated:UnderactuatedModelBasedPDQP",
    },
    "mf_pdqp": {
        "cartpole": "pdqp_gym.baselines.mf_pdqp:ModelFreePDQP",
        "biped5": "pdqp_gym.baselines.mf_pdqp_underactuated:UnderactuatedModelFreePDQP",
    },
}


def available(robot: str | None = None) -> list[str]:
    """Controller names, all or those implemented for ``robot``."""
    return sorted(name for name, robots in CONTROLLERS.items() if robot is None or robot in robots)


def _load(path: str) -> type[Controller]:
    import importlib

    module, cls = path.split(":")
    return getattr(importlib.import_module(module), cls)


def make(name: str, env: Any, **overrides: Any) -> Controller:
    """The controller ``name`` for ``env`` (a pdqp_gym env, wrapped or not), with its defaults.

    The controller gets the env's *nominal* model (mass scale 1, whatever the env simulates),
    its reference and its torque limits; ``overrides`` replace any default parameter. The defaults
    are ``DEFAULTS[env.controller_defaults]`` when the env names a set (the biped envs on the walking
    gait), else ``DEFAULTS[robot]``.
    """
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(available())}")
    base = getattr(env, "unwrapped", env)
    robot = getattr(base, "robot", None)
    if robot not in DEFAULTS or robot not in CONTROLLERS[name]:
        raise ValueError(
            f"controller {name!r} is not available for robot {robot!r}; for it: {', '.join(available(robot))}"
        )
    params = {**DEFAULTS[getattr(base, "controller_defaults", robot)].get(name, {}), **overrides}
    cls = _load(CONTROLLERS[name][robot])
    model = models.load(robot)
    reference = base.gait if robot == "biped5" else base.reference
    return cls(model, reference, u_max=base.u_max, **params)

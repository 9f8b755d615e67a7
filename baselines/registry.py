"""The one registry of controllers: by name and robot, with their documented defaults.

``make(name, env)`` builds the registered controller for the env's robot from the env's
*nominal* model (``pdqp_gym.models.load(robot)``, mass scale 1 whatever the env simulates), its
``reference`` and its torque limits, with the documented defaults (``defaults.py``) and any
overrides. The defaults are the robot's, or those fixed for the env's reference when it is a named
one with its own set (``reference.name``: the biped's walking gait; :meth:`Entry.defaults_for`), so
nothing here asks which env or task it is. Entries are imported lazily, so that one controller's
import cost or failure never touches another's.

Two kinds of entries:

- ``"controller"``: ``target`` is a :class:`~pdqp_gym.baselines.base.Controller` class, built as
  ``cls(model, env.unwrapped.reference, u_max=env.unwrapped.u_max, **defaults, **overrides)``;
- ``"agent"``: ``target`` is a loader ``load(name, env)`` (the shipped learned agents, which
  ``pdqp_gym.agents`` registers without importing torch); gain overrides do not apply.

Other packages add entries through the entry-point group ``pdqp_gym.controllers``: each entry
point is a function ``register_all(register)``, called once, the first time the registry is read.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pdqp_gym import models
from pdqp_gym.baselines.defaults import DEFAULTS, REFERENCE_DEFAULTS
from pdqp_gym.baselines.gains import GuaranteeWarning

KINDS = ("controller", "agent")
PLUGIN_GROUP = "pdqp_gym.controllers"
"""Entry-point group of registration functions ``register_all(register)``."""


@dataclass(frozen=True)
class Entry:
    """One registered controller.

    Attributes:
        name: the name ``make`` and ``pdqp-eval`` use.
        robot: the robot it is built for (an env's ``robot``).
        target: ``"module:attribute"`` or the object itself (module docstring).
        defaults: documented default parameters (``"controller"`` entries).
        kind: ``"controller"`` or ``"agent"``.
        by_reference: documented defaults fixed for a named reference, ``{reference name: parameters}``,
            that replace ``defaults`` when the env's ``reference.name`` is one of them (the biped's
            walking gait, ``pdqp_gym.baselines.defaults.REFERENCE_DEFAULTS``).
    """

    name: str
    robot: str
    target: str | Callable[..., Any]
    defaults: Mapping[str, Any] = field(default_factory=dict)
    kind: str = "controller"
    by_reference: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def defaults_for(self, reference: Any) -> Mapping[str, Any]:
        """The documented defaults for what the controller tracks: ``by_reference[reference.name]``
        if the reference has a name listed there, else ``defaults``."""
        name = getattr(reference, "name", None)
        return self.by_reference.get(name, self.defaults) if name else self.defaults

    def load(self) -> Callable[..., Any]:
        """The class or loader named by ``target``."""
        if not isinstance(self.target, str):
            return self.target
        module, _, attr = self.target.partition(":")
        return getattr(importlib.import_module(module), attr)


_ENTRIES: dict[str, dict[str, Entry]] = {}
_plugins_loaded = False


def register(
    name: str,
    robot: str,
    target: str | Callable[..., Any],
    defaults: Mapping[str, Any] | None = None,
    *,
    kind: str = "controller",
    by_reference: Mapping[str, Mapping[str, Any]] | None = None,
) -> Entry:
    """Register ``target`` as controller ``name`` for ``robot`` (replacing one of that name and robot).

    ``by_reference``: defaults for named references (:attr:`Entry.by_reference`).
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if not (isinstance(name, str) and name and ":" not in name):
        raise ValueError(f"a controller name is a non-empty string without ':', got {name!r}")
    by_reference = {str(k): dict(v) for k, v in (by_reference or {}).items()}
    entry = Entry(name, robot, target, dict(defaults or {}), kind, by_reference)
    _ENTRIES.setdefault(name, {})[robot] = entry
    return entry


def unregister(name: str, robot: str | None = None) -> None:
    """Remove the entry ``name`` for ``robot`` (every robot when None)."""
    robots = _ENTRIES.get(name, {})
    for r in list(robots) if robot is None else [robot]:
        robots.pop(r, None)
    if not robots:
        _ENTRIES.pop(name, None)


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    from importlib.metadata import entry_points

    for point in entry_points(group=PLUGIN_GROUP):
        point.load()(register)


def entries(robot: str | None = None, kind: str | None = None) -> list[Entry]:
    """Every entry (for ``robot``, of ``kind``), sorted by name."""
    _load_plugins()
    return [
        entry
        for name in sorted(_ENTRIES)
        for r, entry in sorted(_ENTRIES[name].items())
        if (robot is None or r == robot) and (kind is None or entry.kind == kind)
    ]


def available(robot: str | None = None, kind: str | None = "controller") -> list[str]:
    """Names registered (for ``robot``) of ``kind`` (None: every kind); the paper's controllers by default."""
    return sorted({entry.name for entry in entries(robot, kind)})


def lookup(name: str, robot: str | None) -> Entry:
    """The entry ``name`` for ``robot``; ``ValueError`` that lists the valid names otherwise."""
    _load_plugins()
    robots = _ENTRIES.get(name)
    if robots is None:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(available(kind=None))}")
    if robot not in robots:
        raise ValueError(f"controller {name!r} is not available for robot {robot!r}; "
                         f"for it: {', '.join(available(robot, None)) or 'none'}")  # fmt: skip
    return robots[robot]


def make(name: str, env: Any, **overrides: Any) -> Any:
    """The controller ``name`` for ``env`` (a pdqp_gym env, wrapped or not), with its defaults.

    The controller gets the env's *nominal* model (mass scale 1, whatever the env simulates),
    ``env.unwrapped.reference`` and the env's torque limits; ``overrides`` replace any default
    parameter. The defaults are the entry's for that reference (:meth:`Entry.defaults_for`).

    The documented defaults never raise a :class:`~pdqp_gym.baselines.gains.GuaranteeWarning`
    (``defaults.py`` documents which guarantees they meet); overriding a parameter the guarantee
    depends on (the class's ``guarantee_parameters``) is the user's choice, and warns when it leaves it.
    """
    base = getattr(env, "unwrapped", env)
    entry = lookup(name, getattr(base, "robot", None))
    if entry.kind == "agent":
        if overrides:
            raise ValueError(f"{name!r} is a learned agent: parameter overrides do not apply")
        return entry.load()(name, env)
    defaults = entry.defaults_for(base.reference)
    params = {"u_max": base.u_max, **defaults, **overrides}
    cls = entry.load()
    chosen = [k for k in getattr(cls, "guarantee_parameters", ()) if k in overrides]
    if any(not _same_gain(overrides[k], defaults.get(k)) for k in chosen):
        return cls(models.load(entry.robot), base.reference, **params)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GuaranteeWarning)  # the documented defaults
        return cls(models.load(entry.robot), base.reference, **params)


def _same_gain(value: Any, default: Any) -> bool:
    """Whether a gain given as an override is the documented one (a scalar, its diagonal, or the
    diagonal matrix: a shipped agent's file saves ``Kp`` as a matrix)."""
    if default is None:
        return False
    try:
        a, b = (np.asarray(v, dtype=float) for v in (value, default))
        a, b = (np.diag(v) if v.ndim == 2 else v for v in (a, b))
        return bool(np.array_equal(*np.broadcast_arrays(a, b)))
    except (TypeError, ValueError):
        return False


# ---------------------------------------------------------------------- the paper's controllers
_CLASSES = {
    "pd": {"cartpole": "pdqp_gym.baselines.pd:PD", "panda": "pdqp_gym.baselines.pd:PD"},
    "pd_gravity": {
        "cartpole": "pdqp_gym.baselines.pd_gravity:PDGravity",
        "panda": "pdqp_gym.baselines.pd_gravity:PDGravity",
    },
    "io_linearization": {
        "cartpole": "pdqp_gym.baselines.io_linearization:IOLinearization",
        "panda": "pdqp_gym.baselines.io_linearization:IOLinearization",
        "biped5": "pdqp_gym.baselines.io_linearization:IOLinearization",
    },
    "io_qp": {
        "cartpole": "pdqp_gym.baselines.io_qp:IOQP",
        "biped5": "pdqp_gym.baselines.io_qp:IOQP",
        "panda": "pdqp_gym.baselines.io_qp:IOQP",
    },
    "robust_io_qp": {
        "cartpole": "pdqp_gym.baselines.robust_io_qp:RobustIOQP",
        "biped5": "pdqp_gym.baselines.robust_io_qp:RobustIOQP",
        "panda": "pdqp_gym.baselines.robust_io_qp:RobustIOQP",
    },
    "mb_pdqp": {
        "cartpole": "pdqp_gym.baselines.mb_pdqp:ModelBasedPDQP",
        "biped5": "pdqp_gym.baselines.mb_pdqp_underactuated:UnderactuatedModelBasedPDQP",
        "panda": "pdqp_gym.baselines.mb_pdqp:ModelBasedPDQP",
    },
    "mf_pdqp": {
        "cartpole": "pdqp_gym.baselines.mf_pdqp:ModelFreePDQP",
        "biped5": "pdqp_gym.baselines.mf_pdqp:ModelFreePDQP",
        "panda": "pdqp_gym.baselines.mf_pdqp:ModelFreePDQP",
    },
}
for _name, _robots in _CLASSES.items():
    for _robot, _target in _robots.items():
        named = {ref: sets[_name] for ref, sets in REFERENCE_DEFAULTS.get(_robot, {}).items()}
        register(_name, _robot, _target, DEFAULTS[_robot][_name], by_reference=named)

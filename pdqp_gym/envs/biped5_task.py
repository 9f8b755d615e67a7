"""Arguments shared by the biped envs on the walking gait (``Biped5Step-v2``, ``Biped5Walk-v0``)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from pdqp_gym.references import Biped5Gait, walking_gait


def task_gait(gait: Any) -> Biped5Gait:
    """The gait a biped task tracks: ``walking_gait()`` by default; a gait without a phase domain gets
    [0, T], so that its CWFs never extrapolate. ``ValueError`` for anything but a ``Biped5Gait``."""
    gait = walking_gait() if gait is None else gait
    if not isinstance(gait, Biped5Gait):
        raise ValueError(f"gait must be a pdqp_gym.references.Biped5Gait, got {type(gait).__name__}")
    if gait.phase_range is None:
        gait = dataclasses.replace(gait, phase_range=[0.0, gait.duration])
    return gait


def controller_defaults(gait: Biped5Gait) -> str:
    """Key of the controllers' documented defaults (``pdqp_gym.baselines.defaults.DEFAULTS``) for a gait:
    they were fixed for the walking gait and for the one-step gait; any other gait gets the latter's."""
    walk = walking_gait()
    same = np.array_equal(gait.alpha, walk.alpha) and np.array_equal(gait.q0, walk.q0)
    return "biped5_walk" if same else "biped5"


def check_friction(friction: Any) -> float:
    """μ as a float; ``ValueError`` unless it is a finite number > 0."""
    if isinstance(friction, bool) or not isinstance(friction, (int, float)):
        raise ValueError(f"friction must be a finite number > 0, got {friction!r}")
    if not (math.isfinite(friction) and friction > 0):
        raise ValueError(f"friction must be a finite number > 0, got {friction!r}")
    return float(friction)


def check_init_noise(init_noise: Any) -> float:
    """The half-width of the initial-state noise as a float; ``ValueError`` unless finite and ≥ 0."""
    value = float(init_noise)
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"init_noise must be >= 0, got {init_noise!r}")
    return value

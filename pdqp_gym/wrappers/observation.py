"""The residual agent's observation, computed from (t, q, q̇) and its previous action only.

One function serves training and evaluation: :class:`ResidualPDQP` calls it on the state the
env reports every agent step, and the controller that ``pdqp_gym.agents.make_controller``
builds calls the same object on the state the evaluation loop passes to ``ctrl(t, q, qd)``.
So the policy sees bit-for-bit the same input in both, and training and evaluation metrics
cannot disagree through the observation (SPEC §5).

The observation of a robot whose PD-QP tracks a joint reference q_d(t) on coordinates
``idx`` (the cart-pole: both joints; the model-free biped QP (36): the actuated joints),
every entry divided by the scale in brackets and clipped to ±``OBS_CLIP``:

| entries                      | what                                             | scale (cart-pole)   |
|------------------------------|--------------------------------------------------|---------------------|
| q (n)                        | configuration [m, rad]                           | 1                   |
| q̇ (n)                        | velocity [m/s, rad/s]                            | 2                   |
| e = q[idx] − q_d(t) (k)      | tracking error of the PD-QP (9)                  | 0.2                 |
| ė (k)                        | its rate (10)                                    | 1                   |
| q̈_d(t) (k)                   | reference acceleration (the feedforward cue)     | 3                   |
| per preview Δ: q_d(t+Δ) − q_d(t), q̇_d(t+Δ), q̈_d(t+Δ) (3k) | the reference ahead    | 0.5, 2, 3           |
| t / horizon (1)              | phase of the episode, 0 → 1                      | 1                   |
| previous action (m)          | the agent's last normalised action, in [-1, 1]   | 1                   |

**On the step clock** (a walking biped: the model-free PD-QP's ``clock``, a
:class:`pdqp_gym.references.step_clock.StepClock`), the reference is evaluated at t_step, the time since
the current step began, as the PD-QP evaluates it, and two entries come before the phase:
``step_phase`` = t_step / T (T the gait's step duration) and ``stance`` = +1 while the stance leg is
the one that stood at the reset (an even number of steps on the clock), −1 for the other leg. The
clock is the controller's own state: the observation calls it on the state it observes, which is the
state of the controller's next call, so both see the same t_step (``StepClock`` is idempotent at a
repeated (t, q)).

Default previews: Δ = (0.02, 0.1) s, one agent period at 50 Hz and five. The scales and any
task-specific entries (the biped adds its output error y, ẏ of (39)) are facts of the env class:
``residual_scales``, ``residual_feature_names`` and ``residual_features`` (:func:`observation_for`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from pdqp_gym.envs.base import ObservationScales

OBS_CLIP = 10.0
"""Every normalised entry is clipped to ±OBS_CLIP, which makes the observation space finite."""


@dataclass
class ResidualObservation:
    """Observation builder: ``obs = builder(t, q, qd, prev_action)`` (float32, shape ``space.shape``).

    Args:
        reference: the PD-QP's desired trajectory q_d(t) (a ``pdqp_gym.references.JointReference``).
        n: number of configuration coordinates.
        m: length of the previous action (the env's inputs; m + 1 in the ``"clf"`` mode).
        horizon: episode length [s] for the phase entry t / horizon.
        indices: coordinates of q that ``reference`` tracks (default all).
        previews: look-ahead times Δ [s] of the reference preview.
        scales: the divisors (module table).
        extra: optional ``(names, fn)``, ``fn(t, q, qd) -> sequence of floats`` already scaled,
            appended before the phase entry (the biped's outputs).
        clock: optional step clock (``clock(t, q) -> t_step`` [s] with a ``steps`` count): the
            reference is evaluated at t_step and ``step_phase``, ``stance`` are appended (module
            docstring).
        step_duration: T [s] of ``step_phase`` = t_step / T (needed with ``clock``).
    """

    reference: Any
    n: int
    m: int
    horizon: float
    indices: Sequence[int] | None = None
    previews: Sequence[float] = (0.02, 0.1)
    scales: ObservationScales = field(default_factory=ObservationScales)
    extra: tuple[list[str], Callable[[float, list[float], list[float]], Sequence[float]]] | None = None
    clock: Any = None
    step_duration: float | None = None

    def __post_init__(self) -> None:
        self.indices = list(range(self.n)) if self.indices is None else [int(i) for i in self.indices]
        self.k = len(self.indices)
        if getattr(self.reference, "n", self.k) != self.k:
            raise ValueError(f"reference has {self.reference.n} coordinates, indices select {self.k}")
        self.previews = [float(d) for d in self.previews]
        if any(not (math.isfinite(d) and d > 0) for d in self.previews):
            raise ValueError(f"previews must be > 0 [s], got {self.previews}")
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise ValueError(f"horizon must be > 0 [s], got {self.horizon!r}")
        if self.clock is not None:
            T = self.step_duration
            if T is None or not (math.isfinite(T) and T > 0):
                raise ValueError(f"a step clock needs step_duration > 0 [s], got {T!r}")
            self.step_duration = float(T)
        self._names = self._make_names()
        self.space = spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(len(self._names),), dtype=np.float32)

    @property
    def names(self) -> list[str]:
        """One name per entry, in order (for docs and tests)."""
        return list(self._names)

    def _make_names(self) -> list[str]:
        names = [f"q{i}" for i in range(self.n)] + [f"qd{i}" for i in range(self.n)]
        names += [f"e{i}" for i in self.indices] + [f"ed{i}" for i in self.indices]
        names += [f"qdd_d{i}" for i in self.indices]
        for d in self.previews:
            names += [f"dq_d{i}@{d:g}" for i in self.indices] + [f"qd_d{i}@{d:g}" for i in self.indices]
            names += [f"qdd_d{i}@{d:g}" for i in self.indices]
        if self.extra is not None:
            names += list(self.extra[0])
        if self.clock is not None:
            names += ["step_phase", "stance"]
        names += ["phase"] + [f"prev_action{j}" for j in range(self.m)]
        return names

    def __call__(self, t: float, q: Any, qd: Any, prev_action: Any) -> np.ndarray:
        """The observation at time t [s] of the state (q, q̇) after the action ``prev_action``."""
        q = [float(v) for v in q]
        qd = [float(v) for v in qd]
        s = self.scales
        clock = self.clock
        t_ref = t if clock is None else clock(t, q)
        q_d, v_d, a_d = self.reference.evaluate(t_ref)
        idx = self.indices
        out = [v / s.q for v in q] + [v / s.qd for v in qd]
        out += [(q[i] - r) / s.error for i, r in zip(idx, q_d)]
        out += [(qd[i] - r) / s.error_rate for i, r in zip(idx, v_d)]
        out += [a / s.ref_acc for a in a_d]
        for d in self.previews:
            p_ahead, v_ahead, a_ahead = self.reference.evaluate(t_ref + d)
            out += [(pa - p) / s.ref_pos for pa, p in zip(p_ahead, q_d)]
            out += [v / s.ref_vel for v in v_ahead] + [a / s.ref_acc for a in a_ahead]
        if self.extra is not None:
            out += [float(v) for v in self.extra[1](t, q, qd)]
        if clock is not None:
            out += [t_ref / self.step_duration, 1.0 if clock.steps % 2 == 0 else -1.0]
        out.append(t / self.horizon)
        out += [float(v) for v in prev_action]
        if len(out) != len(self._names):
            raise ValueError(
                f"previous action must have {self.m} entries, got {len(out) - len(self._names) + self.m}"
            )
        # Clipped to ± OBS_CLIP, NaN as 0, then float32: np.clip, np.nan_to_num and astype in plain Python
        # (a third of the cost for these 25 entries).
        hi, lo = OBS_CLIP, -OBS_CLIP
        return np.array([0.0 if v != v else (hi if v > hi else (lo if v < lo else v)) for v in out],
                        dtype=np.float32)  # fmt: skip

    def config(self) -> dict[str, Any]:
        """What defines this observation (saved with a trained agent and checked at load)."""
        out = {
            "indices": self.indices,
            "previews": self.previews,
            "scales": self.scales.as_dict(),
            "horizon": self.horizon,
            "names": self.names,
        }
        if self.clock is not None:
            out["step_duration"] = self.step_duration
        return out


def tracked_reference(controller: Any, base: Any) -> tuple[Any, list[int] | None]:
    """The joint reference the controller tracks and the coordinates it tracks (None: all).

    The joint-space PD laws track ``controller.joint_reference`` on ``controller.indices`` (every
    joint, or the actuated ones of (35)); other controllers their ``reference``.
    """
    reference = getattr(controller, "joint_reference", None) or controller.reference
    n = getattr(reference, "n", None)
    if n == base.n:
        return reference, None
    if n == base.m:
        return reference, list(base.model.actuated)
    raise ValueError(
        f"the controller's reference has {n} coordinates; the robot has {base.n} joints, {base.m} inputs"
    )


def observation_for(
    env: Any, controller: Any, previews: Any = (0.02, 0.1), action_dim: int | None = None
) -> ResidualObservation:
    """The documented observation for a pdqp_gym env: its class's scales and features, the
    controller's reference; ``action_dim`` previous-action entries (default: the env's m inputs)."""
    base = env.unwrapped
    reference, indices = tracked_reference(controller, base)
    names = tuple(base.residual_feature_names)
    m = base.m if action_dim is None else int(action_dim)
    clock = getattr(controller, "clock", None)
    T = float(controller.reference.duration) if clock is not None else None
    return ResidualObservation(
        reference=reference, n=base.n, m=m, horizon=base.horizon, indices=indices, previews=previews,
        scales=base.residual_scales, extra=(list(names), base.residual_features) if names else None,
        clock=clock, step_duration=T,
    )  # fmt: skip

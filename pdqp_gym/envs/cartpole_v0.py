"""``pdqp_gym/CartPole-v0`` and ``pdqp_gym/CartPoleTrack-v0``: the paper's fully actuated cart-pole."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from pdqp_gym.envs.base import POSITION_BOUND, VELOCITY_BOUND, ObservationScales, PyBulletRobotEnv
from pdqp_gym.references import DEFAULT_TRACK_REFERENCE, Constant, JointReference

TRACKING_SCALE = 0.5
"""σ of the env's own tracking reward exp(−|e|²/σ²) [m, rad]."""
CTRL_WEIGHT = 0.01
"""Weight of the normalised torque cost Σ (u_i / u_max,i)²."""
REGULATION_TOLERANCE = 0.05
"""Largest final configuration error |(x, θ)| [m, rad] of a regulated ``CartPole-v0`` episode: a tenth of
the starting pole-angle range, half the 0.1 rad at which a resting pole has plainly not been regulated, and
five times the slowest end the documented controllers reach (9.6e-3 after 10 s from (2 m, 0.8 rad) at
mass scale 3, docs/results.md)."""


class _CartPoleTask(PyBulletRobotEnv):
    robot = "cartpole"
    camera = {"distance": 3.2, "yaw": 0.0, "pitch": -5.0, "target": (0.0, 0.0, 0.45)}
    ground_height = -0.08  # the cart runs on a rail just above the (visual) ground
    success_reasons = ("time_limit",)  # the task is to hold on until the horizon
    disturbance_link = "pole"
    error_scale = 0.2  # [m, rad]: a few times the PD-QP's typical error
    residual_scales = ObservationScales(q=1.0, qd=2.0, error=0.2, error_rate=1.0, ref_acc=3.0, ref_pos=0.5,
                                        ref_vel=2.0)  # fmt: skip

    def __init__(
        self,
        *,
        reference: JointReference,
        x_limit: float = 10.0,
        theta_limit: float = math.pi / 2,
        velocity_limit: float = 50.0,
        **kwargs: Any,
    ) -> None:
        super().__init__(**kwargs)
        if not isinstance(reference, JointReference) or reference.n != 2:
            raise ValueError(f"reference must be a JointReference for 2 joints, got {reference!r}")
        for name, value in (
            ("x_limit", x_limit),
            ("theta_limit", theta_limit),
            ("velocity_limit", velocity_limit),
        ):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value!r}")
        self.reference = reference
        self.x_limit = float(x_limit)
        self.theta_limit = float(theta_limit)
        self.velocity_limit = float(velocity_limit)
        self._regulate = reference.is_constant and not any(reference.evaluate(0.0)[0])
        self._inv_sigma2 = 1.0 / (TRACKING_SCALE * TRACKING_SCALE)
        self._ctrl_w = [CTRL_WEIGHT / (lim * lim) for lim in self._u_max]
        bound = [POSITION_BOUND] * 2 + [VELOCITY_BOUND] * 2
        if not reference.is_constant:
            bound = bound + bound  # the reference and its rate, bounded like the state
        high = np.array(bound)
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)

    def _camera_target(self):
        return (self._q[0], 0.0, 0.45)

    def lockstep_terms(self) -> tuple[JointReference, np.ndarray] | None:
        """``(reference, bounds)`` for a vector env that steps N of these robots with raw PyBullet calls
        (``pdqp_gym.wrappers.ResidualPDQPVectorEnv``): the error is e = q − q_d(t) with q_d of
        ``reference`` at t = steps · control_dt, and a physics step ends the episode where any
        |(x, θ, ẋ, θ̇)| exceeds ``bounds`` (4,) or is NaN: :meth:`_evaluate`'s "nan", "fell" and
        "diverged". None where :meth:`step` does more than that (a model error, a pushing force, the GUI)."""
        if self._error_steps or self._external is not None or self.render_mode == "human":
            return None
        v = self.velocity_limit
        return self.reference, np.array((self.x_limit, self.theta_limit, v, v))

    def _evaluate(self, u: list[float], hits: np.ndarray):
        x, th = self._q
        xd, thd = self._qd
        t = self._steps * self.control_dt
        if self._regulate:
            obs = np.array((x, th, xd, thd))
            e = [x, th, xd, thd]  # error, error rate: q_d = 0
        else:
            (x_d, th_d), (xd_d, thd_d), _ = self.reference.evaluate(t)
            obs = np.array((x, th, xd, thd, x_d, th_d, xd_d, thd_d))
            e = [x - x_d, th - th_d, xd - xd_d, thd - thd_d]
        reward_tracking = math.exp(-(e[0] * e[0] + e[1] * e[1]) * self._inv_sigma2)
        w = self._ctrl_w
        reward_ctrl = -(u[0] * u[0] * w[0] + u[1] * u[1] * w[1])
        reason = None
        if not math.isfinite(x + th + xd + thd):
            reason = "nan"
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
            reward_tracking = 0.0
        elif abs(th) > self.theta_limit:
            reason = "fell"
        elif abs(x) > self.x_limit or abs(xd) > self.velocity_limit or abs(thd) > self.velocity_limit:
            reason = "diverged"
        # The info of PyBulletRobotEnv._base_info, written out here: this is the hot path.
        buf = np.array((x, th, xd, thd, u[0], u[1], *e))
        info = {
            "t": t,
            "q": buf[0:2],
            "qd": buf[2:4],
            "torque": buf[4:6],
            "limit_hit": hits,
            "mass_scale": self.mass_scale,
            "termination_reason": reason,
            "error": buf[6:8],
            "error_rate": buf[8:10],
            "reward_tracking": reward_tracking,
            "reward_ctrl": reward_ctrl,
        }
        return obs, reward_tracking + reward_ctrl, reason is not None, reason, info


class CartPoleEnv(_CartPoleTask):
    """Regulate the fully actuated cart-pole to the origin: the paper's Fig. 2 task (Sec. VI-C-1).

    Cart 5 kg on a rail, pole a 1 kg point mass at 1 m, θ = 0 upright, positive tipping the pole
    towards +x. Both joints are actuated, so B = I₂ and the task is (x, θ, ẋ, θ̇) → 0.

    ## Action space
    ``Box(-[100, 100], [100, 100], float64)``: joint efforts u = (F, τ), held for ``frame_skip``
    physics steps. Values beyond the limits are clipped (``info["limit_hit"]`` flags them); a NaN,
    inf or wrongly shaped action raises ``ValueError`` before the simulation is touched.

    | idx | action         | unit | limit |
    |-----|----------------|------|-------|
    | 0   | cart force F   | N    | 100   |
    | 1   | pole torque τ  | N·m  | 100   |

    ## Observation space
    ``Box(-high, high, (4,), float64)`` with high = (1e3, 1e3, 1e4, 1e4), the simulation's joint
    position and speed limits (never reached: the episode terminates long before):

    | idx | observation | unit  |
    |-----|-------------|-------|
    | 0   | x           | m     |
    | 1   | θ           | rad   |
    | 2   | ẋ           | m/s   |
    | 3   | θ̇           | rad/s |

    ## Reward
    ``reward = reward_tracking + reward_ctrl``, both in ``info``:
    ``reward_tracking = exp(−|e|² / 0.5²)`` with e = q − q_d (in (0, 1]; positive, so ending the
    episode early never pays) and ``reward_ctrl = −0.01 Σ (u_i / u_max,i)²``.

    ## Starting state
    x, θ, ẋ, θ̇ uniform in ± ``initial_state_range`` (default (1.0 m, 0.5 rad, 0.5 m/s, 0.5 rad/s)),
    drawn from the env's seeded generator; ``reset(options={"initial_state": [x, θ, ẋ, θ̇]})``
    starts from an exact state.

    ## Episode end
    Terminated when |θ| > ``theta_limit`` ("fell"), |x| > ``x_limit`` or a speed exceeds
    ``velocity_limit`` ("diverged"), or the state is not finite ("nan"); truncated after
    ``horizon`` seconds ("time_limit"). ``info["termination_reason"]`` says which (None before).

    ## Success
    The task is regulation to the origin, so :meth:`is_success` needs both: the episode reached the
    horizon (``"time_limit"``), and its final configuration error is small,
    |(x, θ)| ≤ ``regulation_tolerance`` (default 0.05 m or rad, :data:`REGULATION_TOLERANCE`). A pole
    that comes to rest off upright until the horizon (IO-QP at mass scale 3 with ε = 0.12 rests at
    θ ≈ 0.44 rad, docs/results.md) is not a success. Dynamics, reward and terminations do not depend
    on it.

    ## Info
    ``t`` [s] (time of the returned state), ``q``, ``qd`` (so that ``u = ctrl(info["t"],
    info["q"], info["qd"])`` closes the loop), ``error`` = q − q_d, ``error_rate`` = q̇ − q̇_d,
    ``torque`` (applied, after clipping), ``limit_hit`` (per joint), ``mass_scale`` (true),
    ``reward_tracking``, ``reward_ctrl``, ``termination_reason``; the safety cost ``cost`` and its terms
    (``pdqp_gym.envs.cost``); at reset ``model_error``: the drawn true parameters (None without one).

    ## Arguments
    - ``mass_scale``: multiplier of every link's mass and inertia in the simulation (the
      controllers' nominal model never changes), a float or a ``(low, high)`` range sampled at
      each reset, within [1e-3, 1e3] (``pdqp_gym.models.MASS_SCALE_RANGE``). Default 1.0. The
      paper's "200 % increase" is 3.0.
    - ``model_error``: a ``pdqp_gym.model_error.ModelError`` (or a dict of its keys): per-link mass,
      inertia and centre-of-mass errors, joint friction, motor strength, latency; simulation only.
    - ``joint_range``: safe (low, high) per joint for ``info["cost_joint_range"]`` (default: none).
    - ``frame_skip``: physics steps per env step (default 1: control at 1 kHz).
    - ``time_step``: physics step [s] (default 1e-3).
    - ``horizon``: episode length [s] (default 10).
    - ``initial_state_range``: half-widths of the uniform initial state, see above.
    - ``x_limit`` [m] (default 10), ``theta_limit`` [rad] (default π/2), ``velocity_limit``
      (default 50 m/s or rad/s).
    - ``render_mode``: ``"rgb_array"`` (PyBullet TinyRenderer, headless) or ``"human"`` (GUI).

    ## Version History
    - v0: initial release.
    """

    regulation_tolerance: ClassVar[float] = REGULATION_TOLERANCE
    """Largest final configuration error |(x, θ)| [m, rad] of a success (:meth:`is_success`)."""

    def __init__(self, *, initial_state_range: Sequence[float] = (1.0, 0.5, 0.5, 0.5), **kwargs: Any) -> None:
        super().__init__(reference=Constant([0.0, 0.0]), **kwargs)
        self.initial_state_range = _half_widths(initial_state_range)

    def is_success(self, info: dict[str, Any]) -> bool:
        """Whether the episode that ended with ``info`` regulated the cart-pole: it reached the horizon,
        and its final configuration error |(x, θ)| = |``info["error"]``| is at most
        ``regulation_tolerance``."""
        if info.get("termination_reason") not in self.success_reasons:
            return False
        e = info.get("error")
        return e is not None and math.hypot(float(e[0]), float(e[1])) <= self.regulation_tolerance

    def _sample_initial_state(self):
        x0 = self.np_random.uniform(-self.initial_state_range, self.initial_state_range)
        return x0[:2], x0[2:]


class CartPoleTrackEnv(_CartPoleTask):
    """Track a smooth time-varying q_d(t) with the fully actuated cart-pole (Sec. III-A).

    Same robot, actions, reward, limits and info as ``pdqp_gym/CartPole-v0``; the error is
    e = q − q_d(t) with the default q_d(t) = (0.5 sin(2π·0.25 t) m, 0.3 sin(2π·0.5 t) rad),
    or any ``pdqp_gym.references.JointReference`` passed as ``reference``.

    ## Observation space
    ``Box(-high, high, (8,), float64)``: (x, θ, ẋ, θ̇) [m, rad, m/s, rad/s] followed by the
    reference at the same time (x_d, θ_d, ẋ_d, θ̇_d); bounds as in ``CartPole-v0``, twice.

    ## Starting state
    q_d(0) + U(± initial_state_range) with q̇_d(0) added to the velocities; default half-widths
    (0.1 m, 0.1 rad, 0.1 m/s, 0.1 rad/s).

    ## Arguments
    ``reference`` plus those of ``CartPole-v0`` (``horizon`` default 10 s).

    ## Version History
    - v0: initial release.
    """

    def __init__(
        self,
        *,
        reference: JointReference | None = None,
        initial_state_range: Sequence[float] = (0.1, 0.1, 0.1, 0.1),
        **kwargs: Any,
    ) -> None:
        reference = DEFAULT_TRACK_REFERENCE if reference is None else reference
        if isinstance(reference, JointReference) and reference.is_constant:
            raise ValueError("CartPoleTrack needs a time-varying reference; use CartPole-v0 to regulate")
        super().__init__(reference=reference, **kwargs)
        self.initial_state_range = _half_widths(initial_state_range)

    def _sample_initial_state(self):
        q_d, qd_d, _ = self.reference.arrays(0.0)
        x0 = self.np_random.uniform(-self.initial_state_range, self.initial_state_range)
        return q_d + x0[:2], qd_d + x0[2:]


def _half_widths(values: Any) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != (4,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"initial_state_range must be 4 finite half-widths >= 0, got {values!r}")
    return arr

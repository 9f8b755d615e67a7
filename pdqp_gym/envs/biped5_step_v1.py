"""``pdqp_gym/Biped5Step-v1``: one step of the 5-DOF planar biped on its designed gait (Sec. VI-C-2)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from pdqp_gym.envs.base import POSITION_BOUND, VELOCITY_BOUND, ObservationScales, PyBulletRobotEnv
from pdqp_gym.models.biped5 import OUTPUT_NAMES
from pdqp_gym.references import Biped5Gait, default_gait
from pdqp_gym.references.biped5_outputs import Biped5Outputs

TRACKING_SCALE = 0.1
"""σ of the tracking reward exp(−|y|²/σ²) [rad]."""
CTRL_WEIGHT = 0.01
"""Weight of the normalised torque cost Σ (u_i / u_max,i)²."""
STEP_BONUS = 10.0
"""Reward at a completed step (touchdown ahead of the stance foot)."""
TOUCHDOWN_PROGRESS = 0.25
"""Touchdown counts as a step once the swing foot is this fraction of the step length ahead."""
GRACE_FRACTION = 0.1
"""Fraction of the nominal step duration during which a grazing swing foot is tolerated."""
DEEP_SCUFF = 0.01
"""Swing-foot penetration [m] that ends the step as a scuff even inside the grace window."""


class Biped5StepV1Env(PyBulletRobotEnv):
    """One step of the planar 5-DOF biped with a pinned point foot, tracking (39)–(40).

    .. note:: Superseded by ``pdqp_gym/Biped5Step-v2`` (:mod:`pdqp_gym.envs.biped5_step_v2`). v1 kept
       for reproducibility (the shipped agents were trained on it); like v0 it counts physically
       impossible steps as successes (a pin that pulls, a kinematic touchdown that accepts flung legs),
       and its gait is not periodic. v2 checks the contact, the step and the impact.

    The stance foot is a pin joint to the world (q1, unactuated); the swing foot has no
    collision shape, and touchdown is detected kinematically: the step ends when the swing
    foot comes down to the ground. The gait (``pdqp_gym.references.default_gait()``, made by
    ``python -m pdqp_gym.references.design_gait``) is a 0.25 m step in 0.40 s that the nominal
    model walks with at most 2.1 N·m (docs/biped_gait.md).

    The output error is **phase-parameterised**, as the model-based QPs regulate it:
    y = y_a(q) − y_d(τ(q)) (4) [rad] with τ(q) = (δp_hip(q) − p_hip0) / v_hip of (41), ẏ = J_y q̇
    (4) [rad/s]. It depends on the state only and is zero along the gait's nominal step, whatever
    the timing. (v0's y_a(q) − y_d(t) is not: along this gait's nominal step τ(q(t)) − t reaches
    22 ms, which alone makes it 0.06 rad RMS.) It is ``info["error"]``, ``info["error_rate"]``,
    the observation's y, ẏ entries and the tracking reward's y; the time-parameterised pair is
    in ``info["error_time"]``, ``info["error_rate_time"]``, and ``info["tau"]`` = τ(q) [s].

    ## Action space
    ``Box(-5, 5, (4,), float64)``: torques [N·m] on (q2 stance knee, q3 stance hip, q4 nonstance
    hip, q5 nonstance knee), clipped to ±5 N·m with ``info["limit_hit"]`` per joint.

    ## Observation space
    ``Box(-high, high, (19,), float64)``: q (5) [rad], q̇ (5) [rad/s], the phase-parameterised
    output error y (4) [rad], ẏ (4) [rad/s], and t / T (step progress, 1 at the nominal touchdown
    time). Bounds: the simulation's joint limits (1e3 rad, 1e4 rad/s), ×10 for y, ẏ.

    ## Reward
    ``reward_tracking = exp(−|y|² / 0.1²)``, ``reward_ctrl = −0.01 Σ (u_i / 5)²`` and
    ``reward_step = 10`` at a completed step (0 otherwise); the reward is their sum.

    ## Starting state
    The gait's (q0, q̇0), at which y = ẏ = 0 and the swing foot is on the ground 0.25 m behind the
    stance foot, plus U(± ``init_noise``) on every coordinate (default 0.01 rad and rad/s);
    ``reset(options={"initial_state": ...})`` starts exactly.

    ## Episode end
    Terminated with ``info["termination_reason"]``:
    - ``"step_complete"``: the swing foot reaches the ground (z ≤ 0, moving down) at least
      0.25 × step length ahead of the stance foot (success);
    - ``"scuff"``: the swing foot touches the ground before that, after the first 10 % of the
      nominal step (a graze right at lift-off is tolerated), or sinks more than 1 cm at any time;
    - ``"fell"``: the hip drops below 60 % of the leg length, or the torso tilts beyond 1 rad;
    - ``"nan"``: the state is not finite, or so far from the gait that its outputs y_d(τ(q))
      overflow.
    Truncated after ``horizon`` seconds (default twice the nominal step duration, "time_limit").

    ## Info
    ``t``, ``q``, ``qd``, ``torque``, ``limit_hit``, ``mass_scale``, ``termination_reason`` as in
    every pdqp_gym env; ``error`` = y (4), ``error_rate`` = ẏ (4) (phase-parameterised),
    ``error_time``, ``error_rate_time`` (time-parameterised, y_a(q) − y_d(t)), ``tau`` = τ(q) [s],
    ``swing_foot`` (x, z) [m], ``phase`` δp_hip of (41) [m], ``reward_tracking``, ``reward_ctrl``,
    ``reward_step``.

    ## Task facts
    Success is ``"step_complete"``; the residual view's tracking σ is 0.1 rad and its observation
    adds the phase-parameterised output error y, ẏ of (39)–(41) (``residual_features``).

    ## Arguments
    ``gait`` (default ``pdqp_gym.references.default_gait()``), ``horizon`` [s] (default twice
    the gait's duration), ``init_noise``, and the base env's: ``mass_scale`` (float or ``(low,
    high)``, default 1.0; 3.0 is the paper's Fig. 3), ``frame_skip`` (1), ``time_step`` (1e-3 s),
    ``render_mode`` (``"rgb_array"``, ``"human"``), ``render_width``, ``render_height``.

    ## Version History
    - v1: the designed gait; phase-parameterised error (observation, reward, ``info["error"]``);
      ``error_time``, ``error_rate_time`` and ``tau`` in ``info``.
    - v0: initial release (placeholder gait).
    """

    robot = "biped5"
    camera = {"distance": 1.8, "yaw": 0.0, "pitch": -5.0, "target": (0.0, 0.0, 0.4)}
    disturbance_link = "torso"
    success_reasons = ("step_complete",)
    error_scale = 0.1  # [rad]
    # Angles of a few tenths of a rad, joint speeds of a few rad/s, errors of ~0.05 rad.
    residual_scales = ObservationScales(q=0.5, qd=3.0, error=0.05, error_rate=1.0, ref_acc=20.0, ref_pos=0.2,
                                        ref_vel=3.0)  # fmt: skip
    residual_feature_names = tuple(f"y_{k}" for k in OUTPUT_NAMES) + tuple(f"yd_{k}" for k in OUTPUT_NAMES)

    def __init__(
        self,
        *,
        gait: Biped5Gait | None = None,
        horizon: float | None = None,
        init_noise: float = 0.01,
        **kwargs: Any,
    ) -> None:
        gait = default_gait() if gait is None else gait
        if not isinstance(gait, Biped5Gait):
            raise ValueError(f"gait must be a pdqp_gym.references.Biped5Gait, got {type(gait).__name__}")
        if not (math.isfinite(init_noise) and init_noise >= 0):
            raise ValueError(f"init_noise must be >= 0, got {init_noise!r}")
        super().__init__(horizon=2.0 * gait.duration if horizon is None else horizon, **kwargs)
        self.gait = gait
        self.reference = gait
        self._phase_outputs = Biped5Outputs(self.model, gait, "phase")
        self._time_outputs = Biped5Outputs(self.model, gait, "time")
        self._desired_time: dict[int, tuple[list[float], list[float]]] = {}
        self._c0, self._c1 = (float(c) for c in self.model.phase_gradient[:2])  # δp_hip of (41)
        self.init_noise = float(init_noise)
        self._inv_umax2 = [1.0 / (lim * lim) for lim in self._u_max]
        self._hip_min = 0.6 * (self.model.Lc + self.model.Lt)
        # q, q̇ within the simulation's joint limits; y = H q − y_d and ẏ bounded accordingly.
        high = np.array([POSITION_BOUND] * 5 + [VELOCITY_BOUND] * 5 + [10 * POSITION_BOUND] * 4
                        + [10 * VELOCITY_BOUND] * 4 + [self.horizon / gait.duration + 1.0])  # fmt: skip
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)

    def _sample_initial_state(self):
        noise = self.np_random.uniform(-self.init_noise, self.init_noise, size=10)
        return self.gait.q0 + noise[:5], self.gait.qd0 + noise[5:]

    def _evaluate(self, u: list[float], hits: np.ndarray):
        t = self._steps * self.control_dt
        q, qd = self._q, self._qd
        desired = self._desired_time.get(self._steps)  # y_d(t), y_d'(t): the same at every episode's step k
        if desired is None:
            desired = self._time_outputs.desired(t, q)[:2]
            desired = (desired[0].tolist(), desired[1].tolist())
            if len(self._desired_time) < 100_000:
                self._desired_time[self._steps] = desired
        y_time, dy_time = self._time_outputs.errors_from(
            *desired, 1.0, q, qd
        )  # y_a(q) − y_d(t), H q̇ − y_d'(t)
        _, z_hip, _, _, x_sw, z_sw, z_sw_dot = self.model.points_and_swing_rate(q, qd)
        torso = q[0] + q[1] + q[2]

        reason = None
        reward_step = 0.0
        if not self._state_is_finite():
            reason = "nan"
        elif z_hip < self._hip_min or abs(torso) > 1.0:
            reason = "fell"
        elif z_sw <= 0.0 and self._steps > 0:
            ahead = x_sw >= TOUCHDOWN_PROGRESS * self.gait.step_length
            if ahead and z_sw_dot < 0.0:
                reason = "step_complete"
                reward_step = STEP_BONUS
            elif z_sw < -DEEP_SCUFF or (not ahead and t > GRACE_FRACTION * self.gait.duration):
                reason = "scuff"

        if reason != "nan":
            try:
                y, dy = self._phase_outputs.errors(0.0, q, qd)  # y_a(q) − y_d(τ(q)), J_y q̇
            except ArithmeticError:  # a finite state so far out that y_d(τ(q)) overflows
                reason = "nan"
        if reason == "nan":  # the phase τ(q) of a non-finite state is not defined
            y, dy, tau = y_time, dy_time, 0.0
            obs = np.nan_to_num(np.array(q + qd + y + dy + [t / self.gait.duration]),
                                nan=0.0, posinf=0.0, neginf=0.0)  # fmt: skip
            reward_tracking = 0.0
            reward_step = 0.0
        else:
            tau = self._phase_outputs.tau(0.0, q)
            obs = np.array(q + qd + y + dy + [t / self.gait.duration])
            y2 = y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3]  # inf far from the gait: reward 0
            reward_tracking = math.exp(-y2 / (TRACKING_SCALE * TRACKING_SCALE))
        (u1, u2, u3, u4), (w1, w2, w3, w4) = u, self._inv_umax2
        reward_ctrl = -CTRL_WEIGHT * (u1 * u1 * w1 + u2 * u2 * w2 + u3 * u3 * w3 + u4 * u4 * w4)
        info: dict[str, Any]
        info, v = self._base_info(u, hits, [*y, *dy, x_sw, z_sw, *y_time, *dy_time])
        info.update(
            error=v[:4],
            error_rate=v[4:8],
            swing_foot=v[8:10],
            phase=self._c0 * q[0] + self._c1 * q[1],
            reward_tracking=reward_tracking,
            reward_ctrl=reward_ctrl,
            reward_step=reward_step,
            termination_reason=reason,
            error_time=v[10:14],
            error_rate_time=v[14:18],
            tau=tau,
        )
        return obs, reward_tracking + reward_ctrl + reward_step, reason is not None, reason, info

    def residual_features(self, t: float, q, qd) -> list[float]:
        """The phase-parameterised output error y, ẏ of (39)–(41), divided by ``residual_scales``."""
        y, dy = self._phase_outputs.evaluate(t, np.asarray(q, dtype=float), np.asarray(qd, dtype=float))[:2]
        s = self.residual_scales
        return (y / s.error).tolist() + (dy / s.error_rate).tolist()

    def _camera_target(self):
        x_hip, _ = self.model.hip_position(self._q)
        return (x_hip, 0.0, 0.35)

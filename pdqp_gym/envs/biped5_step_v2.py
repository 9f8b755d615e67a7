"""``pdqp_gym/Biped5Step-v2``: one step of the 5-DOF planar biped (Sec. VI-C-2), judged as a real step."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from pdqp_gym import models
from pdqp_gym.envs.base import POSITION_BOUND, VELOCITY_BOUND, PyBulletRobotEnv
from pdqp_gym.envs.biped5_task import (
    KNEE_RANGE,
    RESIDUAL_FEATURE_NAMES,
    RESIDUAL_SCALES,
    check_friction,
    check_init_noise,
    scaled_output_errors,
    task_gait,
)
from pdqp_gym.models.biped5_impact import Biped5Impact
from pdqp_gym.references import Biped5Gait
from pdqp_gym.references.biped5_outputs import Biped5Outputs
from pdqp_gym.references.nominal_step import ground_reaction

TRACKING_SCALE = 0.1
"""σ of the tracking reward exp(−|y|²/σ²) [rad]."""
CTRL_WEIGHT = 0.01
"""Weight of the normalised torque cost Σ (u_i / u_max,i)²."""
STEP_BONUS = 10.0
"""Reward at a completed step."""
FRICTION = 0.8
"""Default friction coefficient μ of the stance foot (HZD papers use 0.6–1.0)."""
STEP_LENGTH_TOL = 0.1
"""A step lands within ± this fraction of the gait's step length (±2.5 cm for the default gait)."""
PHASE_TOL = 0.1
"""At touchdown the phase τ is within ± this fraction of its end value T (±40 ms of phase)."""
ERROR_BOUND = 0.1
"""Largest RMS output error over the step [rad] (the Fig. 3 analog's "fails" threshold)."""
GRACE_FRACTION = 0.1
"""Fraction of T during which a swing foot that grazes the ground right after lift-off is tolerated."""
DEEP_SCUFF = 0.01
"""Swing-foot penetration [m] that ends the step as a scuff at any time."""
HIP_MIN = 0.6
"""The robot has fallen when the hip is lower than this fraction of the leg length."""
TORSO_MAX = 1.0
"""... or when the torso leans more than this from the vertical [rad]."""

TERMINATIONS = (
    "step_complete", "liftoff", "slip", "fell", "scuff", "overstep", "off_phase", "off_gait",
    "impact_slip", "no_liftoff", "nan",
)  # fmt: skip
"""Every ``termination_reason`` of a terminated episode (a truncated one has ``"time_limit"``)."""


class Biped5StepV2Env(PyBulletRobotEnv):
    """One step of the planar 5-DOF biped with a pinned point foot, tracking (39)–(40), judged as a real step.

    The stance foot is a pin joint to the world (q1, unactuated), but the pin may only do what the
    ground can: **push, within the friction cone**. At every physics step the env computes the
    ground reaction on the stance foot from the centre-of-mass balance of the *simulated* robot
    (its true masses, ``mass_scale`` and ``model_error`` included): F = M (p̈_com − g) − F_ext, with
    F_ext an external force (``set_external_force``, the pushes of ``pdqp_gym.wrappers.disturbances``)
    and p̈_com from the simulated
    (q, q̇, q̈), q̈ = (q̇_{k+1} − q̇_k)/dt (PyBullet's semi-implicit Euler makes this its acceleration
    exactly). A step that needs the pin to pull (F_z < 0) or to hold more than μ F_z sideways ends
    the episode.

    The swing foot has no collision shape. **Touchdown is an event**: the swing foot crosses z = 0
    from above, located by linear interpolation between the two physics samples around the crossing
    (state, step length, phase and the impact are evaluated at the interpolated state). A touchdown
    counts as the step (``"step_complete"``, ``info["is_success"] = True``) only if all of these hold:

    - the step length x_sw is within ±10 % of the gait's ℓ;
    - the phase τ(q) is within ±10 % of its end value T;
    - the RMS output error over the step and the four outputs is at most 0.1 rad;
    - no other point of the robot (hip, knees) is below the ground;
    - the plastic impact (``pdqp_gym.models.biped5_impact`` on the simulated inertia) is feasible: its
      impulse lies inside the friction cone, |F_x| ≤ μ F_z with F_z > 0, and the old stance foot lifts
      off (ż⁺ > 0).

    Desired outputs are the gait's canonical walking functions (40) at the phase τ(q) of (41),
    **clamped to the gait's phase domain** [0, T] (outside it y_d holds its end value, so the
    references stay bounded); the default gait is the periodic walking gait
    (``pdqp_gym.references.walking_gait()``, docs/biped_gait.md).

    ## Action space
    ``Box(-5, 5, (4,), float64)``: torques [N·m] on (q2 stance knee, q3 stance hip, q4 nonstance
    hip, q5 nonstance knee), clipped to ±5 N·m with ``info["limit_hit"]`` per joint.

    ## Observation space
    ``Box(-high, high, (19,), float64)``: q (5) [rad], q̇ (5) [rad/s], output error
    y = y_a(q) − y_d(τ(q)) (4) [rad], ẏ = J_y q̇ (4) [rad/s], and t / T (step progress in time).
    Bounds: the simulation's joint limits (1e3 rad, 1e4 rad/s), ×10 for y, ẏ.

    ## Reward
    ``reward_tracking = exp(−|y|² / 0.1²)``, ``reward_ctrl = −0.01 Σ (u_i / 5)²`` and
    ``reward_step = 10`` at a completed step (0 otherwise); the reward is their sum.

    ## Starting state
    The gait's (q0, q̇0) (on the ground, y = ẏ = 0, the swing foot ℓ behind the stance foot) plus
    U(± ``init_noise``) on every coordinate (default 0.01 rad and rad/s);
    ``reset(options={"initial_state": ...})`` starts exactly.

    ## Episode end
    Terminated with ``info["termination_reason"]``, checked in this order at every physics step:

    - ``"nan"``: the state is not finite;
    - ``"liftoff"``: the stance foot would have to pull on the ground, F_z < 0;
    - ``"slip"``: the stance foot would slide, |F_x| > μ F_z;
    - ``"fell"``: the hip is below 60 % of the leg length, the torso leans more than 1 rad, or the hip
      or a knee is below the ground;
    - ``"scuff"``: the swing foot sinks more than 1 cm, or touches down short of the step (x_sw < 0.9 ℓ)
      after the first 10 % of T (a graze right at lift-off is tolerated);
    - at a touchdown, in this order: ``"overstep"`` (x_sw > 1.1 ℓ), ``"off_phase"`` (τ outside
      T ± 10 %), ``"off_gait"`` (RMS output error > 0.1 rad), ``"impact_slip"`` (impulse outside the
      friction cone), ``"no_liftoff"`` (the old stance foot would not lift off), else
      ``"step_complete"`` (success).

    Truncated after ``horizon`` seconds (default twice T, ``"time_limit"``).

    ## Info
    ``t``, ``q``, ``qd``, ``torque``, ``limit_hit``, ``mass_scale``, ``termination_reason`` as in every
    pdqp_gym env; ``is_success``; ``error`` = y (4), ``error_rate`` = ẏ (4), ``tau`` = τ(q) [s] (before
    clamping), ``phase`` = δp_hip(q) of (41) [m], ``swing_foot`` (x, z) [m], ``ground_reaction``
    (F_x, F_z) [N] (of the env step's physics step with the largest friction demand |F_x| / F_z),
    ``reward_tracking``, ``reward_ctrl``, ``reward_step``; as ``Biped5Walk``: ``hip_position`` (x, z) [m]
    (the stance foot is the origin), ``steps_completed`` (1 at success, else 0), ``contact_violations``
    (1 when the episode ended as ``"liftoff"`` or ``"slip"``), ``step_rmse`` and ``poincare_errors``
    (one entry after a touchdown). At a touchdown also ``touchdown``: a dict with ``t`` [s],
    ``step_length`` [m], ``tau`` [s], ``rms_error`` [rad] (RMS over the step and the four outputs),
    ``impulse`` (F_x, F_z) [N·s], ``liftoff_velocity`` (ẋ, ż) [m/s] of the old stance foot, ``q``,
    ``qd`` (the interpolated state) and ``poincare_error``: the distance of the post-impact, relabelled
    state from the gait's start, |(q⁺ − q0, q̇⁺ − q̇0)| [rad, rad/s].

    ## Task facts
    Success is ``"step_complete"`` (:meth:`is_success`, also ``info["is_success"]``); the residual view's
    tracking σ is 0.1 rad and its observation adds the phase-parameterised output error y, ẏ
    (``residual_features``); ``reference`` is the gait, whose name selects the controllers' documented
    defaults (the walking gait's: ``pdqp_gym.baselines.defaults.BIPED5_WALK``). The shipped learned
    agents were trained on ``Biped5Step-v1``: evaluation lists them there only (``lists_shipped_agents``).

    ## Arguments
    ``gait`` (a ``Biped5Gait``; default ``walking_gait()``; a gait without a phase domain gets [0, T]),
    ``friction`` μ (default 0.8), ``init_noise`` (0.01), ``horizon`` [s] (2 T), and the base env's
    ``mass_scale`` (float or ``(low, high)``, default 1.0; 3.0 is the paper's Fig. 3), ``frame_skip``
    (1), ``time_step`` (1e-3 s), ``render_mode``, ``render_width``, ``render_height``, ``model_error``
    (``pdqp_gym.model_error.ModelError``: the ground reaction and the impact use the drawn links) and
    ``joint_range`` (default: each knee between straight and 2.5 rad, ``biped5_task.KNEE_RANGE``). Every
    step reports the safety cost ``info["cost"]`` (``pdqp_gym.envs.cost``; its contact term is 1 at an
    ending ``"liftoff"`` or ``"slip"``).

    ## Version History
    - v2: contact that cannot pull (``"liftoff"``, ``"slip"``, ``friction``), touchdown as an
      interpolated event with the step's success conditions, the impact's feasibility, the phase
      clamped to the gait's domain, the periodic walking gait as default; no ``error_time``.
    - v1: the designed one-step gait; phase-parameterised error.
    - v0: initial release (placeholder gait).
    """

    robot = "biped5"
    camera = {"distance": 1.8, "yaw": 0.0, "pitch": -5.0, "target": (0.0, 0.0, 0.4)}
    disturbance_link = "torso"
    success_reasons: ClassVar[tuple[str, ...]] = ("step_complete",)
    error_scale: ClassVar[float] = TRACKING_SCALE
    residual_scales = RESIDUAL_SCALES
    residual_feature_names = RESIDUAL_FEATURE_NAMES
    lists_shipped_agents = False
    default_joint_range = KNEE_RANGE

    def __init__(
        self,
        *,
        gait: Biped5Gait | None = None,
        friction: float = FRICTION,
        init_noise: float = 0.01,
        horizon: float | None = None,
        **kwargs: Any,
    ) -> None:
        gait = task_gait(gait)
        friction, init_noise = check_friction(friction), check_init_noise(init_noise)
        super().__init__(horizon=2.0 * gait.duration if horizon is None else horizon, **kwargs)
        self.gait = self.reference = gait
        self.friction, self.init_noise = friction, init_noise
        self._outputs = Biped5Outputs(self.model, gait, "phase")
        self._c0, self._c1 = (float(c) for c in self.model.phase_gradient[:2])  # δp_hip of (41)
        self._inv_umax2 = [1.0 / (lim * lim) for lim in self._u_max]
        self._hip_min = HIP_MIN * (self.model.Lc + self.model.Lt)
        self._T = float(gait.duration)
        self._ell = float(gait.step_length)
        self._true_models: dict[float, Any] = {}
        self._true_impacts: dict[float, Biped5Impact] = {}
        high = np.array([POSITION_BOUND] * 5 + [VELOCITY_BOUND] * 5 + [10 * POSITION_BOUND] * 4
                        + [10 * VELOCITY_BOUND] * 4 + [self.horizon / self._T + 1.0])  # fmt: skip
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)

    # ------------------------------------------------------------------ task facts
    def residual_features(self, t: float, q, qd) -> list[float]:
        """The phase-parameterised output error y, ẏ of (39)–(41), divided by ``residual_scales``."""
        return scaled_output_errors(self._outputs, t, q, qd)

    def _truth_key(self) -> Any:
        """What identifies the simulated robot's inertia: the mass scale, or the drawn link table."""
        if self.true_parameters is None:
            return self.mass_scale
        return repr(sorted(self._true_robot.pinned_inertias().items()))

    def _true_model(self):
        """The simulated robot as a Pinocchio model (``mass_scale`` or ``model_error`` applied), for the
        ground reaction."""
        key = self._truth_key()
        if key not in self._true_models:
            if len(self._true_models) > 8:
                self._true_models.clear()
            if self.true_parameters is None:
                self._true_models[key] = models.load("biped5", mass_scale=self.mass_scale)
            else:
                self._true_models[key] = models.Biped5Model(inertias=self._true_robot.pinned_inertias())
        return self._true_models[key]

    def _true_impact(self) -> Biped5Impact:
        """The simulated robot's impact map (``mass_scale`` or ``model_error`` applied)."""
        key = self._truth_key()
        if key not in self._true_impacts:
            if len(self._true_impacts) > 8:
                self._true_impacts.clear()
            if self.true_parameters is None:
                self._true_impacts[key] = Biped5Impact(mass_scale=self.mass_scale)
            else:
                self._true_impacts[key] = Biped5Impact(inertias=self._true_robot.pinned_inertias())
        return self._true_impacts[key]

    # ------------------------------------------------------------------ episode
    def _sample_initial_state(self):
        noise = self.np_random.uniform(-self.init_noise, self.init_noise, size=10)
        return self.gait.q0 + noise[:5], self.gait.qd0 + noise[5:]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._reason: str | None = None
        self._touchdown: dict[str, Any] | None = None
        self._grf: list[float] | None = None
        self._grf_demand = 0.0
        self._sim_steps = 0
        self._sum_y2 = 0.0
        self._samples = 0
        self._points: tuple[list[float], tuple[float, ...]] | None = None
        obs, info = super().reset(seed=seed, options=options)
        self._truth = self._true_model()
        _, _, _, _, _, self._z_sw = self.model.points(self._q)
        return obs, info

    def _physics_step(self, q_prev, qd_prev) -> bool:
        """Contact and touchdown checks of one physics step; True when the episode ends here."""
        self._sim_steps += 1
        dt, z_prev = self.time_step, self._z_sw
        if not self._state_is_finite():
            self._reason = "nan"
            return True
        qdd = [(b - a) / dt for a, b in zip(qd_prev, self._qd)]
        fx, fz = ground_reaction(self._truth, q_prev, qd_prev, qdd).tolist()
        if self._external is not None:  # a push carries part of the momentum change: the ground the rest
            _, (ex, _, ez) = self._external
            fx, fz = fx - ex, fz - ez
        demand = abs(fx) / fz if fz > 0.0 else math.inf
        if self._grf is None or demand >= self._grf_demand:
            self._grf, self._grf_demand = [fx, fz], demand
        if fz < 0.0:
            self._reason = "liftoff"
            return True
        if abs(fx) > self.friction * fz:
            self._reason = "slip"
            return True
        q = self._q
        points = self.model.points(q)
        self._points = (q, points)  # _evaluate's, when this is the env step's last state
        _, z_hip, z_knee, z_sw_knee, x_sw, z_sw = points
        self._z_sw = z_sw
        if z_hip < self._hip_min or abs(q[0] + q[1] + q[2]) > TORSO_MAX or min(z_knee, z_sw_knee) < 0.0:
            self._reason = "fell"
            return True
        if z_sw < -DEEP_SCUFF:
            self._reason = "scuff"
            return True
        if z_prev > 0.0 and z_sw <= 0.0:  # the swing foot crosses the ground from above
            s = z_prev / (z_prev - z_sw)
            q_td = np.array(q_prev) + s * (np.array(q) - np.array(q_prev))
            x_td = self.model.points(q_td)[4]
            t_td = (self._sim_steps - 1 + s) * dt
            if x_td < (1.0 - STEP_LENGTH_TOL) * self._ell:
                if t_td > GRACE_FRACTION * self._T or x_td >= 0.0:
                    self._reason = "scuff"
                    return True
                return False  # a graze behind the stance foot right after lift-off
            qd_td = np.array(qd_prev) + s * (np.array(self._qd) - np.array(qd_prev))
            self._reason = self._judge_touchdown(q_td, qd_td, x_td, t_td)
            return True
        return False

    def _judge_touchdown(self, q, qd, x, t) -> str:
        """The reason a touchdown at the interpolated state (q, q̇) ends the episode with."""
        y, _, _, _ = self._outputs.evaluate(0.0, q, qd)
        n = self._samples + 1
        rms = math.sqrt((self._sum_y2 + float(y @ y)) / (4 * n))
        tau = self._outputs.tau(0.0, q)
        impact = self._true_impact()
        _, impulse, foot = impact.impact(q, qd)
        q_plus, qd_plus = impact.reset_map(q, qd)
        gait = self.gait
        poincare = math.sqrt(float(np.sum((q_plus - gait.q0) ** 2) + np.sum((qd_plus - gait.qd0) ** 2)))
        self._touchdown = {
            "t": t, "step_length": x, "tau": tau, "rms_error": rms, "impulse": impulse,
            "liftoff_velocity": foot, "q": q, "qd": qd, "poincare_error": poincare,
        }  # fmt: skip
        _, z_hip, z_knee, z_sw_knee, _, _ = self.model.points(q)
        if x > (1.0 + STEP_LENGTH_TOL) * self._ell:
            return "overstep"
        if abs(tau / self._T - 1.0) > PHASE_TOL:
            return "off_phase"
        if rms > ERROR_BOUND:
            return "off_gait"
        if min(z_hip, z_knee, z_sw_knee) < 0.0:
            return "fell"
        if not (impulse[1] > 0.0 and abs(impulse[0]) <= self.friction * impulse[1]):
            return "impact_slip"
        if not foot[1] > 0.0:
            return "no_liftoff"
        return "step_complete"

    def _evaluate(self, u: list[float], hits: np.ndarray):
        reason = self._reason
        q, qd = self._q, self._qd
        t = self._steps * self.control_dt
        if reason == "nan":
            y = dy = [0.0] * 4
            reward_tracking = tau = math.nan
            points = (math.nan,) * 6
        else:
            y, dy = self._outputs.errors(0.0, q, qd)
            y2 = y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3]
            if reason is None:
                self._sum_y2 += y2
                self._samples += 1
            reward_tracking = math.exp(-y2 / (TRACKING_SCALE * TRACKING_SCALE))
            tau = self._outputs.tau(0.0, q)
            last = self._points
            points = last[1] if last is not None and last[0] is q else self.model.points(q)
        obs = np.array(q + qd + y + dy + [t / self._T])
        if reason == "nan":
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
            reward_tracking = 0.0
        (u1, u2, u3, u4), (w1, w2, w3, w4) = u, self._inv_umax2
        reward_ctrl = -CTRL_WEIGHT * (u1 * u1 * w1 + u2 * u2 * w2 + u3 * u3 * w3 + u4 * u4 * w4)
        reward_step = STEP_BONUS if reason == "step_complete" else 0.0
        x_hip, z_hip, _, _, x_sw, z_sw = points
        grf = self._grf if self._grf is not None else [math.nan, math.nan]
        info, v = self._base_info(u, hits, [*y, *dy, x_sw, z_sw, *grf, x_hip, z_hip])
        td = self._touchdown
        info.update(
            error=v[:4],
            error_rate=v[4:8],
            tau=tau,
            phase=self._c0 * q[0] + self._c1 * q[1],
            swing_foot=v[8:10],
            ground_reaction=v[10:12],
            reward_tracking=reward_tracking,
            reward_ctrl=reward_ctrl,
            reward_step=reward_step,
            termination_reason=reason,
            hip_position=v[12:14],
            steps_completed=int(reason == "step_complete"),
            contact_violations=int(reason in ("liftoff", "slip")),
            step_rmse=() if td is None else (td["rms_error"],),
            poincare_errors=() if td is None else (td["poincare_error"],),
        )
        info["is_success"] = self.is_success(info)
        if td is not None:
            info["touchdown"] = dict(td)
        self._grf = None
        reward = reward_tracking + reward_ctrl + reward_step
        return obs, reward, reason is not None, reason, info

    def _contact_cost(self, info: dict[str, Any]) -> float:
        """1 at the step at which the pin would have had to pull or to hold more than friction allows."""
        return float(info["contact_violations"])

    def _camera_target(self):
        x_hip, _ = self.model.hip_position(self._q)
        return (x_hip, 0.0, 0.35)

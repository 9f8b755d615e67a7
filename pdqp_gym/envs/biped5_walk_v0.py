"""``pdqp_gym/Biped5Walk-v0``: the 5-DOF planar biped walking under real contact, step after step."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import pybullet as p
from gymnasium import spaces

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

TRACKING_SCALE = 0.1
"""σ of the tracking reward exp(−|y|²/σ²) [rad]."""
CTRL_WEIGHT = 0.01
"""Weight of the normalised torque cost Σ (u_i / u_max,i)²."""
STEP_BONUS = 10.0
"""Reward at each completed step."""
FRICTION = 0.8
"""Default friction coefficient μ between the feet and the ground (HZD papers use 0.6–1.0)."""
FOOT_RADIUS = 0.002
"""Radius of the spherical feet [m] (urdf/biped5_walk.md)."""
PENETRATION = 1e-5
"""Resting penetration of a foot in the ground [m]: where the stance foot starts (a foot started at
exactly z = 0 gets too little normal force at the first step and slips, SPEC §8)."""
TARGET_STEPS = 20
"""Default number of steps of an episode: it ends as ``"walked"`` at the 20th touchdown."""
MIN_STEP_FRACTION = 0.5
"""A swing foot that lands at least this fraction of the gait's step length ahead starts a new step;
closer, after the grace window, it is a scuff."""
GRACE_FRACTION = 0.1
"""Fraction of T after a touchdown during which the new swing foot may still touch the ground."""
SLIP_TOL = 0.01
"""Largest slide of the stance foot along the ground since it landed [m] (rolling excluded)."""
HIP_MIN = 0.6
"""The robot has fallen when the hip is lower than this fraction of the leg length ..."""
TORSO_MAX = 1.0
"""... or when the torso leans more than this from the vertical [rad], or a knee touches the ground."""
SLIDING = 0.999
"""A contact whose friction force is at least this fraction of μ F_n is sliding (a contact violation)."""

TERMINATIONS = ("walked", "fell", "slip", "scuff", "nan")
"""Every ``termination_reason`` of a terminated episode (a truncated one has ``"time_limit"``)."""

# Joints of urdf/biped5_walk.urdf, in PyBullet's order.
ROOT_X, ROOT_Z, PITCH, HIP_A, KNEE_A, HIP_B, KNEE_B = range(7)
LEGS = ((HIP_A, KNEE_A), (HIP_B, KNEE_B))
"""(hip, knee) joint of leg a and leg b; each calf (the knee's child link) carries a foot."""


class Biped5WalkEnv(PyBulletRobotEnv):
    """The planar 5-DOF biped of ``Biped5Step``, free in the sagittal plane, walking on its point feet.

    The simulated robot (``urdf/biped5_walk.urdf``) has the same links, masses and lengths as
    ``urdf/biped5.urdf``, hung from a planar floating base at the hip (x, z, torso pitch), with
    spherical feet of radius 2 mm that collide with a ground plane under Coulomb friction μ
    (``friction``, default 0.8; restitution 0). Contact is unilateral and slip is physical: PyBullet
    decides both. The robot is constrained to the sagittal plane by its joints.

    **The controllers see the pinned model.** ``info["q"]`` and ``info["qd"]`` are the five
    coordinates of (39)–(41) of the current stance leg: q1 the stance calf's angle from the vertical,
    q2 the stance knee, q3 the stance hip, q4 the swing hip, q5 the swing knee. At each touchdown the
    legs are relabelled, so that ``u = ctrl(info["t"], info["q"], info["qd"])`` walks with any
    controller of the pinned biped. Its nominal model stays the pinned 5-DOF model of
    ``urdf/biped5.urdf``: the contact (a foot that can roll 2 mm, slip or lift) is part of the model
    error the controllers face. ``info["t_step"]`` is the time since the current step began.

    **A step** begins at a touchdown: the swing foot touches the ground (a contact with a positive
    normal force) at least half a step length ahead of the stance foot. It becomes the stance foot
    and its step's length (the distance between the feet), duration and RMS output error are recorded.

    ## Action space
    ``Box(-5, 5, (4,), float64)``: torques [N·m] on (q2 stance knee, q3 stance hip, q4 swing hip,
    q5 swing knee) of the current stance leg, clipped to ±5 N·m with ``info["limit_hit"]``.

    ## Observation space
    ``Box(-high, high, (19,), float64)``, as ``Biped5Step-v2``: q (5) [rad], q̇ (5) [rad/s] of the
    current stance leg, the output error y = y_a(q) − y_d(τ(q)) (4) [rad], ẏ (4) [rad/s], and
    t_step / T.

    ## Reward
    ``reward_tracking = exp(−|y|² / 0.1²)``, ``reward_ctrl = −0.01 Σ (u_i / 5)²`` and
    ``reward_step = 10`` at each touchdown that starts a step; the reward is their sum.

    ## Starting state
    The gait's (q0, q̇0) plus U(± ``init_noise``) on every coordinate (default 0.01 rad and rad/s),
    stance foot (leg a) at x = 0 resting 1e-5 m in the ground and rolling without slip; when the swing
    foot would start below the ground, its knee q5 is bent until the foot is on the ground surface.
    ``reset(options={"initial_state": (q, q̇)})`` starts from a given pinned state (same placement).

    ## Episode end
    Terminated with ``info["termination_reason"]``:

    - ``"walked"``: one physics step after the ``target_steps``-th touchdown (default 20; success), when
      its impact has resolved;
    - ``"fell"``: the hip is lower than 60 % of the leg length, the torso leans more than 1 rad, or a
      knee is below the ground;
    - ``"slip"``: the stance foot has slid more than 1 cm along the ground since it landed (its
      rolling excluded);
    - ``"scuff"``: the swing foot touches the ground less than half a step length ahead of the stance
      foot after the first 10 % of T of the step (a graze right after lift-off is tolerated);
    - ``"nan"``: the state is not finite.

    Truncated after ``horizon`` seconds (default 1.5 × target_steps × T = 12 s, ``"time_limit"``).

    ## Info
    ``t``, ``q``, ``qd``, ``torque``, ``limit_hit``, ``mass_scale``, ``termination_reason`` as in every
    pdqp_gym env (q, q̇ pinned as above); ``is_success``; ``error`` = y (4), ``error_rate`` = ẏ (4),
    ``tau`` = τ(q) [s]; ``t_step`` [s]; ``stance_leg`` (0: leg a, 1: leg b); ``steps_completed``;
    ``hip_position`` (x, z) [m] and ``hip_velocity`` (ẋ, ż) [m/s] in the world; ``stance_foot`` (x, z)
    [m]; ``slip`` [m] of the stance foot; ``contact_forces`` (2, 2): (F_x, F_z) [N] on the stance foot
    and on the swing foot from PyBullet's contact points (the last physics step); ``contact_violations``:
    physics steps so far in which the stance foot had no contact or slid (friction at μ F_n);
    ``step_lengths`` [m], ``step_durations`` [s], ``step_rmse`` [rad] of the completed steps (tuples,
    RMS over the step and the four outputs); ``poincare_errors``: for each touchdown, the distance of the
    post-impact pinned state from the gait's start, |(q⁺ − q0, q̇⁺ − q̇0)| [rad, rad/s] (the Poincaré map's
    distance from its fixed point), with q⁺, q̇⁺ the rigid impact map (``biped5_impact``, the simulated
    inertia) of the state just before first contact; ``reward_tracking``, ``reward_ctrl``, ``reward_step``.

    ## Task facts
    Success is ``"walked"`` (:meth:`is_success`, also ``info["is_success"]``); the residual view's
    tracking σ is 0.1 rad and its observation adds the phase-parameterised output error y, ẏ of the
    current stance leg (``residual_features``); ``reference`` is the gait, whose name selects the
    controllers' documented defaults (the walking gait's: ``pdqp_gym.baselines.defaults.BIPED5_WALK``,
    with the model-free PD-QP on the step clock). The v1 learned agents were trained on
    ``Biped5Step-v1``: evaluation lists them there only (``lists_shipped_agents``). The walk's shipped
    agents, ``residual_ppo_walk_clf_seed0``–``2`` (the ``clf`` mode, ``Biped5WalkResidual-v0``), are listed on
    this env only.

    ## Arguments
    ``gait`` (a ``Biped5Gait`` with a periodic step; default ``walking_gait()``), ``friction`` μ (0.8),
    ``target_steps`` (20), ``init_noise`` (0.01), ``horizon`` [s] (1.5 × target_steps × T), and the
    base env's ``mass_scale`` (float or ``(low, high)``, default 1.0), ``frame_skip`` (1),
    ``time_step`` (1e-3 s), ``render_mode``, ``render_width``, ``render_height``. ``model_error``
    (``pdqp_gym.model_error.ModelError``; the Poincaré error's impact map keeps the nominal links, scaled
    by ``mass_scale`` only) and ``joint_range`` (default: each knee between straight and 2.5 rad). Every
    step reports the safety cost ``info["cost"]`` (``pdqp_gym.envs.cost``; its contact term counts this
    step's new ``contact_violations``).

    ## Version History
    - v0: initial release.
    """

    robot = "biped5"
    urdf = "biped5_walk"
    camera = {"distance": 1.8, "yaw": 0.0, "pitch": -5.0, "target": (0.0, 0.0, 0.4)}
    disturbance_link = "torso"
    success_reasons: ClassVar[tuple[str, ...]] = ("walked",)
    error_scale: ClassVar[float] = TRACKING_SCALE
    residual_scales = RESIDUAL_SCALES
    residual_feature_names = RESIDUAL_FEATURE_NAMES
    lists_shipped_agents = False
    motor_joints = (HIP_A, KNEE_A, HIP_B, KNEE_B)
    default_joint_range = KNEE_RANGE

    def __init__(
        self,
        *,
        gait: Biped5Gait | None = None,
        friction: float = FRICTION,
        target_steps: int = TARGET_STEPS,
        init_noise: float = 0.01,
        horizon: float | None = None,
        **kwargs: Any,
    ) -> None:
        gait = task_gait(gait)
        friction, init_noise = check_friction(friction), check_init_noise(init_noise)
        if isinstance(target_steps, bool) or int(target_steps) != target_steps or target_steps < 1:
            raise ValueError(f"target_steps must be an integer >= 1, got {target_steps!r}")
        self.target_steps = int(target_steps)
        T = float(gait.duration)
        super().__init__(horizon=1.5 * self.target_steps * T if horizon is None else horizon, **kwargs)
        self.gait = self.reference = gait
        self.friction, self.init_noise = friction, init_noise
        self._outputs = Biped5Outputs(self.model, gait, "phase")
        self._T, self._ell = T, float(gait.step_length)
        self._Lc, self._Lt = self.model.Lc, self.model.Lt
        self._hip_min = HIP_MIN * (self._Lc + self._Lt)
        self._inv_umax2 = [1.0 / (lim * lim) for lim in self._u_max]
        client = self.client
        plane = client.createCollisionShape(p.GEOM_PLANE)
        visual = client.createVisualShape(
            p.GEOM_BOX,
            halfExtents=[20, 2, 0.005],
            rgbaColor=[0.85, 0.85, 0.8, 1],
            visualFramePosition=[0, 0, -0.005],
        )
        self._ground = client.createMultiBody(0, plane, visual)
        # Friction in its own changeDynamics calls (SPEC §8: with other arguments it can be ignored);
        # Bullet multiplies the two bodies' coefficients, so the ground's is 1 and the feet's is μ.
        client.changeDynamics(self._ground, -1, lateralFriction=1.0)
        self._body_reloaded()
        high = np.array([POSITION_BOUND] * 5 + [VELOCITY_BOUND] * 5 + [10 * POSITION_BOUND] * 4
                        + [10 * VELOCITY_BOUND] * 4 + [self.horizon / T + 1.0])  # fmt: skip
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        self._contact_points = client.getContactPoints  # bound once: one call per physics step
        self._impact: tuple[float, Biped5Impact] | None = None
        self._stance = 0
        self._set_stance(0)

    def _body_reloaded(self) -> None:
        """Set the feet's friction μ on the (re)loaded body and check that PyBullet kept it."""
        client = self.client
        for _, knee in LEGS:
            client.changeDynamics(self._body, knee, lateralFriction=self.friction)
        for body, link, value in ((self._ground, -1, 1.0), (self._body, KNEE_A, self.friction),
                                  (self._body, KNEE_B, self.friction)):  # fmt: skip
            got = client.getDynamicsInfo(body, link)[1]
            if abs(got - value) > 1e-12:
                raise RuntimeError(f"PyBullet kept lateral friction {got} instead of {value}")

    def _contact_cost(self, info: dict[str, Any]) -> float:
        """The physics steps of this env step whose stance foot had no contact or slid."""
        new = info["contact_violations"] - self._cost_violations
        self._cost_violations = info["contact_violations"]
        return float(new)

    # ------------------------------------------------------------------ task facts
    def residual_features(self, t: float, q, qd) -> list[float]:
        """The phase-parameterised output error y, ẏ of (39)–(41) at the pinned state (q, q̇) of the
        current stance leg, divided by ``residual_scales``."""
        return scaled_output_errors(self._outputs, t, q, qd)

    # ------------------------------------------------------------------ pinned coordinates
    def _set_stance(self, leg: int) -> None:
        """Make ``leg`` (0: a, 1: b) the stance leg: u = (its knee, its hip, other hip, other knee)."""
        self._stance = leg
        (hs, ks), (hw, kw) = LEGS[leg], LEGS[1 - leg]
        self._pin_idx = (hs, ks, hw, kw)
        self._actuated = [ks, hs, hw, kw]  # u = (q2, q3, q4, q5) of the pinned model

    def pinned(self, q: list[float], qd: list[float]) -> tuple[list[float], list[float]]:
        """The pinned coordinates (q, q̇) of the current stance leg from the simulated state (7, 7)."""
        hs, ks, hw, kw = self._pin_idx
        return (
            [q[PITCH] - q[hs] - q[ks], q[ks], q[hs], q[hw], q[kw]],
            [qd[PITCH] - qd[hs] - qd[ks], qd[ks], qd[hs], qd[hw], qd[kw]],
        )

    def _model_state(self) -> tuple[list[float], list[float]]:
        """The pinned coordinates (q, q̇) of the current stance leg (what ``info`` and ``state`` report)."""
        return self.pinned(self._q, self._qd)

    @property
    def sim_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The simulated coordinates and rates (7,): hip x, z [m], torso pitch, hips and knees a, b."""
        return np.array(self._q), np.array(self._qd)

    def _foot(self, q: list[float], leg: int) -> tuple[float, float, float]:
        """(x, z) [m] of the lowest point of leg ``leg``'s foot sphere, and its calf angle ψ [rad]."""
        hip, knee = LEGS[leg]
        thigh = q[PITCH] - q[hip]
        psi = thigh - q[knee]  # calf angle from the vertical, positive backward (q1 for the stance leg)
        x = q[ROOT_X] + self._Lt * math.sin(thigh) + (self._Lc - FOOT_RADIUS) * math.sin(psi)
        z = q[ROOT_Z] - self._Lt * math.cos(thigh) - (self._Lc - FOOT_RADIUS) * math.cos(psi) - FOOT_RADIUS
        return x, z, psi

    def _set_state(self, q, qd) -> None:
        """Place the robot at the pinned state (q, q̇) of leg a's stance, its foot at x = 0 and rolling.

        When the swing foot's sphere would start inside the ground, its knee q5 is bent by the least
        amount that lifts it to the surface (≈ 1e-4 rad at the gait's own start).
        """
        q = [float(v) for v in q]
        qd = [float(v) for v in qd]
        for _ in range(50):
            z = self._swing_foot_height(q)
            if z >= 0.0:
                break
            h = 1e-6
            q[4] -= z / ((self._swing_foot_height([*q[:4], q[4] + h]) - z) / h)
        r = FOOT_RADIUS
        q1, q2, q3, q4, q5 = q
        d1, d2, d3, d4, d5 = qd
        # Hip from the foot sphere's centre C = (0, r − PENETRATION): hip − C = hip_position(q) + r d,
        # d = (sin q1, −cos q1) the calf's direction towards the foot; C rolls: Ċ = (−r q̇1, 0).
        x_hip, z_hip = self.model.hip_position(q)
        x_hip += r * math.sin(q1)
        z_hip += r - PENETRATION - r * math.cos(q1)
        xd_hip = -r * d1 - self._Lc * math.cos(q1) * d1 - self._Lt * math.cos(q1 + q2) * (d1 + d2)
        xd_hip += r * math.cos(q1) * d1
        zd_hip = (
            -self._Lc * math.sin(q1) * d1 - self._Lt * math.sin(q1 + q2) * (d1 + d2) + r * math.sin(q1) * d1
        )
        sim_q = [x_hip, z_hip, q1 + q2 + q3, q3, q2, q4, q5]
        sim_qd = [xd_hip, zd_hip, d1 + d2 + d3, d3, d2, d4, d5]
        self._set_stance(0)
        body, reset_joint = self._body, self._reset_joint_state
        for j, (a, v) in enumerate(zip(sim_q, sim_qd)):
            reset_joint(body, j, a, v)
        self._read_state()

    def _sample_initial_state(self):
        noise = self.np_random.uniform(-self.init_noise, self.init_noise, size=10)
        return self.gait.q0 + noise[:5], self.gait.qd0 + noise[5:]

    def _swing_foot_height(self, q) -> float:
        """Height of the lowest point of the swing foot's sphere when the stance foot rests at PENETRATION."""
        r = FOOT_RADIUS
        _, z_sw = self.model.swing_foot_position(q)
        bc = float(q[0] + q[1] + q[2] - q[3] - q[4])
        return z_sw - PENETRATION + r * (math.cos(bc) - math.cos(float(q[0])))

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._reason: str | None = None
        self._steps_done = 0
        self._t_step0 = 0.0
        self._sim_steps = 0
        self._lengths: tuple[float, ...] = ()
        self._durations: tuple[float, ...] = ()
        self._rmse: tuple[float, ...] = ()
        self._poincare: tuple[float, ...] = ()
        self._sum_y2 = 0.0
        self._samples = 0
        self._violations = 0
        self._cost_violations = 0
        self._forces = ((0.0, 0.0), (0.0, 0.0))
        self._new_step = False
        self._impact_pending = False
        obs, info = super().reset(seed=seed, options=options)
        return obs, info

    def _start_stance(self) -> None:
        """Remember where the stance foot landed (for the slip measure)."""
        x, _, psi = self._foot(self._q, self._stance)
        self._foot0 = (x, psi)

    def _true_impact(self) -> Biped5Impact:
        """The simulated robot's impact map (``mass_scale`` applied), built once per scale."""
        if self._impact is None or self._impact[0] != self.mass_scale:
            self._impact = (self.mass_scale, Biped5Impact(mass_scale=self.mass_scale))
        return self._impact[1]

    def _contacts(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(F_x, F_z, |F_t|) [N] of the ground on leg a's and on leg b's foot, each summed over its contact
        points (one PyBullet query for both feet, in PyBullet's order of the points)."""
        forces = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        for c in self._contact_points(bodyA=self._body, bodyB=self._ground):
            link = c[3]
            if link == KNEE_A:
                k = 0
            elif link == KNEE_B:
                k = 3
            else:  # no other link has a collision shape
                continue
            n, fn, f1, d1, f2, d2 = c[7], c[9], c[10], c[11], c[12], c[13]
            forces[k] += fn * n[0] + f1 * d1[0] + f2 * d2[0]
            forces[k + 1] += fn * n[2] + f1 * d1[2] + f2 * d2[2]
            forces[k + 2] += math.hypot(f1, f2)
        return (forces[0], forces[1], forces[2]), (forces[3], forces[4], forces[5])

    def _physics_step(self, q_prev, qd_prev) -> bool:
        """Contacts, touchdown and the falls of one physics step; True when the episode ends here."""
        self._sim_steps += 1
        if not self._state_is_finite():
            self._reason = "nan"
            return True
        q = self._q
        if self._impact_pending:  # the impact of the last touchdown has resolved (see _touchdown)
            self._impact_pending = False
            if self._steps_done >= self.target_steps:
                self._reason = "walked"
                return True
        st, sw = self._stance, 1 - self._stance
        feet = self._contacts()
        fs, fw = feet[st], feet[sw]
        self._forces = ((fs[0], fs[1]), (fw[0], fw[1]))
        x_st, _, psi_st = self._foot(q, st)
        x_sw, _, _ = self._foot(q, sw)
        t_step = self._sim_steps * self.time_step - self._t_step0
        if fw[1] > 0.0:
            if x_sw - x_st >= MIN_STEP_FRACTION * self._ell:
                self._touchdown(x_sw - x_st, t_step, q_prev, qd_prev)
                self._forces = self._forces[::-1]  # relabelled: the foot that landed is the stance foot
                return False
            if t_step > GRACE_FRACTION * self._T:
                self._reason = "scuff"
                return True
        if fs[1] <= 0.0 or fs[2] >= SLIDING * self.friction * fs[1]:
            self._violations += 1
        x0, psi0 = self._foot0
        if abs(x_st - x0 + FOOT_RADIUS * (psi_st - psi0)) > SLIP_TOL:
            self._reason = "slip"
            return True
        if self._fallen(q):
            self._reason = "fell"
            return True
        return False

    def _fallen(self, q) -> bool:
        z_hip = q[ROOT_Z]
        if z_hip < self._hip_min or abs(q[PITCH]) > TORSO_MAX:
            return True
        for hip, _ in LEGS:
            if z_hip - self._Lt * math.cos(q[PITCH] - q[hip]) < 0.0:
                return True
        return False

    def _touchdown(self, length: float, duration: float, q_minus, qd_minus) -> None:
        """Relabel the legs: the swing foot, now on the ground, becomes the stance foot.

        The Poincaré error is taken at the pre-impact state (q_minus, qd_minus: before the physics step of
        first contact) through the rigid impact map of the simulated robot (``biped5_impact``): PyBullet's
        contact solver spreads the impulse over two physics steps (a small part at first contact), and
        the controller's torques move the light legs by ~1 rad/s per millisecond meanwhile, so the
        simulated velocities right after the contact do not measure the impact.
        """
        q, qd = self.pinned(q_minus, qd_minus)
        q_plus, qd_plus = self._true_impact().reset_map(q, qd)
        gait = self.gait
        error = float(np.sum((q_plus - gait.q0) ** 2) + np.sum((qd_plus - gait.qd0) ** 2))
        self._poincare += (math.sqrt(error),)
        self._steps_done += 1
        self._lengths += (length,)
        self._durations += (duration,)
        self._rmse += (math.sqrt(self._sum_y2 / max(4 * self._samples, 1)),)
        self._sum_y2, self._samples = 0.0, 0
        self._t_step0 = self._sim_steps * self.time_step
        self._set_stance(1 - self._stance)
        self._start_stance()
        self._new_step = True
        self._impact_pending = True  # "walked" waits for the next physics step: the impact resolves there

    def _evaluate(self, u: list[float], hits: np.ndarray):
        if self._sim_steps == 0:
            self._start_stance()
        reason = self._reason
        q, qd = self.pinned(self._q, self._qd)
        t_step = self._sim_steps * self.time_step - self._t_step0
        if reason == "nan":
            y = dy = [0.0] * 4
            tau = math.nan
            reward_tracking = 0.0
        else:
            y, dy = self._outputs.errors(0.0, q, qd)
            tau = self._outputs.tau(0.0, q)
            y2 = y[0] * y[0] + y[1] * y[1] + y[2] * y[2] + y[3] * y[3]
            self._sum_y2 += y2
            self._samples += 1
            reward_tracking = math.exp(-y2 / (TRACKING_SCALE * TRACKING_SCALE))
        obs = np.array(q + qd + y + dy + [t_step / self._T])
        if reason == "nan":
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        reward_ctrl = -CTRL_WEIGHT * sum(v * v * w for v, w in zip(u, self._inv_umax2))
        reward_step = STEP_BONUS if self._new_step else 0.0
        self._new_step = False
        x_st, z_st, psi_st = self._foot(self._q, self._stance)
        x0, psi0 = self._foot0
        (f1, f2), (f3, f4) = self._forces
        sim_q, sim_qd = self._q, self._qd
        extra = [*y, *dy, sim_q[0], sim_q[1], sim_qd[0], sim_qd[1], x_st, z_st, f1, f2, f3, f4]
        info, v = self._base_info(u, hits, extra)  # v: views into one fresh array
        info.update({
            "termination_reason": reason,
            "error": v[:4],
            "error_rate": v[4:8],
            "tau": tau,
            "t_step": t_step,
            "stance_leg": self._stance,
            "steps_completed": self._steps_done,
            "hip_position": v[8:10],
            "hip_velocity": v[10:12],
            "stance_foot": v[12:14],
            "slip": x_st - x0 + FOOT_RADIUS * (psi_st - psi0),
            "contact_forces": v[14:18].reshape(2, 2),
            "contact_violations": self._violations,
            "step_lengths": self._lengths,
            "step_durations": self._durations,
            "step_rmse": self._rmse,
            "poincare_errors": self._poincare,
            "reward_tracking": reward_tracking,
            "reward_ctrl": reward_ctrl,
            "reward_step": reward_step,
        })  # fmt: skip
        info["is_success"] = self.is_success(info)
        reward = reward_tracking + reward_ctrl + reward_step
        return obs, reward, reason is not None, reason, info

    # ------------------------------------------------------------------ rendering
    def _add_scenery(self) -> None:
        """The ground plane has its own visual shape."""

    def _camera_target(self):
        return (self._q[ROOT_X], 0.0, 0.35)

"""The PyBullet base environment every pdqp_gym env stands on.

It owns one PyBullet physics client (``DIRECT``, or ``GUI`` for ``render_mode="human"``),
passes it on every call and disconnects it in :meth:`close`. It applies the true mass scale
(every link's mass and inertia tensor × ``mass_scale``) to the simulation only, steps the
physics at ``1 / time_step`` Hz with the action held for ``frame_skip`` steps, validates and
clips actions, and leaves observation, reward and termination to the task subclass.

The step loop is written for throughput: one env step with a 2-joint robot costs a few µs on
top of PyBullet (benchmarks/env_throughput.py).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pybullet as p
from gymnasium import spaces

from pdqp_gym import models
from pdqp_gym._assets import urdf_path

MassScale = float | tuple[float, float]

POSITION_BOUND = 1e3
"""|q| bound [m or rad]: the URDFs' joint limits (far outside any episode; terminations come first)."""
VELOCITY_BOUND = 1e4
"""|q̇| bound [m/s or rad/s]: the simulation's maximum joint velocity (``maxJointVelocity``)."""

_set_motors = p.setJointMotorControlArray
_step_simulation = p.stepSimulation
_get_joint_states = p.getJointStates
_TORQUE_CONTROL = p.TORQUE_CONTROL


def parse_mass_scale(mass_scale: Any) -> tuple[float, float]:
    """``(low, high)`` from a float or a ``(low, high)`` pair; ``ValueError`` unless 0 < low ≤ high."""
    if isinstance(mass_scale, (int, float, np.floating, np.integer)) and not isinstance(mass_scale, bool):
        low = high = float(mass_scale)
    else:
        try:
            low, high = (float(v) for v in mass_scale)
        except (TypeError, ValueError):
            raise ValueError(
                f"mass_scale must be a float or a (low, high) pair, got {mass_scale!r}"
            ) from None
    if not (math.isfinite(low) and math.isfinite(high)) or low <= 0.0:
        raise ValueError(f"mass_scale must be > 0 and finite, got {mass_scale!r}")
    if low > high:
        raise ValueError(f"mass_scale range must have low <= high, got {mass_scale!r}")
    return low, high


class PyBulletRobotEnv(gym.Env[np.ndarray, np.ndarray]):
    """Shared machinery of the PyBullet robot envs (see the task classes for the documentation).

    Subclasses set ``robot`` and implement :meth:`_sample_initial_state` and :meth:`_evaluate`. A task
    that simulates another description of the robot than its nominal model's (a floating base, feet
    with collision shapes) names it in ``urdf`` and maps the simulated state to the model's itself.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 1000}
    robot: ClassVar[str]
    urdf: ClassVar[str | None] = None
    """The simulated robot's ``urdf/<name>.urdf`` (default: the nominal model's, ``robot``)."""
    camera: ClassVar[dict[str, Any]] = {"distance": 3.0, "yaw": 0.0, "pitch": -10.0, "target": (0, 0, 0.5)}
    ground_height: ClassVar[float] = 0.0
    checks_physics_steps: ClassVar[bool] = False
    """Whether the task inspects every physics step (:meth:`_physics_step`), not only the env step's end."""

    def __init__(
        self,
        *,
        mass_scale: MassScale = 1.0,
        frame_skip: int = 1,
        time_step: float = 1e-3,
        horizon: float = 10.0,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
    ) -> None:
        self._mass_range = parse_mass_scale(mass_scale)
        if isinstance(frame_skip, bool) or int(frame_skip) != frame_skip or frame_skip < 1:
            raise ValueError(f"frame_skip must be an integer >= 1, got {frame_skip!r}")
        if not (math.isfinite(time_step) and time_step > 0):
            raise ValueError(f"time_step must be > 0 [s], got {time_step!r}")
        if not (math.isfinite(horizon) and horizon > 0):
            raise ValueError(f"horizon must be > 0 [s], got {horizon!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None")
        self.frame_skip = int(frame_skip)
        self.time_step = float(time_step)
        self.control_dt = self.time_step * self.frame_skip
        self.horizon = float(horizon)
        self.max_steps = int(math.ceil(self.horizon / self.control_dt - 1e-9))
        self.render_mode = render_mode
        self.render_width, self.render_height = int(render_width), int(render_height)
        self.metadata = {**type(self).metadata, "render_fps": int(round(1.0 / self.control_dt))}

        # Nominal model: kinematics and limits for the task; never the simulated dynamics.
        self.model = models.load(self.robot)
        self.n, self.m = self.model.n, self.model.m
        self.u_max = self.model.u_max.copy()
        self._u_max = self.u_max.tolist()
        self._action_shape = (self.m,)
        self.action_space = spaces.Box(-self.u_max, self.u_max, dtype=np.float64)

        self._cid = -1
        if render_mode == "human" and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            # PyBullet's GUI would terminate the whole process without a display.
            raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set); use 'rgb_array'")
        self._cid = p.connect(p.GUI if render_mode == "human" else p.DIRECT)
        if self._cid < 0:
            raise RuntimeError("could not connect to a PyBullet physics server")
        cid = self._cid
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0.0, 0.0, -models.GRAVITY, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=self.time_step, numSubSteps=0, physicsClientId=cid)
        self._body = p.loadURDF(
            str(urdf_path(self.urdf or self.robot)),
            useFixedBase=True,
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=cid,
        )
        self._joints = list(range(p.getNumJoints(self._body, physicsClientId=cid)))
        if self.urdf is None and len(self._joints) != self.n:
            raise RuntimeError(f"{self.robot}: PyBullet has {len(self._joints)} joints, model has {self.n}")
        self._actuated = list(self.model.actuated)
        self._links = [-1, *self._joints]
        for link in self._links:
            p.changeDynamics(
                self._body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                maxJointVelocity=VELOCITY_BOUND, physicsClientId=cid,
            )  # fmt: skip
        # Default velocity motors off, so that TORQUE_CONTROL alone drives the joints.
        p.setJointMotorControlArray(
            self._body,
            self._joints,
            p.VELOCITY_CONTROL,
            forces=[0.0] * len(self._joints),
            physicsClientId=cid,
        )
        self._nominal_inertia = {
            link: p.getDynamicsInfo(self._body, link, physicsClientId=cid)[:3:2] for link in self._links
        }
        self._applied_scale = 1.0
        self.mass_scale = self._mass_range[0]
        if render_mode is not None:
            self._add_scenery()

        # One flag array per pattern of joints at their limits, copied at each step (a copy is
        # cheaper than building from a list; every step still returns its own array).
        self._hit_patterns = [
            np.array([bool(pattern >> j & 1) for j in range(self.m)]) for pattern in range(2**self.m)
        ]
        self._steps = 0
        self._q: list[float] = [0.0] * len(self._joints)
        self._qd: list[float] = [0.0] * len(self._joints)

    # ------------------------------------------------------------------ simulation helpers
    def _set_mass_scale(self, scale: float) -> None:
        """Multiply every link's nominal mass and inertia by ``scale`` in the simulation."""
        if scale == self._applied_scale:
            return
        for link, (mass, inertia) in self._nominal_inertia.items():
            p.changeDynamics(
                self._body, link, mass=mass * scale,
                localInertiaDiagonal=[v * scale for v in inertia], physicsClientId=self._cid,
            )  # fmt: skip
        self._applied_scale = scale

    def _set_state(self, q: Sequence[float], qd: Sequence[float]) -> None:
        for j, qj, vj in zip(self._joints, q, qd):
            p.resetJointState(self._body, j, float(qj), float(vj), physicsClientId=self._cid)
        self._read_state()

    def _read_state(self) -> None:
        states = p.getJointStates(self._body, self._joints, physicsClientId=self._cid)
        self._q = [s[0] for s in states]
        self._qd = [s[1] for s in states]

    def mass_matrix(self, q: Sequence[float] | None = None) -> np.ndarray:
        """The simulator's own mass matrix at ``q`` (default: the current state), PyBullet
        calculateMassMatrix."""
        q = self._q if q is None else [float(v) for v in q]
        return np.array(p.calculateMassMatrix(self._body, list(q), physicsClientId=self._cid))

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """The simulator's inverse dynamics (PyBullet calculateInverseDynamics)."""
        return np.array(
            p.calculateInverseDynamics(
                self._body, [float(v) for v in q], [float(v) for v in qd], [float(v) for v in qdd],
                physicsClientId=self._cid,
            )
        )  # fmt: skip

    @property
    def t(self) -> float:
        """Simulated time since reset [s]."""
        return self._steps * self.control_dt

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(q, q̇)`` of the simulated robot."""
        return np.array(self._q), np.array(self._qd)

    # ------------------------------------------------------------------ action checking
    def _check_action(self, action: Any) -> tuple[list[float], np.ndarray]:
        """Validated, clipped torques and per-joint limit-hit flags; raises before touching the sim."""
        if type(action) is np.ndarray and action.shape == self._action_shape:
            raw = action.tolist()
        else:
            try:
                arr = np.asarray(action, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(
                    f"Action must be an array of {self.m} torques, got {type(action).__name__}"
                ) from None
            if arr.shape != self._action_shape:
                raise ValueError(
                    f"Action dimension mismatch. Expected {self._action_shape}, found {arr.shape}"
                )
            raw = arr.tolist()
        u = []
        pattern = 0
        bit = 1
        for v, lim in zip(raw, self._u_max):
            if -lim < v < lim:  # the common case; NaN fails every comparison
                u.append(v)
            elif lim <= v < math.inf:
                u.append(lim)
                pattern |= bit
            elif -math.inf < v <= -lim:
                u.append(-lim)
                pattern |= bit
            else:
                raise ValueError(f"Action must be finite, got {raw} (NaN or inf)")
            bit <<= 1
        return u, self._hit_patterns[pattern].copy()

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        low, high = self._mass_range
        scale = float(options.pop("mass_scale", low if low == high else self.np_random.uniform(low, high)))
        self.mass_scale = parse_mass_scale(scale)[0]
        self._set_mass_scale(self.mass_scale)
        if "initial_state" in options:
            x0 = np.asarray(options.pop("initial_state"), dtype=np.float64)
            if x0.shape != (2 * self.n,) or not np.all(np.isfinite(x0)):
                raise ValueError(
                    f"options['initial_state'] must be {2 * self.n} finite numbers (q, qd), got {x0.shape}"
                )
            q0, qd0 = x0[: self.n], x0[self.n :]
        else:
            q0, qd0 = self._sample_initial_state()
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; valid: initial_state, mass_scale")
        self._steps = 0
        self._set_state(q0, qd0)
        obs, _, _, _, info = self._evaluate([0.0] * self.m, self._hit_patterns[0].copy())
        return obs, info

    def step(self, action):
        u, hits = self._check_action(action)
        body, act, cid, joints = self._body, self._actuated, self._cid, self._joints
        if self.checks_physics_steps:
            for _ in range(self.frame_skip):
                q_prev, qd_prev = self._q, self._qd
                _set_motors(body, act, _TORQUE_CONTROL, forces=u, physicsClientId=cid)
                _step_simulation(physicsClientId=cid)
                states = _get_joint_states(body, joints, physicsClientId=cid)
                self._q = [s[0] for s in states]
                self._qd = [s[1] for s in states]
                if self._physics_step(q_prev, qd_prev):
                    break
        else:
            for _ in range(self.frame_skip):
                _set_motors(body, act, _TORQUE_CONTROL, forces=u, physicsClientId=cid)
                _step_simulation(physicsClientId=cid)
            states = _get_joint_states(body, joints, physicsClientId=cid)
            self._q = [s[0] for s in states]
            self._qd = [s[1] for s in states]
        self._steps += 1
        obs, reward, terminated, reason, info = self._evaluate(u, hits)
        truncated = not terminated and self._steps >= self.max_steps
        if truncated:
            info["termination_reason"] = "time_limit"
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _base_info(
        self,
        u: list[float],
        hits: np.ndarray,
        extra: list[float],
        q: list[float] | None = None,
        qd: list[float] | None = None,
    ) -> tuple[dict[str, Any], np.ndarray]:
        """The info every env reports, plus a vector of ``extra`` floats for the task.

        ``q``, ``qd``: the model's coordinates when they are not the simulated joints' (a floating base).
        All per-step vectors are views into one fresh array (one allocation per step instead
        of five); none of them is shared with the observation or with the next step.
        """
        n, m = self.n, self.m
        buf = np.array((self._q if q is None else q) + (self._qd if qd is None else qd) + u + extra)
        info = {
            "t": self._steps * self.control_dt,
            "q": buf[:n],
            "qd": buf[n : 2 * n],
            "torque": buf[2 * n : 2 * n + m],
            "limit_hit": hits,
            "mass_scale": self.mass_scale,
            "termination_reason": None,
        }
        return info, buf[2 * n + m :]

    def _state_is_finite(self) -> bool:
        # inf − inf and NaN both propagate to a non-finite sum; one isfinite call per step.
        return math.isfinite(sum(self._q) + sum(self._qd))

    # ------------------------------------------------------------------ task hooks
    def _sample_initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _physics_step(self, q_prev: list[float], qd_prev: list[float]) -> bool:
        """Called after every physics step when ``checks_physics_steps``, with the state before it;
        True ends the env step there (the episode ends: the task records why)."""
        raise NotImplementedError

    def _evaluate(self, u: list[float], hits: np.ndarray):
        """``(obs, reward, terminated, termination_reason, info)`` for the current state."""
        raise NotImplementedError

    # ------------------------------------------------------------------ rendering
    def _add_scenery(self) -> None:
        """Visual-only ground (no collision shape: it cannot touch the dynamics)."""
        shape = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[20, 2, 0.005], rgbaColor=[0.85, 0.85, 0.8, 1], physicsClientId=self._cid
        )
        p.createMultiBody(baseMass=0, baseVisualShapeIndex=shape,
                          basePosition=[0, 0, self.ground_height - 0.005],
                          physicsClientId=self._cid)  # fmt: skip

    def _camera_target(self) -> tuple[float, float, float]:
        return tuple(self.camera["target"])

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            return None
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=self._camera_target(), distance=self.camera["distance"],
            yaw=self.camera["yaw"], pitch=self.camera["pitch"], roll=0, upAxisIndex=2,
            physicsClientId=self._cid,
        )  # fmt: skip
        proj = p.computeProjectionMatrixFOV(
            fov=50, aspect=self.render_width / self.render_height, nearVal=0.05, farVal=50,
            physicsClientId=self._cid,
        )  # fmt: skip
        _, _, rgba, _, _ = p.getCameraImage(
            self.render_width, self.render_height, viewMatrix=view, projectionMatrix=proj,
            renderer=p.ER_TINY_RENDERER, physicsClientId=self._cid,
        )  # fmt: skip
        frame = np.asarray(rgba, dtype=np.uint8).reshape(self.render_height, self.render_width, 4)
        return frame[:, :, :3].copy()

    def close(self) -> None:
        if getattr(self, "_cid", -1) >= 0:
            try:
                if p.isConnected(physicsClientId=self._cid):
                    p.disconnect(physicsClientId=self._cid)
            finally:
                self._cid = -1

    def __del__(self) -> None:  # a forgotten close() must not leak a physics server
        try:
            self.close()
        except Exception:
            pass

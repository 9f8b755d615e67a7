"""The PyBullet base environment every pdqp_gym env stands on.

It owns one PyBullet physics client (``DIRECT``, or ``GUI`` for ``render_mode="human"``), a
:class:`~pdqp_gym.envs.bullet.BulletClient` that passes its id on every call, and disconnects it
in :meth:`close`. It applies the true mass scale
(every link's mass and inertia tensor × ``mass_scale``) to the simulation only, steps the
physics at ``1 / time_step`` Hz with the action held for ``frame_skip`` steps, validates and
clips actions, and leaves observation, reward and termination to the task subclass.

Every env also takes ``model_error`` (a :class:`pdqp_gym.model_error.ModelError`: per-link inertial
errors, joint friction, motor strength, latency, payload; drawn from ``np_random`` at each reset,
applied to the simulation only by :class:`pdqp_gym.envs.true_robot.TrueRobot`, the drawn parameters in
``info["model_error"]`` at reset) and ``joint_range`` (the safe ranges of ``info["cost_joint_range"]``);
every step reports the safety cost ``info["cost"]`` ≥ 0 and its terms (:mod:`pdqp_gym.envs.cost`). With
a model error, ``info["torque"]`` is the command (after clipping) and ``info["applied_torque"]`` what the
motors delivered (strength, latency, viscous friction). :meth:`set_external_force` lets the disturbance
wrappers (``pdqp_gym.wrappers.disturbances``) push a link at every physics step.

The facts of a task live on its class (as panda-gym's ``Task.is_success``), so that nothing
outside ``pdqp_gym.envs`` branches on a robot's name:

- ``success_reasons``: the termination reasons that count as the task done; :meth:`is_success`;
- ``error_scale``: σ [units of ``info["error"]``] of the tracking reward exp(−|e|²/σ²) that
  learning on the task uses (``pdqp_gym.wrappers.ResidualPDQP``'s default);
- ``residual_scales``: the divisors of the residual agents' observation, and
  :meth:`residual_features`, the task's own entries of it;
- ``reference`` (an instance attribute): what the controllers track (``pdqp_gym.baselines.make``
  reads it): a ``JointReference``, or the biped's gait.

The step loop is written for throughput: one env step with a 2-joint robot costs a few µs on
top of PyBullet (benchmarks/env_throughput.py).

An env pickles (and ``copy.deepcopy``-s) into an independent copy with its own physics client: the
copy is built again from the same constructor arguments, and the episode so far is replayed, the
reset with the generator's state and then every applied torque. PyBullet is deterministic, so the
copy's state is bit for bit the original's (contacts included) and both step identically from there.
Replaying costs as much as the steps since the reset. A closed env, or one whose server died, is refused.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pybullet as p
from gymnasium import spaces

from pdqp_gym import models
from pdqp_gym._assets import urdf_path
from pdqp_gym.envs import cost as safety_cost
from pdqp_gym.envs.bullet import BulletClient, PhysicsServerLost
from pdqp_gym.envs.true_robot import TrueRobot
from pdqp_gym.model_error import ModelError
from pdqp_gym.models import POSITION_BOUND, VELOCITY_BOUND

MassScale = float | tuple[float, float]

__all__ = ["POSITION_BOUND", "VELOCITY_BOUND", "MassScale", "ObservationScales", "PhysicsServerLost",
           "PyBulletRobotEnv", "real_action"]  # fmt: skip

_TORQUE_CONTROL = p.TORQUE_CONTROL
_F64 = np.dtype(np.float64)
_REAL_KINDS = "biuf"
"""numpy dtype kinds an action may have: bool, signed and unsigned integers, floats."""


def real_action(action: Any, m: int, what: str) -> np.ndarray:
    """``action`` as a float64 array of shape (m,), or one ``ValueError`` that says what is wrong.

    ``what`` names the entries in the message (``"torques"``, ``"values in [-1, 1]"``). Complex
    numbers are refused (their imaginary part would be dropped), and so are object and string arrays
    (their entries are not numbers numpy can check). NaN and inf pass here; the caller refuses them.
    """
    try:
        arr = np.asarray(action)
    except (TypeError, ValueError):  # a ragged list
        raise ValueError(f"Action must be an array of {m} {what}, got {type(action).__name__}") from None
    if arr.dtype.kind not in _REAL_KINDS:
        lost = " (complex: the imaginary part would be lost)" if arr.dtype.kind == "c" else ""
        raise ValueError(f"Action must be an array of {m} real {what}, got dtype {arr.dtype}{lost}; "
                         f"pass np.asarray(action, dtype=np.float64)")  # fmt: skip
    if arr.shape != (m,):
        raise ValueError(f"Action dimension mismatch. Expected ({m},), found {arr.shape}")
    return arr.astype(_F64, copy=False)


def _pair(value: Any, name: str) -> tuple[float, float]:
    """``(low, high)`` from a float or a ``(low, high)`` pair, unchecked; ``ValueError`` for anything else."""
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        return float(value), float(value)
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a float or a (low, high) pair, got {value!r}") from None
    return low, high


def parse_range(value: Any, name: str, *, zero_allowed: bool = False) -> tuple[float, float]:
    """``(low, high)`` from a float or a ``(low, high)`` pair; ``ValueError`` (naming ``name``) unless
    0 < low ≤ high < ∞ (0 ≤ low with ``zero_allowed``)."""
    low, high = _pair(value, name)
    if not (math.isfinite(low) and math.isfinite(high)) or low < 0.0 or (low == 0.0 and not zero_allowed):
        raise ValueError(f"{name} must be {'>=' if zero_allowed else '>'} 0 and finite, got {value!r}")
    if low > high:
        raise ValueError(f"{name} range must have low <= high, got {value!r}")
    return low, high


def parse_mass_scale(mass_scale: Any) -> tuple[float, float]:
    """``(low, high)`` from a float or a ``(low, high)`` pair; ``ValueError`` unless both lie in
    :data:`pdqp_gym.models.MASS_SCALE_RANGE` and low ≤ high."""
    low, high = _pair(mass_scale, "mass_scale")
    lo, hi = models.MASS_SCALE_RANGE
    if not (lo <= low <= hi and lo <= high <= hi):  # NaN fails too
        raise ValueError(f"mass_scale must lie in [{lo:g}, {hi:g}] (a multiple of the nominal mass), "
                         f"got {mass_scale!r}")  # fmt: skip
    if low > high:
        raise ValueError(f"mass_scale range must have low <= high, got {mass_scale!r}")
    return low, high


def _closed_error(during: str) -> gym.error.ClosedEnvironmentError:
    return gym.error.ClosedEnvironmentError(
        f"{during} after close(): this env's PyBullet physics server is disconnected; make a new env"
    )


def _closed_call(*args: Any, **kwargs: Any) -> Any:
    """What a closed env's step loop calls: a PyBullet error, turned into ``ClosedEnvironmentError``."""
    raise p.error("Not connected to physics server.")


@dataclass(frozen=True)
class ObservationScales:
    """Divisors of the residual agents' observation entries, in the units of each quantity
    (``pdqp_gym.wrappers.observation`` lists the entries)."""

    q: float = 1.0
    qd: float = 2.0
    error: float = 0.2
    error_rate: float = 1.0
    ref_acc: float = 3.0
    ref_pos: float = 0.5
    ref_vel: float = 2.0

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


class PyBulletRobotEnv(gym.Env[np.ndarray, np.ndarray]):
    """Shared machinery of the PyBullet robot envs (see the task classes for the documentation).

    Subclasses set ``robot`` and the task facts (module docstring), set ``self.reference`` and
    implement :meth:`_sample_initial_state` and :meth:`_evaluate`. Two optional hooks:

    - a task that simulates another description of the robot than its nominal model's (a floating
      base, feet with collision shapes) names it in ``urdf`` and maps the simulated state to the
      model's coordinates in :meth:`_model_state`;
    - a task that judges every physics step, not only the state at the end of the env step,
      defines ``_physics_step(q_prev, qd_prev) -> bool`` (see :attr:`_physics_step`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 1000}
    robot: ClassVar[str]
    urdf: ClassVar[str | None] = None
    """The simulated robot's ``urdf/<name>.urdf`` (default: the nominal model's, ``robot``)."""
    camera: ClassVar[dict[str, Any]] = {"distance": 3.0, "yaw": 0.0, "pitch": -10.0, "target": (0, 0, 0.5)}
    ground_height: ClassVar[float] = 0.0
    success_reasons: ClassVar[tuple[str, ...]] = ("time_limit",)
    """Termination reasons that count as the task done."""
    error_scale: ClassVar[float] = 0.2
    """σ of the learning tracking reward exp(−|e|²/σ²) [units of ``info["error"]``]."""
    residual_scales: ClassVar[ObservationScales] = ObservationScales()
    """Divisors of the residual agents' observation."""
    lists_shipped_agents: ClassVar[bool] = True
    """Whether evaluation lists the shipped learned agents on this env by default (False where they
    were trained on another task)."""
    reference: Any
    """What the controllers track (set by the task's constructor)."""
    motor_joints: ClassVar[tuple[int, ...] | None] = None
    """PyBullet joint indices of the motors (default: the nominal model's actuated coordinates); a task
    whose action's joints change (the walk's relabelled legs) lists them all."""
    payload_link: ClassVar[str | None] = None
    """The link that carries ``model_error``'s payload (None: the robot carries none)."""
    disturbance_link: ClassVar[str | None] = None
    """The link that ``pdqp_gym.wrappers.disturbances`` pushes unless told another."""
    default_joint_range: ClassVar[tuple[tuple[float, float], ...] | None] = None
    """The joints' safe ranges [m or rad] in the model's coordinates, for ``info["cost_joint_range"]``
    (None: ± ``POSITION_BOUND``, never left)."""
    _physics_step: ClassVar[Callable[..., bool] | None] = None
    """The per-physics-step hook, None unless a task defines it as a method
    ``_physics_step(q_prev, qd_prev) -> bool``: called after every physics step of :meth:`step` with the
    state before it (``self._q``, ``self._qd`` hold the state after it); True ends the env step there
    (the episode ends: the task records why and reports it in :meth:`_evaluate`)."""

    def __new__(cls, *args: Any, **kwargs: Any):
        env = super().__new__(cls)
        env._init_arguments = (args, dict(kwargs))  # what __setstate__ builds the copy from
        return env

    def __init__(
        self,
        *,
        mass_scale: MassScale = 1.0,
        model_error: ModelError | dict[str, Any] | None = None,
        joint_range: Sequence[Sequence[float]] | None = None,
        frame_skip: int = 1,
        time_step: float = 1e-3,
        horizon: float = 10.0,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
    ) -> None:
        self._mass_range = parse_mass_scale(mass_scale)
        self.model_error = ModelError.coerce(model_error)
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

        self.client: BulletClient | None = None
        if render_mode == "human" and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            # PyBullet's GUI would terminate the whole process without a display.
            raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set); use 'rgb_array'")
        client = self.client = BulletClient(p.GUI if render_mode == "human" else p.DIRECT)
        client.resetSimulation()
        client.setGravity(0.0, 0.0, -models.GRAVITY)
        client.setPhysicsEngineParameter(fixedTimeStep=self.time_step, numSubSteps=0)
        self._urdf_file = urdf_path(self.urdf or self.robot)
        self._body = self._load_body(str(self._urdf_file))
        if self.urdf is None:
            # The model's joints by name, in the model's order; fixed joints (a hand, frames) stay links.
            names = {client.getJointInfo(self._body, j)[1].decode(): j
                     for j in range(client.getNumJoints(self._body))}  # fmt: skip
            missing = [name for name in self.model.joint_names if name not in names]
            if missing:
                raise RuntimeError(f"{self.robot}: PyBullet's URDF has no joint {missing[0]!r} of the model")
            self._joints = [names[name] for name in self.model.joint_names]
            self._actuated = [self._joints[i] for i in self.model.actuated]
            self._links = [-1, *sorted(names.values())]
        else:  # another description of the robot: every joint simulated, the task maps them to the model's
            self._joints = list(range(client.getNumJoints(self._body)))
            self._actuated = list(self.model.actuated)
            self._links = [-1, *self._joints]
        self._nominal_inertia = {link: client.getDynamicsInfo(self._body, link)[:3:2] for link in self._links}
        self._link_index = {client.getJointInfo(self._body, j)[12].decode(): j for j in self._links[1:]}
        motors = list(self.motor_joints) if self.motor_joints is not None else self._actuated
        self.joint_range = safety_cost.joint_ranges(self, joint_range)
        self._bounded_joints = [
            (i, low, high)
            for i, (low, high) in enumerate(self.joint_range.tolist())
            if low > -POSITION_BOUND or high < POSITION_BOUND
        ]
        self._true_robot = TrueRobot(self, motors)
        self._true_robot.check(self.model_error, self.payload_link)
        # The step loop's calls, bound to this client once.
        self._set_motors = client.setJointMotorControlArray
        self._step_simulation = client.stepSimulation
        self._get_joint_states = client.getJointStates
        self._reset_joint_state = client.resetJointState
        self._applied_scale: float | None = 1.0
        self._error_steps = False
        self._checked_error: ModelError | None = None
        self._nominal_error = True
        self._external: tuple[int, list[float]] | None = None
        self.true_parameters: dict[str, Any] | None = None
        """The true parameters of the episode (``info["model_error"]`` at reset; None without a
        ``model_error``)."""
        self.mass_scale = self._mass_range[0]
        if render_mode is not None:
            self._add_scenery()

        # One flag array per pattern of joints at their limits, copied at each step (a copy is
        # cheaper than building from a list; every step still returns its own array).
        self._hit_patterns = [
            np.array([bool(pattern >> j & 1) for j in range(self.m)]) for pattern in range(2**self.m)
        ]
        self._hit_counts = [float(bin(pattern).count("1")) for pattern in range(2**self.m)]
        self._hit_count = 0.0
        self._steps = 0
        self._q: list[float] = [0.0] * len(self._joints)
        self._qd: list[float] = [0.0] * len(self._joints)
        self._episode: tuple[Any, ...] | None = None
        """``(generator state, options)`` of the last reset (None before the first), for pickling."""
        self._applied: list[list[float]] = []
        """The torques applied since the last reset, for pickling."""

    # ------------------------------------------------------------------ simulation helpers
    def _load_body(self, path: str) -> int:
        """Load the simulated robot from ``path`` and set it up for torque control; its body id."""
        client = self.client
        body = client.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
        for link in range(-1, client.getNumJoints(body)):
            client.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                                  maxJointVelocity=VELOCITY_BOUND)  # fmt: skip
        # Default velocity motors off, so that TORQUE_CONTROL alone drives the joints.
        joints = list(range(client.getNumJoints(body)))
        client.setJointMotorControlArray(body, joints, p.VELOCITY_CONTROL, forces=[0.0] * len(joints))
        return body

    def _body_reloaded(self) -> None:
        """Hook: the simulated body was reloaded (another centre of mass); a task restores its own
        settings of the body here (the walk's foot friction)."""

    def _set_mass_scale(self, scale: float) -> None:
        """Multiply every link's nominal mass and inertia by ``scale`` in the simulation."""
        if scale == self._applied_scale:
            return
        for link, (mass, inertia) in self._nominal_inertia.items():
            self.client.changeDynamics(self._body, link, mass=mass * scale,
                                       localInertiaDiagonal=[v * scale for v in inertia])  # fmt: skip
        self._applied_scale = scale

    def _set_state(self, q: Sequence[float], qd: Sequence[float]) -> None:
        body, reset_joint = self._body, self._reset_joint_state
        for j, qj, vj in zip(self._joints, q, qd):
            reset_joint(body, j, float(qj), float(vj))
        self._read_state()

    def _read_state(self) -> None:
        states = self._get_joint_states(self._body, self._joints)
        self._q = [s[0] for s in states]
        self._qd = [s[1] for s in states]

    def mass_matrix(self, q: Sequence[float] | None = None) -> np.ndarray:
        """The simulator's own mass matrix at ``q`` (default: the current state), PyBullet
        calculateMassMatrix."""
        q = self._q if q is None else [float(v) for v in q]
        return np.array(self._live_client("mass_matrix()").calculateMassMatrix(self._body, list(q)))

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """The simulator's inverse dynamics (PyBullet calculateInverseDynamics)."""
        return np.array(self._live_client("inverse_dynamics()").calculateInverseDynamics(
            self._body, [float(v) for v in q], [float(v) for v in qd], [float(v) for v in qdd]))  # fmt: skip

    @property
    def client_id(self) -> int:
        """The PyBullet physics client id (-1 once closed)."""
        return -1 if self.client is None else self.client.id

    def is_success(self, info: dict[str, Any]) -> bool:
        """Whether an episode that ended with ``info`` did the task (``success_reasons``)."""
        return info.get("termination_reason") in self.success_reasons

    def residual_features(self, t: float, q: list[float], qd: list[float]) -> list[float]:
        """The task's own entries of the residual agents' observation, already scaled (none here)."""
        return []

    residual_feature_names: ClassVar[tuple[str, ...]] = ()
    """Names of the entries of :meth:`residual_features`."""

    @property
    def t(self) -> float:
        """Simulated time since reset [s]."""
        return self._steps * self.control_dt

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(q, q̇)`` of the simulated robot in the nominal model's coordinates (what ``info`` reports)."""
        q, qd = self._model_state()
        return np.array(q), np.array(qd)

    def _model_state(self) -> tuple[list[float], list[float]]:
        """``(q, q̇)`` of the simulated robot in the nominal model's coordinates (n floats each): the
        simulated joints themselves, unless the task simulates another description (``urdf``) and maps
        its state here."""
        return self._q, self._qd

    # ------------------------------------------------------------------ action checking
    def _check_action(self, action: Any) -> tuple[list[float], np.ndarray]:
        """Validated, clipped torques and per-joint limit-hit flags; raises before touching the sim."""
        if type(action) is np.ndarray and action.dtype is _F64 and action.shape == self._action_shape:
            raw = action.tolist()
        else:
            raw = real_action(action, self.m, "torques").tolist()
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
        self._hit_count = self._hit_counts[pattern]
        return u, self._hit_patterns[pattern].copy()

    def _check_initial_state(self, value: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(q0, q̇0)`` from ``options["initial_state"]``, or ``ValueError`` naming the valid range.

        The valid range is the nominal model's (``q_bound``, ``qd_bound``: the controllers' too).
        """
        n, q_bound, qd_bound = self.n, self.model.q_bound, self.model.qd_bound
        valid = (f"options['initial_state'] must be {2 * n} finite real numbers (q, qd) with |q_i| <= "
                 f"{q_bound:g} [m or rad] and |qd_i| <= {qd_bound:g} [m/s or rad/s]")  # fmt: skip
        try:
            x0 = np.asarray(value)
        except (TypeError, ValueError):
            x0 = np.asarray(None)
        if x0.dtype.kind not in _REAL_KINDS or x0.shape != (2 * n,):
            raise ValueError(f"{valid}, got {value!r}")
        x0 = x0.astype(_F64)
        q0, qd0 = x0[:n], x0[n:]
        if not (np.all(np.abs(q0) <= q_bound) and np.all(np.abs(qd0) <= qd_bound)):  # NaN fails too
            raise ValueError(f"{valid}, got q={q0.tolist()}, qd={qd0.tolist()}")
        return q0, qd0

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._live_client("reset()")
        super().reset(seed=seed)
        self._episode = (self.np_random.bit_generator.state, copy.deepcopy(options))
        self._applied = []
        options = dict(options or {})
        low, high = self._mass_range
        scale = float(options.pop("mass_scale", low if low == high else self.np_random.uniform(low, high)))
        self.mass_scale = parse_mass_scale(scale)[0]
        self._reset_model_error(options)
        if "initial_state" in options:
            q0, qd0 = self._check_initial_state(options.pop("initial_state"))
        else:
            q0, qd0 = self._sample_initial_state()
        if options:
            raise ValueError(
                f"unknown reset options {sorted(options)}; valid: {', '.join(self.reset_options)}"
            )
        # Drawn after the initial state, so that a seed starts the same state with or without model error.
        if self.model_error is not self._checked_error:  # a frozen dataclass: check each new one once
            self._checked_error, self._nominal_error = self.model_error, self.model_error.is_nominal
        self._error_steps = not self._nominal_error
        self._steps = 0
        try:
            if self._error_steps:
                self.true_parameters = self._true_robot.reset(
                    self.model_error, self.mass_scale, self.payload_link
                )
            else:
                self._set_mass_scale(self.mass_scale)
                self.true_parameters = None
            self._apply_model_error()
            self._external = None
            self._set_state(q0, qd0)
            self._hit_count = 0.0
            obs, _, _, _, info = self._evaluate([0.0] * self.m, self._hit_patterns[0].copy())
        except p.error:
            self._raise_server_error("reset()")
        safety_cost.add_terms(self, info)
        info["model_error"] = self.true_parameters
        return obs, info

    def step(self, action):
        u, hits = self._check_action(action)
        self._applied.append(u)
        body, act = self._body, self._actuated
        set_motors, step_simulation = self._set_motors, self._step_simulation
        check = self._physics_step
        applied = None
        try:
            if self._error_steps or self._external is not None:
                applied = self._step_true_robot(u, check)
            elif check is None:
                for _ in range(self.frame_skip):
                    set_motors(body, act, _TORQUE_CONTROL, forces=u)
                    step_simulation()
                states = self._get_joint_states(body, self._joints)
                self._q = [s[0] for s in states]
                self._qd = [s[1] for s in states]
            else:
                for _ in range(self.frame_skip):
                    q_prev, qd_prev = self._q, self._qd
                    set_motors(body, act, _TORQUE_CONTROL, forces=u)
                    step_simulation()
                    self._read_state()
                    if check(q_prev, qd_prev):
                        break
            self._steps += 1
            obs, reward, terminated, reason, info = self._evaluate(u, hits)
        except p.error:
            self._raise_server_error("step()")
        safety_cost.add_terms(self, info)
        if applied is not None:
            info["applied_torque"] = applied
        truncated = not terminated and self._steps >= self.max_steps
        if truncated:
            info["termination_reason"] = "time_limit"
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _step_true_robot(self, u: list[float], check: Callable[..., bool] | None) -> np.ndarray:
        """The physics steps of one env step on the true robot (``model_error``): the motors deliver the
        delayed command times their strength, less viscous friction −b q̇ at each physics step (Coulomb
        friction is the joints' velocity motors, set at reset). Returns the motors' torque at the last
        physics step [N·m or N], in the order of the command they deliver (the delayed one's)."""
        truth = self._true_robot
        joints, motor = truth.motor_torques(u)
        viscous = [truth.viscous[j] for j in joints]
        body, set_motors, step_simulation = self._body, self._set_motors, self._step_simulation
        tau = motor
        external = self._external
        for _ in range(self.frame_skip):
            q_prev, qd_prev = self._q, self._qd
            tau = [v - b * qd_prev[j] for v, b, j in zip(motor, viscous, joints)]
            set_motors(body, joints, _TORQUE_CONTROL, forces=tau)
            if external is not None:  # at the link's centre of mass, in the world frame
                link, force = external
                com = self.client.getLinkState(body, link)[0]
                self.client.applyExternalForce(body, link, force, com, p.WORLD_FRAME)
            step_simulation()
            self._read_state()
            if check is not None and check(q_prev, qd_prev):
                break
        return np.array(tau)

    @property
    def link_names(self) -> list[str]:
        """The simulated robot's links, by name (what :meth:`set_external_force` takes)."""
        return list(self._true_robot.link_index)

    def set_external_force(self, link: str | None, force=(0.0, 0.0, 0.0)) -> None:
        """Apply ``force`` (3,) [N] in the world frame at the centre of mass of ``link`` at every physics
        step from the next :meth:`step` on, until changed; ``link=None`` removes it (the disturbance
        wrappers of ``pdqp_gym.wrappers.disturbances`` drive this)."""
        if link is None:
            self._external = None
            return
        if link not in self._true_robot.link_index:
            raise ValueError(f"unknown link {link!r}; valid: {', '.join(self.link_names)}")
        f = [float(v) for v in force]
        if len(f) != 3 or not all(math.isfinite(v) for v in f):
            raise ValueError(f"force must be 3 finite numbers [N], got {force!r}")
        self._external = (self._true_robot.link_index[link], f)

    def _base_info(
        self, u: list[float], hits: np.ndarray, extra: list[float]
    ) -> tuple[dict[str, Any], np.ndarray]:
        """The info every env reports, plus a vector of ``extra`` floats for the task.

        ``q``, ``qd`` are the model's coordinates (:meth:`_model_state`). All per-step vectors are
        views into one fresh array (one allocation per step instead of five); none of them is shared
        with the observation or with the next step.
        """
        n, m = self.n, self.m
        q, qd = self._model_state()
        buf = np.array(q + qd + u + extra)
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
    _contact_cost: ClassVar[Callable[..., float] | None] = None
    """Contact violations of a step (``info["cost_contact"]``), None for a task without contact; a task
    with contact defines it as a method ``_contact_cost(info) -> float``."""

    def lockstep_terms(self) -> tuple[Any, np.ndarray] | None:
        """``(reference, bounds)`` that let a vector env step N robots of this task with raw PyBullet calls
        instead of :meth:`step` (the cart-pole's documents them), or None (the default): :meth:`step`
        must run."""
        return None

    reset_options: ClassVar[tuple[str, ...]] = ("initial_state", "mass_scale")
    """The keys ``reset(options=...)`` accepts."""

    def _reset_model_error(self, options: dict[str, Any]) -> None:
        """Draw the task's own simulation-only model error at reset, after the mass scale and before the
        initial state, popping its keys from ``options`` (none here); :meth:`_apply_model_error` applies
        it."""

    def _apply_model_error(self) -> None:
        """Apply the drawn model error to the simulation (PyBullet calls; after the mass scale)."""

    def _sample_initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _evaluate(self, u: list[float], hits: np.ndarray):
        """``(obs, reward, terminated, termination_reason, info)`` for the current state."""
        raise NotImplementedError

    # ------------------------------------------------------------------ rendering
    def _add_scenery(self) -> None:
        """Visual-only ground (no collision shape: it cannot touch the dynamics)."""
        client = self.client
        shape = client.createVisualShape(
            p.GEOM_BOX, halfExtents=[20, 2, 0.005], rgbaColor=[0.85, 0.85, 0.8, 1]
        )
        client.createMultiBody(baseMass=0, baseVisualShapeIndex=shape,
                               basePosition=[0, 0, self.ground_height - 0.005])  # fmt: skip

    def _camera_target(self) -> tuple[float, float, float]:
        return tuple(self.camera["target"])

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            return None
        client = self._live_client("render()")
        view = client.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=self._camera_target(), distance=self.camera["distance"],
            yaw=self.camera["yaw"], pitch=self.camera["pitch"], roll=0, upAxisIndex=2,
        )  # fmt: skip
        proj = client.computeProjectionMatrixFOV(fov=50, aspect=self.render_width / self.render_height,
                                                 nearVal=0.05, farVal=50)  # fmt: skip
        _, _, rgba, _, _ = client.getCameraImage(
            self.render_width, self.render_height, viewMatrix=view, projectionMatrix=proj,
            renderer=p.ER_TINY_RENDERER,
        )  # fmt: skip
        frame = np.asarray(rgba, dtype=np.uint8).reshape(self.render_height, self.render_width, 4)
        return frame[:, :, :3].copy()

    def _live_client(self, during: str) -> BulletClient:
        """The open client, or the error that says why there is none (closed, or its server lost)."""
        client = self.client
        if client is None:
            raise _closed_error(during)
        return client

    def _raise_server_error(self, during: str) -> None:
        """Inside ``except pybullet.error``: say that the env was closed or its physics server lost,
        else re-raise PyBullet's own error."""
        client = self.client
        if client is None:
            raise _closed_error(during) from None
        if not client.connected:
            raise client.lost(during) from None
        raise

    def close(self) -> None:
        truth = getattr(self, "_true_robot", None)
        if truth is not None:
            truth.close()
        client = getattr(self, "client", None)
        if client is not None:
            self.client = None
            # The step loop's bound calls would reach whichever env PyBullet gives this id next.
            self._set_motors = self._step_simulation = self._get_joint_states = _closed_call
            self._reset_joint_state = _closed_call
            client.close()

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        if self.client is None:
            raise gym.error.ClosedEnvironmentError("cannot pickle a closed env: pickle it before close()")
        if not self.client.connected:
            raise self.client.lost("pickling")
        return {"init": self._init_arguments, "episode": self._episode, "applied": self._applied}

    def __setstate__(self, state: dict[str, Any]) -> None:
        args, kwargs = state["init"]
        self._init_arguments = (args, kwargs)
        self.__init__(*args, **kwargs)
        if state["episode"] is None:
            return
        rng_state, options = state["episode"]
        self._np_random = np.random.Generator(getattr(np.random, rng_state["bit_generator"])())
        self._np_random.bit_generator.state = rng_state
        self.reset(options=copy.deepcopy(options))  # seed=None keeps the generator just restored
        for u in state["applied"]:
            self.step(np.array(u))

    def __del__(self) -> None:  # a forgotten close() must not leak a physics server
        try:
            self.close()
        except Exception:
            pass

"""Rigid-body robot model on Pinocchio, in the paper's names (Sec. III).

.. math::

    D(q)\\ddot q + C(q, \\dot q)\\dot q + G(q) = B u        \\qquad (7)

Units: q in [m] for prismatic and [rad] for revolute joints, u in [N] / [N·m],
D in [kg] / [kg·m] / [kg·m²], G in [N] / [N·m].
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from pdqp_gym.models.urdf import UrdfError, read_urdf

GRAVITY = 9.81
"""Gravitational acceleration [m/s²], the same in the nominal models and in the PyBullet envs."""
POSITION_BOUND = 1e3
"""|q_i| bound [m or rad]: the URDFs' joint limits, the simulators' too (terminations come first)."""
VELOCITY_BOUND = 1e4
"""|q̇_i| bound [m/s or rad/s]: the simulators' maximum joint velocity."""


MASS_SCALE_RANGE = (1e-3, 1e3)
"""Valid mass scales [-], both ends included: a robot from a thousandth to a thousand times its
nominal mass. Inside it the PyBullet envs obey the scaling exactly (a trajectory at scale s under
torques s·u equals the nominal one under u); measured exact from 1e-12 to 1e6 on every env, while
1e-300 freezes the robot and 1e12 changes the walk (docs/reliability.md)."""


def check_mass_scale(mass_scale: float, name: str = "mass_scale") -> float:
    """``mass_scale`` as a float, or ``ValueError`` unless it lies in :data:`MASS_SCALE_RANGE`."""
    low, high = MASS_SCALE_RANGE
    try:
        value = float(mass_scale)
    except (TypeError, ValueError):
        value = math.nan
    if not low <= value <= high:  # NaN fails too
        raise ValueError(f"{name} must be a number in [{low:g}, {high:g}] (a multiple of the nominal mass), "
                         f"got {mass_scale!r}")  # fmt: skip
    return value


LinkInertias = Mapping[str, tuple[float, Sequence[float], Sequence[float]]]
"""``{joint name: (mass [kg], CoM [m] (3,) in the joint's frame, inertia diagonal about the CoM
[kg·m²] (3,))}``: the body that each named joint carries."""


def set_inertias(model: pin.Model, inertias: LinkInertias) -> None:
    """Replace the inertia of the body of each joint named in ``inertias`` (``ValueError`` for a name
    the model does not have)."""
    for name, (mass, com, diagonal) in inertias.items():
        if not model.existJointName(name):
            raise ValueError(f"inertias: the model has no joint {name!r}")
        model.inertias[model.getJointId(name)] = pin.Inertia(
            float(mass), np.asarray(com, dtype=float), np.diag(np.asarray(diagonal, dtype=float))
        )


class RobotModel:
    """A Pinocchio model of a fixed-base robot from a URDF, answering D, C, G and B.

    ``mass_scale`` multiplies every link's mass and rotational inertia (the centres of mass
    stay put), and ``inertias`` (:data:`LinkInertias`) replaces the named links' inertia (the
    simulated robot of a ``pdqp_gym.model_error.ModelError``). So a model built with
    ``mass_scale=3`` is the paper's "200 % increase in the inertial parameters". The controllers
    receive the *nominal* model (``mass_scale=1``).

    Args:
        urdf: path of the URDF (checked by :func:`pdqp_gym.models.urdf.read_urdf`, which names the
            joint or link of anything unsupported).
        actuated: the actuated joints, as indices into q or joint names (default: every joint).
        mass_scale: multiplier of every link's mass and inertia, in :data:`MASS_SCALE_RANGE`.
        u_max: torque/force limits of the actuated joints [N·m or N], a scalar or one per input
            (default: the URDF's ``effort``).
        name: the robot's name (default: the class's ``name``, else the URDF's ``<robot name>``).

    Attributes:
        name: robot name (``"cartpole"``, ``"biped5"``, ``"panda"``, or a URDF's).
        n: number of configuration coordinates (``nq == nv``, revolute/prismatic joints only).
        m: number of inputs.
        B: input matrix (n × m), each column a unit vector on an actuated coordinate.
        u_max: torque/force limits of the m inputs [N or N·m].
        joint_names: names of the n joints in the order of q.
        actuated: indices of the actuated coordinates in q.
        q_min, q_max: the URDF's position limits (n,) [rad or m] (±inf for continuous joints).
        qd_max: the URDF's velocity limits (n,) [rad/s or m/s] (inf where it gives none).
        q_bound, qd_bound: the valid state range |q_i| ≤ q_bound [m or rad], |q̇_i| ≤ qd_bound
            [m/s or rad/s] (:data:`POSITION_BOUND`, :data:`VELOCITY_BOUND`); every controller
            refuses a state outside it.

    Every method takes q, q̇ as sequences of n floats and returns fresh arrays; only this
    package calls Pinocchio.
    """

    name: str = "robot"
    q_bound: float = POSITION_BOUND
    qd_bound: float = VELOCITY_BOUND

    def __init__(
        self,
        urdf: str | Path,
        actuated: Sequence[int | str] | None = None,
        mass_scale: float = 1.0,
        inertias: LinkInertias | None = None,
        *,
        u_max: Any = None,
        name: str | None = None,
    ) -> None:
        self.urdf = Path(urdf)
        self.mass_scale = check_mass_scale(mass_scale)
        description = read_urdf(self.urdf)
        model = pin.buildModelFromXML(description.xml)
        if model.nq != model.nv:
            raise UrdfError(f"{self.urdf.name}: nq={model.nq} != nv={model.nv}; use revolute joints")
        for i in range(1, model.njoints):
            inertia = model.inertias[i]
            model.inertias[i] = pin.Inertia(
                inertia.mass * self.mass_scale, inertia.lever, inertia.inertia * self.mass_scale
            )
        if inertias is not None:
            set_inertias(model, inertias)
        model.gravity.linear = np.array([0.0, 0.0, -GRAVITY])
        if name is not None:
            self.name = str(name)
        elif type(self).name == RobotModel.name:
            self.name = description.robot
        self.pin_model = model
        self.pin_data = model.createData()
        self.n = int(model.nv)
        self.joint_names = [model.names[i] for i in range(1, model.njoints)]
        joints = [description.joints[j] for j in self.joint_names]
        self.q_min = np.array([j.lower for j in joints])
        self.q_max = np.array([j.upper for j in joints])
        self.qd_max = np.array([j.velocity for j in joints])
        self.actuated = self._actuated_indices(actuated)
        self.m = len(self.actuated)
        self.B = np.zeros((self.n, self.m))
        self.B[self.actuated, range(self.m)] = 1.0
        self.u_max = self._limits(u_max, [joints[i] for i in self.actuated])
        # Pinocchio's algorithms fill the upper triangle of M and M⁻¹; recent Python bindings
        # return them symmetrised. Detect which, once, so that D(q) and Dinv(q) skip the copy.
        probe = np.linspace(0.1, 0.5, self.n)
        M = pin.crba(model, self.pin_data, probe).copy()
        self._full_M = bool(np.array_equal(M, M.T))
        Minv = pin.computeMinverse(model, self.pin_data, probe).copy()
        self._full_Minv = bool(np.array_equal(Minv, Minv.T))

    def _actuated_indices(self, actuated: Sequence[int | str] | None) -> list[int]:
        if actuated is None:
            return list(range(self.n))
        out = []
        for a in actuated:
            if isinstance(a, str):
                if a not in self.joint_names:
                    raise UrdfError(f"actuated joint {a!r} is not a movable joint of {self.urdf.name}; "
                                    f"its joints: {', '.join(self.joint_names)}")  # fmt: skip
                out.append(self.joint_names.index(a))
            elif isinstance(a, (int, np.integer)) and 0 <= a < self.n:
                out.append(int(a))
            else:
                raise ValueError(f"actuated entries are joint names or indices 0..{self.n - 1}, got {a!r}")
        if len(set(out)) != len(out) or not out:
            raise ValueError(f"actuated must list distinct joints, got {list(actuated)}")
        return out

    def _limits(self, u_max: Any, joints: list) -> np.ndarray:
        if u_max is not None:
            limits = np.broadcast_to(np.asarray(u_max, dtype=float), (len(joints),)).copy()
            if not np.all(np.isfinite(limits)) or np.any(limits <= 0):
                raise ValueError(f"u_max must be {len(joints)} finite values > 0 [N·m or N], got {u_max!r}")
            return limits
        for j in joints:
            if not j.effort > 0.0:
                raise UrdfError(f"actuated joint {j.name!r} has no effort limit in the URDF (<limit "
                                "effort=...>): add it, or pass u_max=")  # fmt: skip
        return np.array([j.effort for j in joints])

    def frame_position(self, q: Sequence[float], frame: str) -> np.ndarray:
        """Position of the URDF frame or link ``frame`` in the world [m] (3,)."""
        model, data = self.pin_model, self.pin_data
        if not model.existFrame(frame):
            raise ValueError(f"{self.name} has no frame {frame!r}")
        fid = model.getFrameId(frame)
        pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
        return pin.updateFramePlacement(model, data, fid).translation.copy()

    # ------------------------------------------------------------------ dynamics terms
    def D(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix D(q) (n × n), symmetric positive definite (Property 1)."""
        M = pin.crba(self.pin_model, self.pin_data, np.asarray(q, dtype=float))
        return M.copy() if self._full_M else np.triu(M) + np.triu(M, 1).T

    def Dinv(self, q: np.ndarray) -> np.ndarray:
        """D(q)⁻¹ (n × n) by Pinocchio's articulated-body algorithm (no factorisation of D)."""
        Mi = pin.computeMinverse(self.pin_model, self.pin_data, np.asarray(q, dtype=float))
        return Mi.copy() if self._full_Minv else np.triu(Mi) + np.triu(Mi, 1).T

    def Dinv_C_G(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(D⁻¹, C, G)`` at one state, each a fresh array: :meth:`Dinv`, :meth:`C`, :meth:`G` in one call
        (the same algorithms, without copying what Pinocchio already returns as a fresh array)."""
        model, data = self.pin_model, self.pin_data
        q = np.asarray(q, dtype=float)
        Mi = pin.computeMinverse(model, data, q)
        if not self._full_Minv:
            Mi = np.triu(Mi) + np.triu(Mi, 1).T
        elif not Mi.flags.owndata:
            Mi = Mi.copy()
        C = pin.computeCoriolisMatrix(model, data, q, np.asarray(qd, dtype=float)).copy()  # a view of data.C
        G = pin.computeGeneralizedGravity(model, data, q)
        return Mi, C, (G if G.flags.owndata else G.copy())

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ + G(q) (n,) [N or N·m] by recursive Newton-Euler."""
        return pin.rnea(
            self.pin_model,
            self.pin_data,
            np.asarray(q, dtype=float),
            np.asarray(qd, dtype=float),
            np.zeros(self.n),
        ).copy()

    def C(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis-centrifugal matrix C(q, q̇) (n × n) with Ḋ − 2C skew-symmetric (Property 1)."""
        return pin.computeCoriolisMatrix(
            self.pin_model, self.pin_data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        ).copy()

    def Cqd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ (n,) [N or N·m]: the Coriolis and centrifugal forces."""
        return self.nonlinear_effects(q, qd) - self.G(q)

    def G(self, q: np.ndarray) -> np.ndarray:
        """Gravity vector G(q) (n,) [N or N·m]."""
        return pin.computeGeneralizedGravity(self.pin_model, self.pin_data, np.asarray(q, dtype=float)).copy()

    def dynamics(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(D, C, G)`` at one state, each a fresh array."""
        return self.D(q), self.C(q, qd), self.G(q)

    def Ddot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Ḋ(q, q̇) = C + Cᵀ, the identity behind Property 1 (checked against finite differences in the
        tests)."""
        C = self.C(q, qd)
        return C + C.T

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Generalised forces D q̈ + C q̇ + G (n,) (recursive Newton-Euler)."""
        return pin.rnea(
            self.pin_model,
            self.pin_data,
            np.asarray(q, dtype=float),
            np.asarray(qd, dtype=float),
            np.asarray(qdd, dtype=float),
        ).copy()

    def total_mass(self) -> float:
        """Mass of the robot [kg]."""
        return float(pin.computeTotalMass(self.pin_model))

    def center_of_mass(self, q, qd, qdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s] and acceleration [m/s²] of the centre of mass (3,) each."""
        pdata = self.pin_data
        pin.centerOfMass(self.pin_model, pdata, np.asarray(q, dtype=float), np.asarray(qd, dtype=float),
                         np.asarray(qdd, dtype=float))  # fmt: skip
        return pdata.com[0].copy(), pdata.vcom[0].copy(), pdata.acom[0].copy()

    @property
    def gravity(self) -> np.ndarray:
        """Gravitational acceleration vector (3,) [m/s²]."""
        return self.pin_model.gravity.linear.copy()

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Accelerations q̈ = D⁻¹ (B u − C q̇ − G) (n,) (articulated-body algorithm)."""
        tau = self.B @ np.asarray(u, dtype=float)
        return pin.aba(
            self.pin_model, self.pin_data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float), tau
        ).copy()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.n}, m={self.m}, mass_scale={self.mass_scale:g})"

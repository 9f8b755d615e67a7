"""The paper's planar 5-DOF biped with a pinned point foot (Sec. VI-C-2), ``urdf/biped5.urdf``.

q = (q1, …, q5) [rad]: stance calf angle w.r.t. the vertical (unactuated, positive tilts the calf
backward), stance knee, stance hip, nonstance hip, nonstance knee (actuated, |u| ≤ 5 N·m).
Knees are positive when bent; the torso angle is q1 + q2 + q3 (positive leans back). All angles
share the paper's "backward positive" sense, which makes (39) and (41) exact linearisations
of the geometry (checked in tests/models/test_biped5.py). Positions are in the sagittal x–z
plane [m], x forward, z up, origin at the stance foot.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pdqp_gym._assets import urdf_path
from pdqp_gym.models.base import LinkInertias, RobotModel

L_CALF = 0.32
"""Calf length L_c [m] (urdf/biped5.md)."""
L_THIGH = 0.28
"""Thigh length L_t [m]."""

OUTPUT_NAMES = ("nonstance_slope", "stance_knee", "nonstance_knee", "torso")
"""Rows of the actual outputs y_a of eq. (39)."""


def output_matrix(Lc: float = L_CALF, Lt: float = L_THIGH) -> np.ndarray:
    """The matrix of eq. (39), with row 3 corrected to the nonstance knee (SPEC §1).

    The paper prints row 3 as [0 0 1 0 0] (the stance hip) but names it the nonstance knee,
    which is [0 0 0 0 1] in this convention; we follow the name. Row 1 is the linearised
    backward slope of the line from the hip to the swing foot, (x_hip − x_swing)/(z_hip − z_swing),
    which for this URDF's joint axes has exactly the paper's signs.
    """
    return np.array(
        [
            [-1.0, -1.0, -1.0, 1.0, Lc / (Lc + Lt)],  # nonstance slope
            [0.0, 1.0, 0.0, 0.0, 0.0],  # stance knee
            [0.0, 0.0, 0.0, 0.0, 1.0],  # nonstance knee (paper prints [0 0 1 0 0], SPEC §1)
            [1.0, 1.0, 1.0, 0.0, 0.0],  # torso angle
        ]
    )


class Biped5Model(RobotModel):
    """Pinocchio model of the biped plus its outputs (39), phase variable (41) and kinematics."""

    name = "biped5"

    def __init__(self, mass_scale: float = 1.0, inertias: LinkInertias | None = None) -> None:
        super().__init__(urdf_path("biped5"), actuated=[1, 2, 3, 4], mass_scale=mass_scale, inertias=inertias)
        self.Lc = L_CALF
        self.Lt = L_THIGH
        self.H = output_matrix(self.Lc, self.Lt)
        self.output_names = OUTPUT_NAMES
        # Eq. (41): δp_hip(q) = Lc(−q1) + Lt(−q1 − q2) = c_τ · q.
        self.phase_gradient = np.array([-(self.Lc + self.Lt), -self.Lt, 0.0, 0.0, 0.0])
        gravity = self.pin_model.gravity.linear
        self._gx, self._gz = float(gravity[0]), float(gravity[2])

    # ------------------------------------------------------------------ outputs (39)
    def y_a(self, q) -> np.ndarray:
        """Actual outputs y_a(q) = H q of eq. (39) [rad] (4,)."""
        return self.H @ np.asarray(q, dtype=float)

    def J_y(self, q=None) -> np.ndarray:
        """Jacobian ∂y_a/∂q (4 × 5); constant because (39) is linear in q."""
        return self.H.copy()

    def Jdot_y_qd(self, q=None, qd=None) -> np.ndarray:
        """J̇_y q̇ (4,); zero because J_y is constant."""
        return np.zeros(4)

    # ------------------------------------------------------------------ phase (41)
    def phase(self, q) -> float:
        """Linearised hip position δp_hip(q) = −Lc q1 − Lt (q1 + q2) of eq. (41) [m]."""
        return float(self.phase_gradient @ np.asarray(q, dtype=float))

    # ------------------------------------------------------------------ kinematics
    def hip_position(self, q) -> tuple[float, float]:
        """(x, z) of the hip [m], exact."""
        q1, q2 = float(q[0]), float(q[1])
        return (
            -self.Lc * math.sin(q1) - self.Lt * math.sin(q1 + q2),
            self.Lc * math.cos(q1) + self.Lt * math.cos(q1 + q2),
        )

    def swing_foot_position(self, q) -> tuple[float, float]:
        """(x, z) of the nonstance (swing) foot [m], exact."""
        x_hip, z_hip = self.hip_position(q)
        beta_thigh = float(q[0] + q[1] + q[2] - q[3])  # forward tilt of the swing thigh (down)
        beta_calf = beta_thigh - float(q[4])
        return (
            x_hip + self.Lt * math.sin(beta_thigh) + self.Lc * math.sin(beta_calf),
            z_hip - self.Lt * math.cos(beta_thigh) - self.Lc * math.cos(beta_calf),
        )

    def points(self, q) -> tuple[float, float, float, float, float, float]:
        """``(x_hip, z_hip, z_stance_knee, z_swing_knee, x_swing, z_swing)`` [m] in one pass (exact)."""
        q1, q2, q3, q4, q5 = map(float, q)
        Lc, Lt = self.Lc, self.Lt
        a, b = q1 + q2, q1 + q2 + q3 - q4
        c = b - q5
        z_knee = Lc * math.cos(q1)
        x_hip = -Lc * math.sin(q1) - Lt * math.sin(a)
        z_hip = z_knee + Lt * math.cos(a)
        z_swing_knee = z_hip - Lt * math.cos(b)
        return (x_hip, z_hip, z_knee, z_swing_knee, x_hip + Lt * math.sin(b) + Lc * math.sin(c),
                z_swing_knee - Lc * math.cos(c))  # fmt: skip

    def points_and_swing_rate(self, q, qd) -> tuple[float, float, float, float, float, float, float]:
        """:meth:`points` and ż of the swing foot [m/s] (:meth:`swing_foot_velocity`'s second entry) in one
        pass: the same values, each angle's sine and cosine evaluated once."""
        q1, q2, q3, q4, q5 = map(float, q)
        d1, d2, d3, d4, d5 = map(float, qd)
        Lc, Lt = self.Lc, self.Lt
        a, b = q1 + q2, q1 + q2 + q3 - q4
        c = b - q5
        s1, sa, sb, sc = math.sin(q1), math.sin(a), math.sin(b), math.sin(c)
        z_knee = Lc * math.cos(q1)
        x_hip = -Lc * s1 - Lt * sa
        z_hip = z_knee + Lt * math.cos(a)
        z_swing_knee = z_hip - Lt * math.cos(b)
        dbt = d1 + d2 + d3 - d4
        zd = -Lc * s1 * d1 - Lt * sa * (d1 + d2) + Lt * sb * dbt + Lc * sc * (dbt - d5)
        return (
            x_hip,
            z_hip,
            z_knee,
            z_swing_knee,
            x_hip + Lt * sb + Lc * sc,
            z_swing_knee - Lc * math.cos(c),
            zd,
        )

    def swing_foot_velocity(self, q, qd) -> tuple[float, float]:
        """(ẋ, ż) of the swing foot [m/s] (analytic derivative of :meth:`swing_foot_position`)."""
        q1, q2, q3, q4, q5 = map(float, q)
        d1, d2, d3, d4, d5 = map(float, qd)
        Lc, Lt = self.Lc, self.Lt
        a = q1 + q2
        bt = q1 + q2 + q3 - q4
        bc = bt - q5
        dbt = d1 + d2 + d3 - d4
        dbc = dbt - d5
        xd = (
            -Lc * math.cos(q1) * d1
            - Lt * math.cos(a) * (d1 + d2)
            + Lt * math.cos(bt) * dbt
            + Lc * math.cos(bc) * dbc
        )
        zd = (
            -Lc * math.sin(q1) * d1
            - Lt * math.sin(a) * (d1 + d2)
            + Lt * math.sin(bt) * dbt
            + Lc * math.sin(bc) * dbc
        )
        return xd, zd

    # ------------------------------------------------------------------ contact
    def ground_reaction(self, q, qd, qdd) -> tuple[float, float]:
        """Force of the ground on the stance foot (F_x, F_z) [N] = M (p̈_com − g), the momentum balance of
        this model at (q, q̇, q̈) [rad, rad/s, rad/s²] (Pinocchio's centre-of-mass acceleration)."""
        model = self.pin_model
        pin.centerOfMass(model, self.pin_data, np.array(q, dtype=float), np.array(qd, dtype=float),
                         np.array(qdd, dtype=float))  # fmt: skip
        acom = self.pin_data.acom[0]
        mass = pin.computeTotalMass(model)
        return mass * (float(acom[0]) - self._gx), mass * (float(acom[2]) - self._gz)

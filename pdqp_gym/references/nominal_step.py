"""The nominal closed-loop step: the biped's nominal model with its outputs held on the gait.

The motion that every controller of the paper produces on the nominal model when the outputs
start on the gait (y(0) = 0, ẏ(0) = 0): the zero dynamics of the phase-parameterised outputs
(``Biped5Outputs(..., "phase")``). At each instant the torques u and accelerations q̈ solve

.. math::

    D(q)\\ddot q + C(q,\\dot q)\\dot q + G(q) = B u, \\qquad
    \\ddot y = J_y \\ddot q + \\text{drift} = -K_p y - K_d \\dot y

(IO linearisation (37) with the nominal model; K_p, K_d only remove integration drift, y stays
at ≈ 1e-10). The gait design (``design_gait``) evaluates torque feasibility, swing-foot clearance
and touchdown along this step; the model-free QP's q^a_d(t) of (35) are its actuated joints.
Integrated by classical RK4 at a fixed step (1 ms by default), which keeps every quantity a
smooth function of the gait parameters (the design differentiates it by finite differences).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STABILISATION = (400.0, 40.0)
"""(K_p [s⁻²], K_d [s⁻¹]) of ÿ = −K_p y − K_d ẏ: only against integration drift."""
DIVERGED = 1e3
"""|q| [rad] or |q̇| [rad/s] beyond which an integration is stopped (the rest of the step is NaN)."""


@dataclass
class NominalStep:
    """One integrated step, sampled every ``dt``.

    Attributes:
        t: times (N,) [s].
        q, qd: states (N, 5) [rad], [rad/s].
        u: torques (N, 4) [N·m] on q2..q5.
        y: output error (N, 4) (≈ 0: the check that the step is the zero dynamics).
        tau: phase τ(q) (N,) [s].
        swing: swing foot (x, z) (N, 2) [m]; swing_vel: (ẋ, ż) (N, 2) [m/s].
        grf: stance-foot ground reaction (F_x, F_z) (N, 2) [N].
        qdd: accelerations (N, 5) [rad/s²].
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    y: np.ndarray
    tau: np.ndarray
    swing: np.ndarray
    swing_vel: np.ndarray
    grf: np.ndarray
    qdd: np.ndarray


def ideal_accelerations(model, outputs, t: float, q: np.ndarray, qd: np.ndarray, gains=STABILISATION):
    """``(q̈, u)`` of the nominal model with ÿ = −K_p y − K_d ẏ (exact IO linearisation)."""
    D = model.D(q)
    h = model.nonlinear_effects(q, qd)  # C q̇ + G
    y, dy, J, drift = outputs.evaluate(t, q, qd)
    K = np.zeros((9, 9))
    K[:5, :5] = D
    K[:5, 5:] = -model.B
    K[5:, :5] = J
    kp, kd = gains
    sol = np.linalg.solve(K, np.r_[-h, -kp * y - kd * dy - drift])
    return sol[:5], sol[5:]


def ground_reaction(model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """Force of the ground on the stance foot (F_x, F_z) [N]: M (p̈_com − g), the robot's momentum balance
    (``model.ground_reaction``)."""
    return np.array(model.ground_reaction(q, qd, qdd))


def simulate(
    model, outputs, q0: np.ndarray, qd0: np.ndarray, duration: float, dt: float = 1e-3
) -> NominalStep:
    """RK4-integrate the nominal closed loop from (q0, q̇0) for ``duration`` [s] at step ``dt`` [s]."""
    steps = int(round(duration / dt))
    x = np.r_[np.asarray(q0, dtype=float), np.asarray(qd0, dtype=float)]

    def f(t, x):
        qdd, _ = ideal_accelerations(model, outputs, t, x[:5], x[5:])
        return np.r_[x[5:], qdd]

    ts = dt * np.arange(steps + 1)
    xs = np.full((steps + 1, 10), np.nan)
    xs[0] = x
    us = np.full((steps + 1, 4), np.nan)
    qdds = np.full((steps + 1, 5), np.nan)
    try:
        for k in range(steps):
            t = ts[k]
            qdds[k], us[k] = ideal_accelerations(model, outputs, t, x[:5], x[5:])  # RK4's first stage
            k1 = np.r_[x[5:], qdds[k]]
            k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1)
            k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2)
            k4 = f(t + dt, x + dt * k3)
            x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            if not np.all(np.abs(x) < DIVERGED):
                break
            xs[k + 1] = x
    except (OverflowError, np.linalg.LinAlgError):
        pass  # the rest stays NaN: a diverged step (the design penalises it)
    if np.all(np.isfinite(xs[-1])):
        try:
            qdds[-1], us[-1] = ideal_accelerations(model, outputs, ts[-1], xs[-1, :5], xs[-1, 5:])
        except np.linalg.LinAlgError:
            pass
    ys = np.full((steps + 1, 4), np.nan)
    taus = np.full(steps + 1, np.nan)
    sw = np.full((steps + 1, 2), np.nan)
    swv = np.full((steps + 1, 2), np.nan)
    grf = np.full((steps + 1, 2), np.nan)
    for k, (t, x) in enumerate(zip(ts, xs)):
        if not np.all(np.isfinite(x)):
            break
        q, qd = x[:5], x[5:]
        qdd = qdds[k]
        ys[k] = outputs.evaluate(t, q, qd)[0]
        taus[k] = outputs.tau(t, q)
        sw[k] = model.swing_foot_position(q)
        swv[k] = model.swing_foot_velocity(q, qd)
        grf[k] = ground_reaction(model, q, qd, qdd)
    return NominalStep(ts, xs[:, :5].copy(), xs[:, 5:].copy(), us, ys, taus, sw, swv, grf, qdds)

"""The biped's outputs y = y_a(q) − y_d(τ) of eqs. (12), (39), (40), and the joint references of (35).

Two parameterisations of the canonical walking functions (40), as the paper uses them (Sec. VI-C-2):

- ``"phase"`` (the model-based QPs): τ(q) = (δp_hip(q) − p_hip0) / v_hip [s], δp_hip of eq. (41).
  The desired outputs then depend on the state, so the Jacobian of (13) carries ∂y_d/∂q:

  .. math::

      y = H q - y_H(\\tau(q)),\\quad J_y = H - y_H'(\\tau)\\,\\frac{c^T}{v_{hip}},\\quad
      \\dot y = J_y \\dot q,\\quad \\ddot y = J_y \\ddot q - y_H''(\\tau)\\,\\dot\\tau^2,
      \\quad \\dot\\tau = \\frac{c^T \\dot q}{v_{hip}}

  with H the matrix of (39) and c = ∂δp_hip/∂q. No explicit time dependence: ∂y_d/∂t = 0.
- ``"time"``: τ = t, J_y = H, ẏ = H q̇ − y_H'(t), ÿ = H q̈ − y_H''(t).

A gait with a phase domain (``Biped5Gait.phase_range`` = [τ_lo, τ_hi]) clamps τ to it: outside, y_d holds
y_H(τ_lo) or y_H(τ_hi) and its τ-derivatives are zero (J_y = H, no drift), so the CWFs never
extrapolate. Gaits without a domain (the one-step gaits of v0 and v1) use y_H(τ) for every τ.

``Outputs.evaluate`` returns ``(y, ẏ, J_y, drift)`` with ÿ = J_y q̈ + drift (drift = J̇_y q̇ −
∂²y_d/∂t² − ∂/∂q(∂y_d/∂t) q̇ of (14)); :meth:`Biped5Outputs.jacobian_rate` adds J̇_y, which the
model-based PD-QP needs for Ḋ_y of (24)–(25).

:class:`HermiteReference` is the model-free QP's q^a_d(t) of (35): actuated-joint angles along
the nominal closed-loop step, stored with the gait (``Biped5Gait.actuated_reference``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pdqp_gym.references.outputs import Outputs
from pdqp_gym.references.trajectories import JointReference, Triple

PARAMETERISATIONS = ("phase", "time")
MEMO_SIZE = 100_000
"""Most times whose reference values a :class:`HermiteReference` keeps."""


def cwf_rows(tau: float, alpha: Sequence[Sequence[float]]) -> tuple[list[float], list[float], list[float]]:
    """y_H(τ, α) of eq. (40) and its first two τ-derivatives for each row of α (scalar Python).

    Same values as :func:`pdqp_gym.references.cwf.cwf`, without numpy's per-call overhead (it runs
    in every 1 kHz control call).
    """
    y, dy, ddy = [], [], []
    for a1, a2, a3, a4, a5 in alpha:
        E = math.exp(-a1 * tau)
        c, s = math.cos(a3 * tau), math.sin(a3 * tau)
        f = a2 * c + a4 * s
        df = a3 * (a4 * c - a2 * s)
        ddf = -a3 * a3 * f
        y.append(E * f + a5)
        dy.append(E * (df - a1 * f))
        ddy.append(E * (ddf - 2.0 * a1 * df + a1 * a1 * f))
    return y, dy, ddy


class Biped5Outputs(Outputs):
    """y(t, q) = y_a(q) − y_d(τ) for the biped: (39) against the CWFs (40) of a gait.

    Args:
        model: a :class:`pdqp_gym.models.Biped5Model` (only H of (39) and c of (41) are used).
        gait: a :class:`pdqp_gym.references.Biped5Gait` (α, p_hip0, v_hip).
        parameterisation: ``"phase"`` (τ(q) of (41), default) or ``"time"`` (τ = t).

    Units: y [rad] (the slope row is a linearised slope, dimensionless ≈ rad), ẏ [rad/s].
    """

    def __init__(self, model, gait, parameterisation: str = "phase") -> None:
        if parameterisation not in PARAMETERISATIONS:
            raise ValueError(f"parameterisation must be one of {PARAMETERISATIONS}, got {parameterisation!r}")
        if not (math.isfinite(gait.v_hip) and gait.v_hip > 0):
            raise ValueError(f"gait.v_hip must be > 0 [m/s], got {gait.v_hip!r}")
        self.model = model
        self.gait = gait
        self.parameterisation = parameterisation
        self.n, self.m = 5, 4
        self.H = np.asarray(model.H, dtype=float)
        self.c = np.asarray(model.phase_gradient, dtype=float)
        self._alpha = np.asarray(gait.alpha, dtype=float).tolist()
        self._H_nz = [[(j, h) for j, h in enumerate(row) if h != 0.0] for row in self.H.tolist()]
        self._c0, self._c1 = float(self.c[0]), float(self.c[1])
        if np.any(self.c[2:] != 0.0):
            raise ValueError("the phase variable (41) must depend on q1, q2 only")
        self._p0 = float(gait.p_hip0)
        self._v = float(gait.v_hip)
        self._phase = parameterisation == "phase"
        self._cv = self.c[None, :] / self._v  # ∂τ/∂q as a row (1 × 5)
        domain = getattr(gait, "phase_range", None)
        self._lo, self._hi = (-math.inf, math.inf) if domain is None else (float(domain[0]), float(domain[1]))
        self._zeros = [0.0, 0.0, 0.0, 0.0]
        self._held = {
            end: cwf_rows(end, self._alpha)[0] for end in (self._lo, self._hi) if math.isfinite(end)
        }

    def _cwf(self, tau: float) -> tuple[list[float], list[float], list[float]]:
        """``(y_d, y_d', y_d'')`` at τ, held constant outside the gait's phase domain."""
        if tau < self._lo:
            return list(self._held[self._lo]), self._zeros, self._zeros
        if tau > self._hi:
            return list(self._held[self._hi]), self._zeros, self._zeros
        return cwf_rows(tau, self._alpha)

    # ------------------------------------------------------------------ phase
    def tau(self, t: float, q) -> float:
        """τ [s]: t, or (δp_hip(q) − p_hip0) / v_hip (before any clamping to the gait's domain)."""
        if not self._phase:
            return float(t)
        return (self._c0 * float(q[0]) + self._c1 * float(q[1]) - self._p0) / self._v

    def tau_rate(self, qd) -> float:
        """τ̇ [-]: 1 for time, cᵀq̇ / v_hip for the phase."""
        if not self._phase:
            return 1.0
        return (self._c0 * float(qd[0]) + self._c1 * float(qd[1])) / self._v

    def desired(self, t: float, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(y_d, dy_d/dτ, d²y_d/dτ²)`` at the state's τ (4,) each."""
        y, dy, ddy = self._cwf(self.tau(t, q))
        return np.array(y), np.array(dy), np.array(ddy)

    def errors(self, t: float, q, qd) -> tuple[list[float], list[float]]:
        """``(y, ẏ)`` as lists of floats: :meth:`evaluate`'s first two, in scalar Python (the envs' hot
        path); ẏ = H q̇ − y_H'(τ) τ̇ with τ̇ = 1 for time."""
        if self._phase:
            tau = (self._c0 * q[0] + self._c1 * q[1] - self._p0) / self._v
            rate = (self._c0 * qd[0] + self._c1 * qd[1]) / self._v
        else:
            tau, rate = float(t), 1.0
        yd, dyd, _ = self._cwf(tau)
        return self.errors_from(yd, dyd, rate, q, qd)

    def errors_from(self, yd, dyd, rate: float, q, qd) -> tuple[list[float], list[float]]:
        """:meth:`errors` from given y_d(τ), y_d'(τ) and τ̇, for a caller that has them already
        (``Biped5Step-v1``'s time-parameterised pair, whose y_d(t) depends on the step count only)."""
        y, dy = [], []
        for row, a, b in zip(self._H_nz, yd, dyd):
            e, de = -a, -b * rate
            for j, h in row:
                e += h * q[j]
                de += h * qd[j]
            y.append(float(e))
            dy.append(float(de))
        return y, dy

    # ------------------------------------------------------------------ the Outputs interface
    def evaluate(self, t, q, qd):
        """``(y, ẏ, J_y, drift)`` with ÿ = J_y q̈ + drift, eqs. (12)–(14)."""
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        yd, dyd, ddyd = self._cwf(self.tau(t, q))
        yd, dyd, ddyd = np.array(yd), np.array(dyd), np.array(ddyd)
        y = self.H @ q - yd
        if self._phase:
            J = self.H.copy()
            J[:, 0] -= dyd * (self._c0 / self._v)  # − y_H'(τ) ∂τ/∂q
            J[:, 1] -= dyd * (self._c1 / self._v)
            taud = self.tau_rate(qd)
            return y, J @ qd, J, -ddyd * (taud * taud)
        return y, self.H @ qd - dyd, self.H.copy(), -ddyd

    def evaluate_with_rate(self, t, q, qd):
        """``(y, ẏ, J_y, drift, J̇_y)`` in one pass (the model-based PD-QP's hot path)."""
        if self._phase:
            tau = (self._c0 * float(q[0]) + self._c1 * float(q[1]) - self._p0) / self._v
            taud = (self._c0 * float(qd[0]) + self._c1 * float(qd[1])) / self._v
        else:
            tau, taud = float(t), 1.0
        d = np.array(self._cwf(tau))  # rows y_d, y_d', y_d''
        y = self.H @ q - d[0]
        if self._phase:
            J = self.H - d[1][:, None] * self._cv  # H − y_H'(τ) cᵀ / v_hip
            return y, J @ qd, J, d[2] * (-taud * taud), d[2][:, None] * (-taud * self._cv)
        return y, self.H @ qd - d[1], self.H.copy(), -d[2], np.zeros((4, 5))

    def jacobian_rate(self, t, q, qd) -> np.ndarray:
        """J̇_y (4 × 5): −y_H''(τ) τ̇ cᵀ / v_hip for the phase, 0 for time."""
        Jd = np.zeros((4, 5))
        if self._phase:
            _, _, ddyd = self._cwf(self.tau(t, q))
            k = self.tau_rate(qd) / self._v
            Jd[:, 0] = [-v * k * self._c0 for v in ddyd]
            Jd[:, 1] = [-v * k * self._c1 for v in ddyd]
        return Jd

    def __repr__(self) -> str:
        return f"Biped5Outputs({self.parameterisation!r})"


class HermiteReference(JointReference):
    """q_d(t) by quintic Hermite interpolation of samples (q, q̇, q̈) on a uniform grid (C², exact at knots).

    The model-free QP's q^a_d(t) of (35). Outside the sampled window [0, t_end] the reference
    holds its end value with zero velocity and acceleration (the step has ended by then:
    ``Biped5Step`` ends the episode at touchdown).

    Args:
        samples: (K, 3 n) rows (q_d, q̇_d, q̈_d) at t_k = k dt [rad, rad/s, rad/s²], K ≥ 2.
        dt: knot spacing [s].
    """

    def __init__(self, samples, dt: float) -> None:
        samples = np.atleast_2d(np.asarray(samples, dtype=float))
        if samples.shape[0] < 2 or samples.shape[1] % 3 or not np.all(np.isfinite(samples)):
            raise ValueError("samples must be finite, at least 2 rows of (q, qd, qdd)")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be > 0 [s], got {dt!r}")
        self.n = samples.shape[1] // 3
        self.dt = float(dt)
        self.t_end = self.dt * (samples.shape[0] - 1)
        self._k_max = samples.shape[0] - 2
        n = self.n
        self._q = samples[:, :n].tolist()
        self._v = samples[:, n : 2 * n].tolist()
        self._a = samples[:, 2 * n :].tolist()
        self._zeros = [0.0] * n
        self._memo: dict[float, tuple[tuple[float, ...], ...]] = {}

    @property
    def samples(self) -> np.ndarray:
        return np.c_[self._q, self._v, self._a]

    def evaluate(self, t: float) -> Triple:
        kept = self._memo.get(t)
        if kept is not None:
            return list(kept[0]), list(kept[1]), list(kept[2])  # fresh lists: the caller owns them
        q, v, a = self._interpolate(t)
        if len(self._memo) < MEMO_SIZE:
            self._memo[t] = (tuple(q), tuple(v), tuple(a))
        return q, v, a

    def _interpolate(self, t: float) -> Triple:
        if t < 0.0:
            return list(self._q[0]), list(self._zeros), list(self._zeros)
        if t > self.t_end:
            return list(self._q[-1]), list(self._zeros), list(self._zeros)
        h = self.dt
        k = min(int(t / h), self._k_max)
        s = t / h - k
        s2 = s * s
        s3 = s2 * s
        s4 = s3 * s
        s5 = s4 * s
        # Quintic Hermite basis on [0, 1] and its first two derivatives.
        h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
        h1 = s - 6 * s3 + 8 * s4 - 3 * s5
        h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
        h5 = 10 * s3 - 15 * s4 + 6 * s5
        h4 = -4 * s3 + 7 * s4 - 3 * s5
        h3 = 0.5 * (s3 - 2 * s4 + s5)
        d0 = -30 * s2 + 60 * s3 - 30 * s4
        d1 = 1 - 18 * s2 + 32 * s3 - 15 * s4
        d2 = 0.5 * (2 * s - 9 * s2 + 12 * s3 - 5 * s4)
        d4 = -12 * s2 + 28 * s3 - 15 * s4
        d3 = 0.5 * (3 * s2 - 8 * s3 + 5 * s4)
        e0 = -60 * s + 180 * s2 - 120 * s3
        e1 = -36 * s + 96 * s2 - 60 * s3
        e2 = 0.5 * (2 - 18 * s + 36 * s2 - 20 * s3)
        e4 = -24 * s + 84 * s2 - 60 * s3
        e3 = 0.5 * (6 * s - 24 * s2 + 20 * s3)
        qa, qb = self._q[k], self._q[k + 1]
        va, vb = self._v[k], self._v[k + 1]
        aa, ab = self._a[k], self._a[k + 1]
        hh = h * h
        q, v, a = [], [], []
        for i in range(self.n):
            p0, p1 = qa[i], qb[i]
            m0, m1 = va[i] * h, vb[i] * h
            c0, c1 = aa[i] * hh, ab[i] * hh
            q.append(h0 * p0 + h1 * m0 + h2 * c0 + h3 * c1 + h4 * m1 + h5 * p1)
            v.append((d0 * (p0 - p1) + d1 * m0 + d2 * c0 + d3 * c1 + d4 * m1) / h)
            a.append((e0 * (p0 - p1) + e1 * m0 + e2 * c0 + e3 * c1 + e4 * m1) / hh)
        return q, v, a

    def __repr__(self) -> str:
        return f"HermiteReference(n={self.n}, dt={self.dt:g}, t_end={self.t_end:g})"

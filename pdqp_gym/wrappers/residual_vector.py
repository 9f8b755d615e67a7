"""``ResidualPDQPVectorEnv``: N residual envs whose PD-QP runs for all N robots in one call.

A :class:`~pdqp_gym.envs.vector.PDQPVectorEnv` (autoreset, info and seeding as documented there) of
:class:`~pdqp_gym.wrappers.ResidualPDQP` sub-envs. An agent step of the N robots runs their physics
steps in lockstep: at each one the law (:meth:`pdqp_gym.wrappers.law.ResidualLaw.batch`) computes the N
inputs in one ``controller.batch`` call (the model-free PD-QP's is vectorised,
:meth:`pdqp_gym.baselines.ModelFreePDQP.batch`), then each robot's base env takes its physics step. A
robot whose episode ends drops out of the remaining physics steps, as the single env breaks its loop.
Below ``batch_rows`` robots (default :data:`BATCH_ROWS`) the law runs row by row instead: numpy's fixed
cost per call (a few µs per operation, some 40 operations when a CLF row binds) makes one batched call
slower than N scalar ones for small N. Measured with ``python benchmarks/vector_envs.py --law``: 7.3 µs
per row for the scalar law, and 29, 7.6, 2.1, 0.84 µs per row for the batch at N = 4, 16, 64, 256.

Everything else (observation, reward, info) is each sub-env's own :meth:`ResidualPDQP.end_step`, so the
vector env steps as N single envs do (tests/wrappers/test_residual_vector.py): the batched QP equals
the scalar one to rounding (1e-12).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from pdqp_gym.envs.vector import PDQPVectorEnv, Step, _check_num_envs
from pdqp_gym.qp.clf_box_batch import sum_rows
from pdqp_gym.wrappers.residual import COST_KEYS, AgentStep, ResidualPDQP

BATCHED_MODES = ("reference", "torque", "raw")
"""Residual modes whose law ``ResidualLaw.batch`` computes for N robots in one call."""

BATCH_ROWS = 24
"""Fewest running robots for which the law is one batched call (module docstring)."""


class ResidualPDQPVectorEnv(PDQPVectorEnv):
    """N :class:`~pdqp_gym.wrappers.ResidualPDQP` sub-envs with one batched law (module docstring).

    The law and controller of sub-env 0 compute every robot's input (the sub-envs are built from the
    same arguments, so their controllers are equal); its ``calls`` count every robot's physics steps.
    """

    def __init__(self, env_fns: Any, autoreset_mode: Any = AutoresetMode.NEXT_STEP,
                 batch_rows: int = BATCH_ROWS) -> None:  # fmt: skip
        super().__init__(env_fns, autoreset_mode)
        self.batch_rows = _check_num_envs(batch_rows)
        for env in self.envs:
            if not isinstance(env, ResidualPDQP):
                raise TypeError(
                    f"ResidualPDQPVectorEnv needs ResidualPDQP sub-envs, got {type(env).__name__}"
                )
        first = self.envs[0]
        self.law = first.law
        self.substeps = first.substeps
        if any(env.substeps != self.substeps for env in self.envs):
            raise ValueError("every sub-env needs the same policy_rate and control rate")
        self.lockstep = (
            first.law.mode in BATCHED_MODES and first.reward_shape != "clf" and first.limit_cost == 0
            and getattr(first.controller, "clock", None) is None
        )  # fmt: skip
        """Whether the robots step in lockstep with one law call; else each sub-env steps on its own (the
        ``clf`` and ``io_residual`` modes and the CLF reward keep per-step terms this loop does not, and a
        controller on the step clock keeps one robot's clock)."""

    def _step_rows(self, rows: list[int], actions: np.ndarray) -> list[Step]:
        if not rows:
            return []
        envs = self.envs
        if not self.lockstep:
            return [envs[i].step(actions[i]) for i in rows]
        n = len(rows)
        starts = [envs[i].begin_step(actions[i]) for i in rows]
        states = [envs[i]._state for i in rows]
        t = np.array([s[0] for s in states])
        q = np.array([s[1] for s in states])
        qd = np.array([s[2] for s in states])
        r = np.array([ar[1] for ar in starts])
        bases = [envs[i].env for i in rows]
        inv_sigma2 = np.array([envs[i]._inv_sigma2 for i in rows])
        # The sums of AgentStep, one entry per robot.
        k = np.zeros(n, dtype=np.int64)
        tracking, sq_sum, delta_max = np.zeros(n), np.zeros(n), np.zeros(n)
        hits, active = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        costs = np.zeros((n, len(COST_KEYS)))
        ends: list[Any] = [None] * n
        running = np.arange(n)
        for _ in range(self.substeps):
            every = running.size == n
            if every:
                u, delta, clf_active = self._law(t, q, qd, r)
            else:
                u, delta, clf_active = self._law(t[running], q[running], qd[running], r[running])
            infos = []
            done = []
            for j, i in enumerate(running.tolist()):
                step = bases[i].step(u[j])
                infos.append(step[4])
                ends[i] = step
                done.append(step[2] or step[3])
            e = np.array([info["error"] for info in infos]).T
            e2 = sum_rows(e * e)
            with np.errstate(invalid="ignore", over="ignore"):
                gain = np.where(np.isfinite(e2), np.exp(-e2 * inv_sigma2[running]), 0.0)
            hit = np.array([info["limit_hit"] for info in infos]).any(axis=1)
            k[running] += 1
            sq_sum[running] += e2
            tracking[running] += gain
            hits[running] += hit
            active[running] += clf_active
            costs[running] += [[info[key] for key in COST_KEYS] for info in infos]
            old = delta_max[running]
            delta = np.asarray(delta, dtype=np.float64)
            delta_max[running] = np.where((delta > old) | np.isnan(delta), delta, old)
            if any(done):
                keep = ~np.array(done)
                running = running[keep]
                infos = [info for info, d in zip(infos, done) if not d]
                if not running.size:
                    break
            if every and running.size == n:
                t = np.array([info["t"] for info in infos])
                q = np.array([info["q"] for info in infos])
                qd = np.array([info["qd"] for info in infos])
            else:
                t[running] = [info["t"] for info in infos]
                q[running] = [info["q"] for info in infos]
                qd[running] = [info["qd"] for info in infos]
        out = []
        for j, i in enumerate(rows):
            acc = AgentStep(0.0)
            acc.k, acc.hits, acc.active = int(k[j]), int(hits[j]), int(active[j])
            acc.tracking, acc.sq_sum, acc.delta_max = (
                float(tracking[j]),
                float(sq_sum[j]),
                float(delta_max[j]),
            )
            acc.costs = dict(zip(COST_KEYS, costs[j].tolist(), strict=True))
            _, _, terminated, truncated, info = ends[j]
            out.append(envs[i].end_step(*starts[j], acc, terminated, truncated, info))
        return out

    def _law(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, r: np.ndarray) -> tuple[Any, list, list]:
        """``(u, δ, clf_active)`` of the running robots: one batched call, or row by row below batch_rows."""
        law = self.law
        if t.shape[0] >= self.batch_rows:
            u, _, delta, _, clf_active = law.batch(t, q, qd, r)
            return u, delta.tolist(), clf_active.tolist()
        u, delta, clf_active = [], [], []
        for tk, qk, qdk, rk in zip(t.tolist(), q, qd, r.tolist()):
            u.append(law(tk, qk, qdk, rk))
            delta.append(law.delta)
            clf_active.append(law.clf_active)
        return u, delta, clf_active


def make_residual_vector(base_id: str, num_envs: int = 1, autoreset_mode: Any = AutoresetMode.NEXT_STEP,
                         **kwargs: Any) -> ResidualPDQPVectorEnv:  # fmt: skip
    """The ``vector_entry_point`` of a residual id: N sub-envs ``make_residual_env(base_id, **kwargs)``
    (``batch_rows`` goes to :class:`ResidualPDQPVectorEnv`)."""
    from pdqp_gym.wrappers.registration import make_residual_env

    kwargs.pop("max_episode_steps", None)
    n = _check_num_envs(num_envs)
    batch_rows = kwargs.pop("batch_rows", BATCH_ROWS)
    return ResidualPDQPVectorEnv([lambda: make_residual_env(base_id, **dict(kwargs))] * n, autoreset_mode,
                                 batch_rows)  # fmt: skip

"""``ResidualPDQPVectorEnv``: N residual envs stepped in lockstep, with one law call for the N robots.

A :class:`~pdqp_gym.envs.vector.PDQPVectorEnv` (autoreset, info and seeding as documented there) of
:class:`~pdqp_gym.wrappers.ResidualPDQP` sub-envs. An agent step of the N robots runs their physics
steps in lockstep. A robot whose episode ends drops out of the remaining physics steps, as the single env
breaks its loop. Two loops:

- **Raw PyBullet** (:meth:`ResidualPDQPVectorEnv._step_raw`), where every base env's task says how
  (``lockstep_terms``: the cart-pole without a model error or a pushing force). Per physics step, one law
  call for the running robots, then per robot the three PyBullet calls of ``PyBulletRobotEnv.step`` (set
  the torques, step, read the joints); the error, the episode's end and the agent step's sums on (·, N)
  numpy arrays; q_d(t) once per distinct time, for the law and the error. The law of the model-free
  PD-QP in mode ``"reference"`` runs without its per-call checks (the robots stay inside the env's
  bounds, which lie inside the controller's valid range): compiled (:mod:`pdqp_gym.qp.clf_box_jit`,
  when Numba is installed), else row by row in Python below ``batch_rows`` robots and as one numpy batch
  from there. At the end each base env gets its state, its step count and its torques, and its own
  ``_evaluate`` reports the last physics step.
- **Base env steps** otherwise: the law through :meth:`pdqp_gym.wrappers.law.ResidualLaw.batch` (one
  ``controller.batch`` call, row by row below ``batch_rows``), then each base env's ``step``.

Below ``batch_rows`` robots (default :data:`BATCH_ROWS`) a numpy batch does not pay: numpy's fixed cost
per call (a few µs per operation, some 80 operations when a CLF row binds) makes one batched call slower
than N scalar ones (``python benchmarks/vector_envs.py --law`` measures the three laws).

The observation, reward and info are each sub-env's own :meth:`ResidualPDQP.end_step`, so the vector env
steps as N single envs do (tests/envs/test_vector.py): the compiled and the row-by-row laws equal the
scalar one bit for bit, the numpy batch to rounding (1e-12).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pybullet as p
from gymnasium.vector import AutoresetMode

from pdqp_gym.envs import cost as safety_cost
from pdqp_gym.envs.vector import PDQPVectorEnv, Step, _check_num_envs
from pdqp_gym.qp import clf_box_jit
from pdqp_gym.qp.clf_box_batch import ACTIVE, INVALID, sum_rows
from pdqp_gym.wrappers.residual import COST_KEYS, AgentStep, ResidualPDQP

_TORQUE_CONTROL = p.TORQUE_CONTROL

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
        ``clf`` and ``io_residual`` modes, the CLF reward and a limit cost on the excess keep per-step terms
        this loop does not, and a controller on the step clock keeps one robot's clock)."""

    def _step_rows(self, rows: list[int], actions: np.ndarray) -> list[Step]:
        if not rows:
            return []
        envs = self.envs
        if not self.lockstep:
            return [envs[i].step(actions[i]) for i in rows]
        terms = self._raw_terms(rows)
        if terms is not None:
            return self._step_raw(rows, actions, *terms)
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
        hit_joints = np.zeros(n, dtype=np.int64)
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
            at_limit = np.array([info["limit_hit"] for info in infos])
            hit = at_limit.any(axis=1)
            hit_joints[running] += at_limit.sum(axis=1)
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
            acc = _agent_step(k[j], hits[j], hit_joints[j], active[j], tracking[j], sq_sum[j], delta_max[j],
                              costs[j].tolist())  # fmt: skip
            _, _, terminated, truncated, info = ends[j]
            out.append(envs[i].end_step(*starts[j], acc, terminated, truncated, info))
        return out

    def _raw_terms(self, rows: list[int]) -> tuple[Any, np.ndarray] | None:
        """``(reference, bounds)`` of the base envs' ``lockstep_terms`` when every robot in ``rows`` can
        take its physics steps as raw PyBullet calls (:meth:`_step_raw`), else None."""
        terms = None
        for i in rows:
            env = self.envs[i]
            base = env.env
            if base is not base.unwrapped or base._physics_step is not None or base._contact_cost is not None:
                return None  # a wrapper, a per-physics-step hook or a contact cost: step() must run
            these = base.lockstep_terms()
            if these is None:
                return None
            if terms is None:
                terms = these
            elif these[0] is not terms[0] or not np.array_equal(these[1], terms[1]):
                return None
        return terms

    def _step_raw(
        self, rows: list[int], actions: np.ndarray, reference: Any, bounds: np.ndarray
    ) -> list[Step]:
        """One agent step of the robots in ``rows`` with the physics in raw PyBullet calls.

        Per physics step: one law call for the running robots (u (m, N) on columns), then for each robot
        its torques set, ``stepSimulation`` and its joint states read, exactly the calls of
        ``PyBulletRobotEnv.step``; then the error and the episode's end on (·, N) arrays. q_d(t) is
        evaluated once per distinct time and serves the law and the error. The per-step terms of
        :class:`AgentStep` are kept in (physics steps, N) arrays and summed once at the end. Then each
        base env gets its state, step count and torques, and its own ``_evaluate`` reports the last
        physics step, so the agent step returns what :meth:`ResidualPDQP.step` returns."""
        envs = self.envs
        n = len(rows)
        starts = [envs[i].begin_step(actions[i]) for i in rows]
        bases = [envs[i].env for i in rows]
        first = bases[0]
        dt, nq, m, frame_skip, substeps = first.control_dt, first.n, first.m, first.frame_skip, self.substeps
        steps = np.array([b._steps for b in bases], dtype=np.int64)
        # The physics step at which each robot's time runs out (truncation), counted from 1.
        last = np.minimum(np.array([b.max_steps for b in bases], dtype=np.int64) - steps, substeps)
        x = np.array([b._q + b._qd for b in bases]).T  # (2n, N): q then q̇
        r = np.array([st[1] for st in starts]).T  # (m, N)
        lim = np.asarray(first.u_max)[:, None]
        bounds = bounds[:, None]
        inv_sigma2 = np.array([envs[i]._inv_sigma2 for i in rows])
        ctrl = self.law.controller
        # The law without its checks (the running robots stay inside the env's bounds, which lie inside
        # the controller's valid range): row by row below batch_rows robots, else one batched call.
        lean = (self.law.mode == "reference" and hasattr(ctrl, "batch_columns") and ctrl.clock is None
                and ctrl.indices is None and ctrl.joint_reference is reference)  # fmt: skip
        if lean:
            q_bound, qd_bound = ctrl._bounds
            inside = (bounds[:nq] <= q_bound).all() and (bounds[nq:] <= qd_bound).all()
            lean = bool(inside and (np.abs(x[:nq]) <= q_bound).all() and (np.abs(x[nq:]) <= qd_bound).all())
        batched = n >= self.batch_rows
        compiled = lean and clf_box_jit.AVAILABLE  # every N: the compiled law beats both numpy and Python
        ref_q, ref_v, ref_lists = _reference_table(reference, steps.tolist(), substeps, dt)
        if compiled:
            r_nm = np.ascontiguousarray(r.T)
            ref_rows = _row_tables(ref_q, ref_v, n)
        r_rows = [st[1] for st in starts]
        q_rows = [b._q for b in bases]
        qd_rows = [b._qd for b in bases]
        # Per physics step and robot: |e|², δ, CLF active, the joints at their limits, joints out of range.
        e2_k = np.zeros((substeps, n))
        delta_k = np.zeros((substeps, n))
        active_k = np.zeros((substeps, n), dtype=bool)
        hits_k = np.zeros((substeps, m, n), dtype=bool)
        joint_k = np.zeros((substeps, n))
        bounded = first._bounded_joints
        taken = np.full(n, substeps, dtype=np.int64)  # physics steps each robot took
        idx = np.arange(n)
        live = [(b._set_motors, b._step_simulation, b._get_joint_states, b._body, b._actuated, b._joints,
                 b._applied) for b in bases]  # fmt: skip
        all_ended = np.logical_and.reduce
        stop_at = int(last.min())
        for k in range(substeps):
            # The law at the current state (t = steps · dt).
            if compiled:
                u_nm, delta, active = ctrl.compiled_rows(x.T, ref_rows[0][k], ref_rows[1][k], r_nm)
                u = u_nm.T
                u_rows = u_nm.tolist()
            elif lean and not batched:
                qd_ref, vd_ref = ref_lists(k, idx)
                u_rows, delta, active = ctrl.solve_rows(q_rows, qd_rows, qd_ref, vd_ref, r_rows)
                u = np.array(u_rows).T
            else:
                if lean:
                    u, delta, code = ctrl.batch_columns(x[:nq], x[nq:], ref_q[k], ref_v[k], r)
                    if np.count_nonzero(code == INVALID):  # a solver fallback: batch()'s rows (zero input)
                        ctrl.calls -= u.shape[1]
                        u, delta, active = self._law_columns((steps + k) * dt, x, r, nq)
                    else:
                        active = code == ACTIVE
                else:
                    u, delta, active = self._law_columns((steps + k) * dt, x, r, nq)
                u_rows = u.T.tolist()
            # Every law's u lies in the box: PyBulletRobotEnv._check_action passes it, flagging |u_i| = ū_i.
            full = idx.size == n
            if full:
                np.greater_equal(np.abs(u), lim, out=hits_k[k])
            else:
                hits_k[k][:, idx] = np.abs(u) >= lim
            state: list[float] = []
            for (set_motors, step_simulation, get_states, body, act, joints, applied), c in zip(live, u_rows):
                set_motors(body, act, _TORQUE_CONTROL, forces=c)
                step_simulation()
                for _ in range(1, frame_skip):
                    set_motors(body, act, _TORQUE_CONTROL, forces=c)
                    step_simulation()
                applied.append(c)
                joint_states = get_states(body, joints)
                state += [s[0] for s in joint_states]
                state += [s[1] for s in joint_states]
            x = np.array(state).reshape(idx.size, 2 * nq).T
            if lean and not batched and not compiled:
                w = 2 * nq
                q_rows = [state[i : i + nq] for i in range(0, len(state), w)]
                qd_rows = [state[i + nq : i + w] for i in range(0, len(state), w)]
            e = x[:nq] - ref_q[k + 1]
            e = e * e
            if full:
                e2_k[k] = sum_rows(e)
                delta_k[k] = delta
                active_k[k] = active
            else:
                e2_k[k, idx] = sum_rows(e)
                delta_k[k, idx] = delta
                active_k[k, idx] = active
            for jj, low, high in bounded:
                joint_k[k, idx] += ~((low <= x[jj]) & (x[jj] <= high))
            ended = all_ended(np.abs(x) <= bounds, axis=0)  # NaN fails the comparison: ends too
            np.logical_not(ended, out=ended)
            if k + 1 >= stop_at:
                ended |= last[idx] <= k + 1
            if k + 1 == substeps or np.count_nonzero(ended):
                stop = ended if k + 1 < substeps else np.ones(idx.size, dtype=bool)
                for col in np.flatnonzero(stop).tolist():
                    j = int(idx[col])
                    taken[j] = k + 1
                    _finish(bases[j], steps[col] + k + 1, x[:, col], nq)
                if stop.all():
                    break
                keep = ~stop
                idx, x, steps, r = idx[keep], x.T[keep].T, steps[keep], r[:, keep]  # x.T stays C-contiguous
                kept = keep.tolist()
                r_rows = [v for v, kk in zip(r_rows, kept) if kk]
                q_rows = [v for v, kk in zip(q_rows, kept) if kk]
                qd_rows = [v for v, kk in zip(qd_rows, kept) if kk]
                if ref_q.shape[2] > 1:
                    ref_q, ref_v = ref_q[:, :, keep], ref_v[:, :, keep]
                live = [c for c, kept in zip(live, keep.tolist()) if kept]
                if compiled:
                    r_nm = np.ascontiguousarray(r.T)
                    ref_rows = tuple(np.ascontiguousarray(table[:, keep]) for table in ref_rows)
        # The sums of AgentStep over each robot's physics steps (zeros past a robot's last step).
        taken_mask = np.arange(substeps)[:, None] < taken
        with np.errstate(invalid="ignore", over="ignore"):
            gain = np.where(np.isfinite(e2_k), np.exp(-e2_k * inv_sigma2), 0.0)
        gain[~taken_mask] = 0.0
        e2_k[~taken_mask] = 0.0
        n_hits = hits_k.sum(axis=1).astype(np.float64)
        tracking, sq_sum = gain.sum(axis=0), e2_k.sum(axis=0)
        hit_steps, active_steps = hits_k.any(axis=1).sum(axis=0), active_k.sum(axis=0)
        hit_joints, joint_out = n_hits.sum(axis=0), joint_k.sum(axis=0)
        delta_max = np.max(np.where(taken_mask, delta_k, 0.0), axis=0, initial=0.0)
        cost_rows = np.array([hit_joints, joint_out, np.zeros(n), hit_joints + joint_out]).T.tolist()
        results = []
        for j, i in enumerate(rows):
            base = bases[j]
            hits_j = hits_k[taken[j] - 1, :, j].copy()
            base._hit_count = float(np.count_nonzero(hits_j))
            obs, _, terminated, _, info = base._evaluate(base._applied[-1], hits_j)
            safety_cost.add_terms(base, info)
            truncated = not terminated and base._steps >= base.max_steps
            if truncated:
                info["termination_reason"] = "time_limit"
            acc = _agent_step(taken[j], hit_steps[j], hit_joints[j], active_steps[j], tracking[j], sq_sum[j],
                              delta_max[j], cost_rows[j])  # fmt: skip
            results.append(envs[i].end_step(*starts[j], acc, terminated, truncated, info))
        return results

    def _law_columns(self, t: np.ndarray, x: np.ndarray, r: np.ndarray, nq: int):
        """:meth:`_law` on columns: ``(u (m, N), δ (N,), clf_active (N,))``."""
        u, delta, active = self._law(t, x[:nq].T, x[nq:].T, r.T)
        return np.array(u, dtype=np.float64).T.copy(), np.asarray(delta, dtype=np.float64), np.asarray(active)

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


def _reference_table(reference: Any, steps: list[int], substeps: int, dt: float):
    """``(q_d, q̇_d, rows)`` at t = (steps + k) · dt [s] for k = 0 … substeps, as the envs evaluate them
    (one ``reference.evaluate`` per distinct time): arrays (substeps + 1, n, 1) when every robot is at the
    same step, else (substeps + 1, n, N); ``rows(k, idx)`` gives the same as lists of floats for the
    robots ``idx``."""
    starts = sorted(set(steps))
    tables = {s0: [reference.evaluate((s0 + k) * dt) for k in range(substeps + 1)] for s0 in starts}
    arrays = {s0: (np.array([v[0] for v in values]), np.array([v[1] for v in values]))
              for s0, values in tables.items()}  # fmt: skip
    if len(starts) == 1:
        values = tables[starts[0]]
        q_d, v_d = arrays[starts[0]]

        def rows(k: int, idx: np.ndarray) -> tuple[list, list]:
            return [values[k][0]] * idx.size, [values[k][1]] * idx.size

        return q_d[:, :, None], v_d[:, :, None], rows
    per_robot = [tables[s0] for s0 in steps]

    def rows(k: int, idx: np.ndarray) -> tuple[list, list]:
        chosen = [per_robot[j][k] for j in idx.tolist()]
        return [v[0] for v in chosen], [v[1] for v in chosen]

    q_d = np.stack([arrays[s0][0] for s0 in steps], axis=2)
    return q_d, np.stack([arrays[s0][1] for s0 in steps], axis=2), rows


def _agent_step(k: Any, hits: Any, hit_joints: Any, active: Any, tracking: Any, sq_sum: Any, delta_max: Any,
                costs: list[float]) -> AgentStep:  # fmt: skip
    """One robot's :class:`AgentStep` from the vector loop's sums."""
    acc = AgentStep(0.0)
    acc.k, acc.hits, acc.hit_joints, acc.active = int(k), int(hits), int(hit_joints), int(active)
    acc.tracking, acc.sq_sum, acc.delta_max = float(tracking), float(sq_sum), float(delta_max)
    acc.costs = dict(zip(COST_KEYS, costs, strict=True))
    return acc


def _row_tables(q_d: np.ndarray, v_d: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The reference tables of :func:`_reference_table` as C-contiguous (substeps + 1, N, n) arrays: row j
    of step k is robot j's q_d (the compiled law's layout)."""
    return tuple(
        np.ascontiguousarray(np.broadcast_to(t, (*t.shape[:2], n)).transpose(0, 2, 1)) for t in (q_d, v_d)
    )


def _finish(base: Any, steps: Any, x: np.ndarray, nq: int) -> None:
    """The base env's state after its last physics step of the agent step (what its ``step`` leaves)."""
    base._steps = int(steps)
    values = x.tolist()
    base._q, base._qd = values[:nq], values[nq:]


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

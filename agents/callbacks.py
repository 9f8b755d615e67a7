"""SB3 callbacks of ``pdqp-train``: checkpoints that carry their metadata, and the learning curve.

Both are plain ``stable_baselines3.common.callbacks`` subclasses. Every file they write is written
whole or not at all (:func:`save_model`: a temporary file, then ``os.replace``), so a kill during a
checkpoint leaves the previous checkpoints intact.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

from pdqp_gym._atomic import replacing
from pdqp_gym.agents import metadata
from pdqp_gym.agents.export import export

EVAL_COLUMNS = ["timesteps", "wall_s", "train_wall_s", "episodes", "rmse_mean", "rmse_max", "return_mean",
                "limit_hit_steps", "failures", "seeds"]  # fmt: skip
"""Columns of ``evaluations.csv`` (one row per evaluation, appended; ``wall_s`` includes evaluations)."""


def rollout(model: Any, env: Any, seed: int, options: dict | None = None) -> dict[str, float]:
    """One deterministic episode of ``model`` in a residual env; the harness's metrics.

    RMSE = sqrt(Σ |e|² / steps) over every physics step of the episode (``info["error"]``),
    the evaluation harness's definition.
    """
    obs, _ = env.reset(seed=seed, options=options)
    sq = 0.0
    steps = hits = 0
    ret = 0.0
    while True:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        sq += info["sq_error_sum"]
        steps += info["substeps"]
        hits += info["limit_hit_steps"]
        ret += reward
        if terminated or truncated:
            break
    reason = info["termination_reason"]
    success = env.unwrapped.is_success(info)
    return {
        "rmse": math.sqrt(sq / steps) if steps else math.nan,
        "return": ret,
        "steps": steps,
        "limit_hit_steps": hits,
        "mass_scale": info["mass_scale"],
        "termination_reason": reason,
        "failed": not success,
    }


def save_model(model: Any, path: str | Path, meta: dict[str, Any]) -> Path:
    """Save an SB3 ``model`` with its pdqp_gym ``meta`` to ``path`` atomically, then its portable export.

    The export (``<stem>.policy.json`` / ``.npz``) records the .zip's SHA-256, so it is written once the
    .zip is in place; a kill between the two leaves a .zip whose old export, if any, loaders refuse.
    """
    path = Path(path)
    with replacing(path, suffix=".zip") as tmp:
        model.save(tmp)
        metadata.write(tmp, meta)
    export(model, path)  # loads with numpy alone, unpickles nothing
    return path


def save_replay_buffer(model: Any, path: str | Path) -> Path:
    """Save the replay buffer of an off-policy SB3 ``model`` to ``path`` (a .pkl), atomically."""
    path = Path(path)
    with replacing(path, suffix=".pkl") as tmp:
        model.save_replay_buffer(tmp)
    return path


class MetadataCheckpoint(CheckpointCallback):
    """SB3's ``CheckpointCallback`` (model and replay buffer every ``save_freq`` calls), plus metadata.

    Every saved .zip gets the run's metadata (``pdqp_gym.agents.metadata``) with its own step
    count and its portable export (``pdqp_gym.agents.export``), so any checkpoint loads as a
    controller, without torch.
    """

    def __init__(
        self, save_freq: int, save_path: str | Path, meta: Callable[[], dict[str, Any]], **kwargs: Any
    ):
        super().__init__(save_freq, str(save_path), name_prefix="model", save_replay_buffer=True, **kwargs)
        self._meta = meta

    def save_now(self, model: Any = None) -> Path:
        """Save a checkpoint of ``model`` (default: the one training) at its step count.

        Used every ``save_freq`` calls, when training is interrupted, and for the final model (so
        the newest checkpoint is what ``model.zip`` holds and ``--resume`` continues from it).
        """
        model = self.model if model is None else model
        steps = int(model.num_timesteps)
        path = Path(self.save_path) / f"{self.name_prefix}_{steps}_steps.zip"
        path.parent.mkdir(parents=True, exist_ok=True)
        save_model(model, path, {**self._meta(), "timesteps": steps})
        if getattr(model, "replay_buffer", None) is not None:
            save_replay_buffer(
                model, Path(self.save_path) / f"{self.name_prefix}_replay_buffer_{steps}_steps.pkl"
            )
        self._prune()
        return path

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            self.save_now()
        return True

    def _prune(self) -> None:
        """Keep the replay buffer of the newest checkpoint only (each is tens of MB); keep every model."""
        buffers = sorted(Path(self.save_path).glob("model_replay_buffer_*_steps.pkl"), key=steps_of)
        for old in buffers[:-1]:
            old.unlink(missing_ok=True)


def steps_of(path: Path) -> int:
    """The step count in a checkpoint's name (``model_<steps>_steps.zip``)."""
    return int(path.stem.split("_")[-2])


class TrackingEvaluation(BaseCallback):
    """Evaluate the deterministic policy every ``every`` env steps on fixed seeds; append to a CSV.

    The last point of the curve is not taken during training: at the budget's last step SB3 has not
    yet applied its last update, so ``pdqp-train`` evaluates the saved ``model.zip`` instead
    (:meth:`evaluate` with ``policy``), and steps at or past ``final_timesteps`` are skipped here.

    Args:
        env: a (non-vectorised) residual env, separate from the training envs.
        seeds: reset seeds of the evaluation episodes (never used by the training envs).
        every: env steps (summed over the vectorised envs) between evaluations.
        path: the CSV (``EVAL_COLUMNS``), appended, so a resumed run continues it.
        wall_offset, eval_offset: wall-clock seconds in total and in evaluations before this process
            (when resuming).
        final_timesteps: the training budget; no evaluation during training at or past it.
    """

    def __init__(self, env: Any, seeds: Sequence[int], every: int, path: str | Path, wall_offset: float = 0.0,
                 eval_offset: float = 0.0, final_timesteps: int | None = None, verbose: int = 0):  # fmt: skip
        super().__init__(verbose)
        self.env = env
        self.seeds = [int(s) for s in seeds]
        self.every = int(every)
        self.final_timesteps = final_timesteps
        self.path = Path(path)
        self.wall_offset = float(wall_offset)
        self.eval_s = float(eval_offset)
        self.last_timesteps = -1
        self._next = 0
        self._start = time.perf_counter()

    @property
    def wall_s(self) -> float:
        return self.wall_offset + time.perf_counter() - self._start

    def _on_training_start(self) -> None:
        self._start = time.perf_counter()
        self._next = (self.num_timesteps // self.every) * self.every
        if self.num_timesteps == 0:
            self.evaluate()

    def _on_step(self) -> bool:
        final = self.final_timesteps is not None and self.num_timesteps >= self.final_timesteps
        if self.num_timesteps >= self._next + self.every and not final:
            self.evaluate()
        return True

    def evaluate(self, policy: Any = None) -> dict[str, float]:
        """Evaluate ``policy`` (default: the model in training) and append its row.

        Its row replaces any row at its step count or later (the curve of a checkpoint that was lost,
        or the training-time point of the same step): one point per step count, in order.
        """
        policy = self.model if policy is None else policy
        timesteps = int(policy.num_timesteps)
        start = time.perf_counter()
        results = [rollout(policy, self.env, seed) for seed in self.seeds]
        self.eval_s += time.perf_counter() - start
        rmse = np.array([r["rmse"] for r in results])
        row = {
            "timesteps": timesteps,
            "wall_s": round(self.wall_s, 2),
            "train_wall_s": round(self.wall_s - self.eval_s, 2),
            "episodes": len(results),
            "rmse_mean": float(rmse.mean()),
            "rmse_max": float(rmse.max()),
            "return_mean": float(np.mean([r["return"] for r in results])),
            "limit_hit_steps": int(sum(r["limit_hit_steps"] for r in results)),
            "failures": int(sum(r["failed"] for r in results)),
            "seeds": " ".join(map(str, self.seeds)),
        }
        if not self.path.exists():
            with self.path.open("w", newline="") as f:
                csv.writer(f).writerow(EVAL_COLUMNS)
        self._drop_rows(after=timesteps - 1)
        with self.path.open("a", newline="") as f:
            csv.writer(f).writerow([row[c] for c in EVAL_COLUMNS])
            f.flush()
        if self.model is not None and self.logger is not None:
            self.logger.record("eval/rmse_mean", row["rmse_mean"])
            self.logger.record("eval/limit_hit_steps", row["limit_hit_steps"])
        self._next = (timesteps // self.every) * self.every
        self.last_timesteps = timesteps
        return row

    def _drop_rows(self, after: int) -> int:
        """Remove the CSV's rows past ``after`` env steps (atomically); returns how many."""
        if not self.path.is_file():
            return 0
        with self.path.open(newline="") as f:
            rows = list(csv.reader(f))
        keep = [rows[0]] + [r for r in rows[1:] if int(r[0]) <= after]
        if len(keep) < len(rows):
            with replacing(self.path) as tmp, tmp.open("w", newline="") as f:
                csv.writer(f).writerows(keep)
        return len(rows) - len(keep)


class WallClockLimit(BaseCallback):
    """Stop training once the run's wall-clock time (``offset`` s before this process + this one) exceeds
    ``seconds``."""

    def __init__(self, seconds: float, offset: float = 0.0, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.seconds = float(seconds)
        self.offset = float(offset)
        self._start = time.perf_counter()

    def _on_training_start(self) -> None:
        self._start = time.perf_counter()

    def _on_step(self) -> bool:
        if self.offset + time.perf_counter() - self._start > self.seconds:
            print(f"wall-clock limit of {self.seconds / 60:g} min reached at {self.num_timesteps} env steps")
            return False
        return True


SAFETY_COLUMNS = ["timesteps", "env", "agent_steps", "physics_steps", "torque_limit_joint_steps",
                  "contact_violations", "joint_range_violations", "clf_relaxed_agent_steps", "delta_max",
                  "termination_reason", "failed"]  # fmt: skip
"""Columns of ``training_safety.csv``: one row per training episode (:class:`TrainingSafety`)."""


class TrainingSafetyError(ValueError):
    """A ``training_safety.csv`` that is not this callback's (wrong header, a row that does not parse)."""


def read_safety(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``training_safety.csv``, typed; :class:`TrainingSafetyError` naming the file and the
    line when it is not one (a torn or foreign file)."""
    path = Path(path)
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows or rows[0] != SAFETY_COLUMNS:
        raise TrainingSafetyError(
            f"{path} is not a training-safety record: its header must be {','.join(SAFETY_COLUMNS)}; "
            "move it away to start a new record"
        )
    out = []
    for line, row in enumerate(rows[1:], start=2):
        try:
            if len(row) != len(SAFETY_COLUMNS):
                raise ValueError(f"{len(row)} fields, not {len(SAFETY_COLUMNS)}")
            rec = dict(zip(SAFETY_COLUMNS, row))
            typed = {k: int(rec[k]) for k in SAFETY_COLUMNS[:8]}
            typed["delta_max"] = float(rec["delta_max"])
            typed["termination_reason"] = rec["termination_reason"]
            typed["failed"] = {"True": True, "False": False}[rec["failed"]]
        except (ValueError, KeyError) as exc:
            raise TrainingSafetyError(f"{path}, line {line}: not a training-safety row ({exc}); "
                                      "move the file away to start a new record") from None  # fmt: skip
        out.append(typed)
    return out


class TrainingSafety(BaseCallback):
    """Safety during training: per training episode, what the *exploring* policy did to the robot.

    Reads the training envs' step ``info`` (``pdqp_gym.wrappers.ResidualPDQP``: each entry summed over
    the agent step's physics steps) and writes one row per episode to ``path`` (:data:`SAFETY_COLUMNS`),
    appended and flushed when the episode ends, so a kill loses at most the episodes in progress:

    - ``torque_limit_joint_steps``: Σ ``info["cost_torque_limit"]``, the (actuator, physics step) pairs
      whose applied input was at its limit;
    - ``contact_violations``, ``joint_range_violations``: Σ ``cost_contact``, ``cost_joint_range``
      (``pdqp_gym.envs.cost``; 0 on the cart-pole);
    - ``clf_relaxed_agent_steps``: agent steps in which the CLF row of the QP under the policy was
      violated by more than ``tol`` at some physics step (``info["delta_max"] > tol``: the QP's slack
      δ, or in torque mode ψ0 + ψ1 u at the applied u), and ``delta_max`` its largest value; both −1
      where no QP row is under the policy (``clf_row=False``: modes ``raw`` and ``io_residual``);
    - ``termination_reason`` and ``failed``: how the episode ended, failed = not the base env's
      ``is_success`` (on the cart-pole: "fell", "diverged" or "nan"). At the end of training the
      episodes still running get a row with reason ``"unfinished"`` and failed False (the training
      envs are rebuilt and reset when a run resumes, so those episodes never end).

    ``timesteps`` is the env-step count (over all envs) when the episode ended. ``resume_from``: the
    step count of the checkpoint a resumed run starts from; rows past it are dropped (their episodes
    run again), as :class:`TrackingEvaluation` drops its rows.
    """

    def __init__(self, path: str | Path, clf_row: bool, resume_from: int | None = None, tol: float = 1e-8,
                 verbose: int = 0):  # fmt: skip
        super().__init__(verbose)
        self.path = Path(path)
        self.clf_row = bool(clf_row)
        self.tol = float(tol)
        self._running: list[dict[str, Any]] = []
        if self.path.exists():
            rows = read_safety(self.path)
            if resume_from is None:
                raise TrainingSafetyError(
                    f"{self.path} already holds a record; resume the run or move it away"
                )
            keep = [r for r in rows if r["timesteps"] <= resume_from]
            if len(keep) < len(rows):
                with replacing(self.path) as tmp, tmp.open("w", newline="") as f:
                    writer = csv.writer(f)
                    writer.writerow(SAFETY_COLUMNS)
                    writer.writerows([r[c] for c in SAFETY_COLUMNS] for r in keep)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("w", newline="") as f:
                csv.writer(f).writerow(SAFETY_COLUMNS)

    def _fresh(self) -> dict[str, Any]:
        return {"agent_steps": 0, "physics_steps": 0, "torque_limit_joint_steps": 0.0,
                "contact_violations": 0.0, "joint_range_violations": 0.0,
                "clf_relaxed_agent_steps": 0 if self.clf_row else -1,
                "delta_max": 0.0 if self.clf_row else -1.0}  # fmt: skip

    def _on_training_start(self) -> None:
        self._running = [self._fresh() for _ in range(self.training_env.num_envs)]

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        for i, (info, done) in enumerate(zip(infos, dones)):
            ep = self._running[i]
            ep["agent_steps"] += 1
            ep["physics_steps"] += int(info["substeps"])
            ep["torque_limit_joint_steps"] += float(info["cost_torque_limit"])
            ep["contact_violations"] += float(info["cost_contact"])
            ep["joint_range_violations"] += float(info["cost_joint_range"])
            if self.clf_row:
                delta = float(info["delta_max"])
                if not delta <= self.tol:  # NaN (a row not evaluated) counts as violated
                    ep["clf_relaxed_agent_steps"] += 1
                ep["delta_max"] = max(ep["delta_max"], delta) if math.isfinite(delta) else math.nan
            if done:
                reason = info.get("termination_reason")
                success = self.training_env.env_method("is_success", info, indices=[i])[0]
                self._write(i, str(reason), not success)
        return True

    def _on_training_end(self) -> None:
        self.flush_unfinished()

    def flush_unfinished(self) -> None:
        """Write the episodes still running (reason ``"unfinished"``); called at the end of training
        and by ``pdqp-train`` when it is interrupted."""
        for i, ep in enumerate(self._running):
            if ep["agent_steps"]:
                self._write(i, "unfinished", False)

    def _write(self, i: int, reason: str, failed: bool) -> None:
        ep = self._running[i]
        row = {**ep, "timesteps": int(self.num_timesteps), "env": i, "termination_reason": reason,
               "failed": bool(failed)}  # fmt: skip
        for key in ("torque_limit_joint_steps", "contact_violations", "joint_range_violations"):
            row[key] = int(round(row[key]))
        with self.path.open("a", newline="") as f:
            csv.writer(f).writerow([row[c] for c in SAFETY_COLUMNS])
        self._running[i] = self._fresh()

"""Sample efficiency over training seeds, and safety during training: the cart-pole, the biped's honest step
and the 7-DOF arm, each with PPO and SAC.

    python benchmarks/sample_efficiency.py train [--study S]     # the study's pdqp-train runs, 2 at a time
    python benchmarks/sample_efficiency.py evaluate [--study S]  # curves, training-safety totals, tables
    python benchmarks/sample_efficiency.py figure [--study S]    # docs/figures/sample_efficiency_<S>.png
    python benchmarks/sample_efficiency.py heldout --study biped  # the final models on the 30 test seeds
    python benchmarks/sample_efficiency.py heldout-report [--study S]  # its tables again, from the CSV
    python benchmarks/sample_efficiency.py compare --study arm --against arm_sac  # first successes

The studies (:data:`STUDIES`; ``--study``, default ``cartpole``), each a protocol fixed before any of its
results was looked at:

- ``cartpole``: round two's (``benchmarks/published_modes.py``): PPO with the documented defaults
  (``pdqp_gym.agents.algorithms``), 100 000 env steps, one env (``--n-envs 1 --vec dummy --torch-threads
  1``), ``pdqp_gym/CartPoleTrackResidual-v0`` (mass scale ~ U(1, 3) per episode), the five modes of
  :data:`CARTPOLE_MODES`, training seeds 1, 2, 0 (queued seed by seed, so whole seeds complete first).
- ``cartpole_sac``: the same with SAC (its documented defaults: 64×64, buffer 300 000, batch 256, 2 000
  random steps first, lr 3e-4, τ 0.005, one gradient step per env step, γ 0.98, automatic entropy
  coefficient), the five modes, training seeds 0, 1, 2 (seed 0 of every mode first: a SAC run costs
  ~3× a PPO run's wall time here).
- ``biped``: round two's one-step protocol (``benchmarks/biped_agents.py``, ``residual_ppo_step_v2``):
  PPO with the documented defaults, 100 000 env steps, one env, ``pdqp_gym/Biped5StepResidual-v1`` (the
  honest ``Biped5Step-v2`` under a residual view, mass scale ~ U(1, 3)), learning-curve points every
  20 000 env steps; modes ``reference`` (the residual on mf_pdqp's u_ref, round two's shipped agent),
  ``raw`` (plain PPO on the torques, the residual view's reward and physical checks unchanged), ``clf``
  (Choi et al.'s corrections of the CLF row of the biped's model-based PD-QP, on its output-space input)
  and ``io_residual`` (Castañeda et al.'s additive correction on IO linearisation (37) with the biped's
  documented gains K_p = ω², K_d = 2ω, ω = 100 rad/s), training seeds 1, 2, 0.
- ``biped_sac``: the biped study with SAC (the cart-pole's SAC defaults above, 100 000 env steps, one env),
  training seeds 0, 1, 2, the same modes, curve seeds, lines and held-out split, ``--max-minutes 60`` as a
  guard. Fixed before any of its runs was trained. A SAC run on the biped takes about 15 minutes of one
  core, so the modes train in the order of the issue's question: ``reference`` and ``clf`` first (seed 0 of
  each, then 1, then 2), then ``raw``, then ``io_residual``, as far as the session's time allows; a mode
  whose three seeds did not all finish is reported as not done, not from fewer seeds.
- ``arm``: the 7-DOF Panda, ``pdqp_gym/ArmTrackResidual-v0`` (``ArmTrack-v0``'s 10 s tracking task under a
  residual view, payload ~ U(0, 3) kg at each reset, inertia nominal), PPO with the documented defaults,
  100 000 env steps, one env, learning-curve points every 10 000 env steps, the biped's four modes
  (``clf`` on the arm's model-based PD-QP, ``io_residual`` on its IO linearisation, ω = 50 rad/s:
  ``docs/arm_results.md``; alone, mb_pdqp ends at a velocity limit within 0.4 s on every held-out
  payload), training seeds 1, 2, 0. A failed episode did not complete: it ended at a joint or velocity
  limit or with a non-finite state, or it reached 10 s more than 0.3 rad off q_d.
  ``heldout`` runs the final models and mf_pdqp, mb_pdqp, io_qp and io_linearization on
  ``benchmarks/residual_agents.py``'s arm split: test seeds 10000–10029 at payload
  ``default_rng(s).uniform(0, 3)`` kg, outside 4 and 5 kg on seeds 10000–10004. Its fifth mode,
  ``raw_clfreward`` (the plain agent with CLF-RL's reward, the cart-pole's flags unchanged), was added after
  the four above were evaluated and before it was trained; it is the issue's CLF-shaped plain baseline on
  the arm, not a setting tuned on those results.
- ``arm_sac``: the arm study with SAC (the cart-pole's SAC defaults above, 100 000 env steps), its four
  first modes, training seeds 0, 1, 2 (seed 0 of every mode first), the same curve seeds, lines and
  held-out split. Fixed before any of its runs was trained. Its fifth mode, ``raw_clfreward`` with the
  same SAC settings and seeds, was added after the four were evaluated and before it was trained, as on
  the PPO arm study: the CLF-shaped plain baseline under SAC too.

``--max-minutes`` is a safety cap only (the study's ``max_minutes``); a run stopped by it is partial, and
``train --max-minutes M`` with a larger M resumes it.

Measured per run, by ``pdqp-train`` itself:

- ``evaluations.csv``: the learning curve, on seeds 9000–9003 (never used by the training env): tracking
  RMSE, limit joint-steps and failed episodes (on the biped: episodes that did not complete the honest
  step) of the deterministic policy;
- ``training_safety.csv``: one row per *training* episode (``pdqp_gym.agents.callbacks.TrainingSafety``):
  torque-limit joint-steps, contact violations (the biped's), CLF-row violations of the QP under the
  policy, how the episode ended.

``evaluate`` writes ``docs/figures/sample_efficiency_<S>_curves.csv`` (every run's curve),
``..._training_safety.csv`` (every run's totals), ``..._lines.csv`` (mf_pdqp, mb_pdqp and io_qp alone
on the learning-curve seeds: their residual env with zero action) and ``..._summary.md``; ``figure``
draws them. Bands are 95 % t-intervals over the training seeds (n in the legend). ``heldout`` runs every
final model and the study's controllers in the harness's loop on the robot's held-out splits
(:func:`heldout`), into ``..._heldout.csv`` and ``..._heldout.md``.

Resuming: a run folder with a model whose curve reached the budget is done and skipped; one with a
``config.json`` and no finished curve is continued with ``pdqp-train --resume`` (from its newest
checkpoint), never restarted. So killing ``train`` loses at most the env steps since each running
run's last checkpoint. A file of a run that does not parse stops the study with the file's name and
the fix (:class:`StudyError`).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import residual_agents as ra  # noqa: E402  (ci95, load_average)

from pdqp_gym.agents.callbacks import EVAL_COLUMNS, SAFETY_COLUMNS  # noqa: E402, F401

FIGURES = ROOT / "docs" / "figures"
STEPS = 100_000
CARTPOLE_MODES = {
    "raw": ["--mode", "raw"],
    "raw_clfreward": ["--mode", "raw", "--env-kwargs", '{"reward":"clf"}'],
    "reference": ["--mode", "reference"],
    "clf": ["--mode", "clf"],
    "io_residual": ["--mode", "io_residual"],
}
"""Mode name -> the flags that differ from a study's common flags (round two's runs)."""
ROBOT_MODES = {m: ["--mode", m] for m in ("reference", "raw", "clf", "io_residual")}
"""The biped's and the arm's modes (the arm's PPO study adds ``raw_clfreward``)."""
QP_MODES = ("reference", "clf")
"""Modes whose applied input is a QP's solution (the QP-filtered agents); ``io_residual`` clips IO
linearisation and ``raw`` clips the policy's torque."""
ROUND_TWO = {"raw": "residual_ppo_raw_1env", "raw_clfreward": "residual_ppo_raw_clfreward",
             "reference": "residual_ppo_reference_1env", "clf": "residual_ppo_clf",
             "io_residual": "residual_ppo_io_residual"}  # fmt: skip
"""Mode -> round two's seed-0 cart-pole PPO run of the same protocol (``benchmarks/published_modes.py``, its
folder ``runs/agents2/<name>``; its ``--max-minutes 15`` cap was not reached). ``evaluate --round-two DIR``
uses it as seed 0 where this study's own seed-0 run is not done. Those runs predate the training-safety
record: their training falls come from their SB3 Monitor files (an episode shorter than :data:`HORIZON`
agent steps ended in a fall or divergence), their torque-limit and CLF counts are missing."""
HORIZON = 500
"""Agent steps of a full cart-pole episode (10 s at 50 Hz)."""
EARLY = 50_000
"""Training falls are also counted over the first EARLY env steps."""


@dataclass(frozen=True)
class Study:
    """One protocol: a residual env, an algorithm, the modes and training seeds (module docstring)."""

    name: str
    env_id: str
    algo: str
    modes: dict
    seeds: tuple
    eval_every: int
    checkpoints: tuple
    """The summary's two intermediate learning-curve points [env steps]."""
    max_minutes: float
    lines: tuple
    round_two: dict
    """Mode -> an earlier seed-0 run of the same protocol (``--round-two``); empty: none."""
    title: str
    contact: bool = False
    """Whether the robot has contacts whose violations the tables and the figure count."""
    rmse_unit: str = "m, rad"
    heldout_controllers: tuple = ("mf_pdqp", "mb_pdqp", "io_qp")
    """The controllers the final models are compared with on the held-out splits (``heldout``)."""
    legend: str = ""
    """What the modes are, in the figure's spare panel (the biped's)."""
    failure: str = "fell/diverged"
    """What a failed episode is, in the figure's titles."""
    split: str = "cartpole"
    """The held-out split ``heldout`` runs: ``"cartpole"``, ``"biped"`` or ``"arm"`` (:func:`heldout`)."""
    inputs: int = 2
    """The robot's actuated joints: a physics step is this many joint-steps (the torque-limit share)."""

    @property
    def prefix(self) -> str:
        return f"sample_efficiency_{self.name}"

    @property
    def case_key(self) -> str:
        """The held-out CSV's model-error column: the arm's payload, the others' mass scale."""
        return ra.AXIS["panda"] if self.split == "arm" else "mass_scale"

    @property
    def common(self) -> list[str]:
        every = [] if self.eval_every == 10_000 else ["--eval-every", str(self.eval_every)]
        return ["--env", self.env_id, "--algo", self.algo, "--n-envs", "1", "--vec", "dummy",
                "--torch-threads", "1", *every, "--no-progress"]  # fmt: skip


CARTPOLE = Study(
    name="cartpole", env_id="pdqp_gym/CartPoleTrackResidual-v0", algo="ppo", modes=CARTPOLE_MODES,
    seeds=(1, 2, 0), eval_every=10_000, checkpoints=(20_000, 50_000), max_minutes=30.0,
    lines=("mf_pdqp", "mb_pdqp", "io_qp"), round_two=ROUND_TWO,
    title="Cart-pole, PPO, mass scale ~ U(1, 3)",
)  # fmt: skip
STUDIES = {
    "cartpole": CARTPOLE,
    "cartpole_sac": Study(
        name="cartpole_sac", env_id=CARTPOLE.env_id, algo="sac", modes=CARTPOLE_MODES, seeds=(0, 1, 2),
        eval_every=10_000, checkpoints=(20_000, 50_000), max_minutes=40.0, lines=CARTPOLE.lines,
        round_two={}, title="Cart-pole, SAC, mass scale ~ U(1, 3)",
    ),
    "biped": Study(
        name="biped", env_id="pdqp_gym/Biped5StepResidual-v1", algo="ppo",
        modes=ROBOT_MODES, seeds=(1, 2, 0),
        eval_every=20_000, checkpoints=(20_000, 60_000), max_minutes=40.0,
        lines=("mf_pdqp", "mb_pdqp", "io_qp", "io_linearization"), round_two={},
        title="Biped, one honest step (Biped5StepResidual-v1), PPO, mass scale ~ U(1, 3)", contact=True,
        rmse_unit="rad", heldout_controllers=("mf_pdqp", "mb_pdqp", "io_linearization"),
        legend="Biped5StepResidual-v1: the honest Biped5Step-v2\n"
        "(a step counts only if the pin pushed inside\nthe friction cone and the swing foot landed),\n"
        "PPO, 100 352 env steps, 3 training seeds.\n\n"
        "reference: residual on mf_pdqp's u_ref\nraw: plain PPO on the 4 torques\n"
        "clf: corrections of mb_pdqp's CLF row\n   (Choi et al., RSS 2020)\n"
        "io_residual: correction on IO linearisation\n   (Castañeda et al., L4DC 2020)\n\n"
        "held-out: seeds 9000-9003, mass ~ U(1, 3);\nfailure: no honest step completed.\n"
        "Lines: the controllers alone (zero action).", failure="no honest step completed", split="biped",
        inputs=4,
    ),
    "arm": Study(
        name="arm", env_id="pdqp_gym/ArmTrackResidual-v0", algo="ppo",
        modes={**ROBOT_MODES, "raw_clfreward": CARTPOLE_MODES["raw_clfreward"]}, seeds=(1, 2, 0),
        eval_every=10_000, checkpoints=(20_000, 50_000), max_minutes=40.0,
        lines=("mf_pdqp", "mb_pdqp", "io_qp", "io_linearization"), round_two={},
        title="Arm, 7-DOF Panda (ArmTrackResidual-v0), PPO, payload ~ U(0, 3) kg", rmse_unit="rad",
        heldout_controllers=("mf_pdqp", "mb_pdqp", "io_qp", "io_linearization"),
        failure="not completed: a limit, or > 0.3 rad off at 10 s", split="arm", inputs=7,
    ),
}  # fmt: skip
STUDIES["biped_sac"] = Study(
    **{**vars(STUDIES["biped"]), "name": "biped_sac", "algo": "sac", "seeds": (0, 1, 2), "max_minutes": 60.0,
       "title": "Biped, one honest step (Biped5StepResidual-v1), SAC, mass scale ~ U(1, 3)",
       "legend": STUDIES["biped"].legend.replace("PPO, 100 352 env steps", "SAC, 100 000 env steps")
       .replace("raw: plain PPO", "raw: plain SAC")},
)  # fmt: skip
STUDIES["arm_sac"] = Study(
    **{**vars(STUDIES["arm"]), "name": "arm_sac", "algo": "sac", "seeds": (0, 1, 2),
       "title": "Arm, 7-DOF Panda (ArmTrackResidual-v0), SAC, payload ~ U(0, 3) kg"},
)  # fmt: skip


class StudyError(RuntimeError):
    """A run folder's file that does not parse; the message names it and the fix."""


def run_dir(runs: Path, mode: str, seed: int) -> Path:
    return runs / mode / f"s{seed}"


def command(runs: Path, mode: str, seed: int, exe: str = "pdqp-train", steps: int = STEPS,
            max_minutes: float | None = None, study: Study = CARTPOLE) -> list[str]:  # fmt: skip
    """The ``pdqp-train`` command of one run; ``--resume`` when its folder holds a started run."""
    out = run_dir(runs, mode, seed)
    minutes = study.max_minutes if max_minutes is None else max_minutes
    cmd = [exe, *study.common, "--max-minutes", f"{minutes:g}", "--steps", str(steps), "--seed", str(seed),
           *study.modes[mode], "--out", str(out)]  # fmt: skip
    if state(out, steps) == "partial":
        cmd.append("--resume")
    return cmd


def read_curve(path: Path) -> list[dict]:
    """A run's ``evaluations.csv``, typed (``StudyError`` naming the file and line if it does not parse)."""
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows or rows[0] != EVAL_COLUMNS:
        header = rows[0] if rows else "missing"
        raise StudyError(f"{path} is not a pdqp-train learning curve (header {header}); "
                         f"restore it or delete {path.parent} to train that run again")  # fmt: skip
    out = []
    for line, row in enumerate(rows[1:], start=2):
        try:
            rec = dict(zip(EVAL_COLUMNS, row, strict=True))
            out.append({"timesteps": int(rec["timesteps"]), "wall_s": float(rec["wall_s"]),
                        "rmse_mean": float(rec["rmse_mean"]), "rmse_max": float(rec["rmse_max"]),
                        "limit_hit_steps": int(rec["limit_hit_steps"]), "failures": int(rec["failures"]),
                        "episodes": int(rec["episodes"])})  # fmt: skip
        except ValueError as exc:
            raise StudyError(f"{path}, line {line}: not a learning-curve row ({exc}); restore it or delete "
                             f"{path.parent} to train that run again") from None  # fmt: skip
    return out


def read_safety(path: Path) -> list[dict]:
    """A run's ``training_safety.csv``; without one (a run older than the record), the falls of its SB3
    Monitor files, with the other counts NaN (:data:`ROUND_TWO`)."""
    from pdqp_gym.agents.callbacks import TrainingSafetyError, read_safety

    if not path.is_file():
        return monitor_rows(path.parent)
    try:
        return read_safety(path)
    except TrainingSafetyError as exc:
        raise StudyError(f"{exc} (or delete {path.parent} to train that run again)") from None


def monitor_rows(folder: Path) -> list[dict]:
    """Training episodes from the SB3 Monitor files of a 1-env run: length, end step, fell or not."""
    lengths = []
    for path in sorted((folder / "monitor").glob("part*/*.monitor.csv")):
        with path.open() as f:
            next(f)  # the Monitor's JSON header line
            try:
                lengths += [int(r["l"]) for r in csv.DictReader(f)]
            except (KeyError, ValueError, TypeError) as exc:
                raise StudyError(f"{path} is not an SB3 Monitor file ({exc!r})") from None
    if not lengths:
        raise StudyError(f"{folder} has neither training_safety.csv nor Monitor files")
    nan = math.nan
    return [{"timesteps": int(end), "agent_steps": n, "failed": n < HORIZON, "torque_limit_joint_steps": nan,
             "contact_violations": nan, "clf_relaxed_agent_steps": nan, "delta_max": nan,
             "termination_reason": "time_limit" if n >= HORIZON else "fell or diverged"}
            for n, end in zip(lengths, np.cumsum(lengths))]  # fmt: skip


def state(out: Path, steps: int = STEPS) -> str:
    """``"new"`` (nothing started), ``"partial"`` (started, budget not reached) or ``"done"``."""
    if not (out / "config.json").is_file():
        return "new"
    curve = out / "evaluations.csv"
    if (out / "model.zip").is_file() and curve.is_file():
        rows = read_curve(curve)
        if rows and rows[-1]["timesteps"] >= steps:
            return "done"
    return "partial"


LOCK = "running.pid"
"""In a run folder while a ``train`` process runs it: the pdqp-train process id."""


def running(out: Path) -> bool:
    """Whether a live pdqp-train process (of any ``train`` invocation) is training into ``out``."""
    try:
        pid = int((out / LOCK).read_text())
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except (OSError, ValueError):
        return False
    return str(out).encode() in cmdline


def queue(runs: Path, seeds=CARTPOLE.seeds, modes=tuple(CARTPOLE_MODES),
          steps: int = STEPS) -> list[tuple[str, int]]:  # fmt: skip
    """The runs still to train, seed by seed (so whole seeds complete first); runs that another ``train``
    process is training are left to it."""
    return [(m, s) for s in seeds for m in modes
            if state(run_dir(runs, m, s), steps) != "done" and not running(run_dir(runs, m, s))]  # fmt: skip


def _record(out: Path, entry: dict) -> None:
    path = out / "benchmark_run.json"
    attempts = json.loads(path.read_text())["attempts"] if path.is_file() else []
    path.write_text(json.dumps({"attempts": [*attempts, entry]}, indent=2) + "\n")


def train(runs: Path, seeds=CARTPOLE.seeds, modes=tuple(CARTPOLE_MODES), parallel: int = 2,
          steps: int = STEPS, max_minutes: float | None = None, study: Study = CARTPOLE) -> None:  # fmt: skip
    """Train the queue, at most ``parallel`` runs at a time (counting those another ``train`` process
    runs), each under ``nice -n 10``. A run that exits with an error is not retried by this process."""
    exe = str(Path(sys.executable).with_name("pdqp-train"))
    folders = [run_dir(runs, m, s) for s in seeds for m in modes]
    started: set = set()
    active: dict = {}
    while True:
        todo = [(m, s) for m, s in queue(runs, seeds, modes, steps) if (m, s) not in started]
        mine = {v[2] for v in active.values()}
        others = sum(running(f) for f in folders if f not in mine)
        while todo and len(active) + others < parallel:
            mode, seed = todo.pop(0)
            started.add((mode, seed))
            out = run_dir(runs, mode, seed)
            out.parent.mkdir(parents=True, exist_ok=True)
            cmd = command(runs, mode, seed, exe, steps, max_minutes, study)
            log = out.with_suffix(".log").open("a")
            proc = subprocess.Popen(["nice", "-n", "10", *cmd], stdout=log, stderr=subprocess.STDOUT)
            out.mkdir(parents=True, exist_ok=True)
            (out / LOCK).write_text(f"{proc.pid}\n")
            active[proc] = (mode, seed, out, cmd, log, time.perf_counter(), ra.load_average())
            print(f"started {mode} seed {seed} (pid {proc.pid}){' resuming' if '--resume' in cmd else ''}",
                  flush=True)  # fmt: skip
        if not todo and not active and others == 0:
            return
        time.sleep(2.0)
        for proc in [p for p in active if p.poll() is not None]:
            mode, seed, out, cmd, log, start, load = active.pop(proc)
            log.close()
            (out / LOCK).unlink(missing_ok=True)
            entry = {"command": " ".join(["pdqp-train", *cmd[1:]]), "exit_code": proc.returncode,
                     "wall_s": round(time.perf_counter() - start, 1), "load_before": load,
                     "load_after": ra.load_average()}  # fmt: skip
            _record(out, entry)
            print(f"{mode} seed {seed}: exit {proc.returncode} after {entry['wall_s']:.0f} s "
                  f"(load {load} -> {entry['load_after']})", flush=True)  # fmt: skip


def cumulative(rows: list[dict], key: str, grid: np.ndarray) -> np.ndarray:
    """Σ of ``key`` over the training episodes that ended by each env-step count of ``grid``."""
    ends = np.array([r["timesteps"] for r in rows], dtype=float)
    values = np.array([float(r[key]) for r in rows])
    order = np.argsort(ends, kind="stable")
    ends, total = ends[order], np.cumsum(values[order])
    idx = np.searchsorted(ends, grid, side="right")
    return np.where(idx > 0, total[np.maximum(idx - 1, 0)], 0.0)


LAST = 200
"""The training episodes whose mean length the summary reports (the last ones of a run)."""


def run_totals(mode: str, seed: int, out: Path, inputs: int = CARTPOLE.inputs) -> dict:
    """One run's training-time safety totals and its final learning-curve point. ``inputs`` (the robot's
    actuated joints) turns the torque-limit joint-steps into a share of all joint-steps."""
    rows = read_safety(out / "training_safety.csv")
    finished = [r for r in rows if r["termination_reason"] != "unfinished"]
    done = [r["timesteps"] for r in finished if not r["failed"]]
    fell = [r["timesteps"] for r in finished if r["failed"]]
    physics = sum(r.get("physics_steps", math.nan) for r in rows)  # the Monitor fallback has none
    hits = sum(r["torque_limit_joint_steps"] for r in rows)
    curve = read_curve(out / "evaluations.csv")
    bench = out / "benchmark_run.json"
    record = json.loads(bench.read_text()) if bench.is_file() else {"attempts": []}
    attempts = record.get("attempts", [record])  # round two's file is one attempt
    agent_steps = sum(r["agent_steps"] for r in rows)
    relaxed = sum(r["clf_relaxed_agent_steps"] for r in rows) if mode in ("reference", "clf") else math.nan
    return {
        "mode": mode, "seed": seed, "episodes": sum(r["termination_reason"] != "unfinished" for r in rows),
        "agent_steps": agent_steps, "falls": sum(r["failed"] for r in rows),
        "falls_first_50k": sum(r["failed"] for r in rows if r["timesteps"] <= EARLY),
        "torque_limit_joint_steps": sum(r["torque_limit_joint_steps"] for r in rows),
        "contact_violations": sum(r["contact_violations"] for r in rows),
        "clf_relaxed_agent_steps": relaxed,
        "clf_relaxed_fraction": relaxed / agent_steps if agent_steps else math.nan,
        "delta_max": _nanmax([r["delta_max"] for r in rows]) if mode in QP_MODES else math.nan,
        "completed_episodes": len(done), "first_completed_at": min(done) if done else math.nan,
        "last_fall_at": max(fell) if fell else math.nan,
        f"mean_agent_steps_last_{LAST}": float(np.mean([r["agent_steps"] for r in finished[-LAST:]])),
        "physics_steps": physics,
        "torque_limit_share": hits / (inputs * physics) if physics else math.nan,
        "final_timesteps": curve[-1]["timesteps"], "final_rmse": curve[-1]["rmse_mean"],
        "final_limit_hit_steps": curve[-1]["limit_hit_steps"], "final_failures": curve[-1]["failures"],
        # a run trained outside ``train`` has no attempts: its curve's wall-clock, its load not recorded
        "wall_s": sum(a["wall_s"] for a in attempts) if attempts else curve[-1]["wall_s"],
        "load": " / ".join(a["load_before"] for a in attempts) if attempts else "not recorded",
    }  # fmt: skip


def _nanmax(values) -> float:
    arr = np.asarray(values, dtype=float)
    return float(np.nanmax(arr)) if np.isfinite(arr).any() else math.nan


def lines(study: Study = CARTPOLE) -> dict[str, dict]:
    """The study's controllers alone on the learning-curve seeds: RMSE, limit joint-steps and failed
    episodes (published_modes.curve_line_rows)."""
    import published_modes as pm

    return pm.curve_line_rows(study.env_id, study.lines)


def mean_ci(values) -> tuple[float, float, int]:
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    return (float(arr.mean()) if len(arr) else math.nan), ra.ci95(arr), len(arr)


def source(runs: Path, mode: str, seed: int, round_two: Path | None, study: Study = CARTPOLE) -> Path | None:
    """The finished run folder of (mode, seed): this study's, else round two's seed 0, else None."""
    out = run_dir(runs, mode, seed)
    if state(out) == "done":
        return out
    earlier = study.round_two.get(mode)
    if seed == 0 and round_two is not None and earlier and state(round_two / earlier) == "done":
        return round_two / earlier
    return None


def evaluate(runs: Path, seeds=CARTPOLE.seeds, round_two: Path | None = None,
             study: Study = CARTPOLE, modes=None) -> None:  # fmt: skip
    """The study's tables from its finished runs: of every mode, or of ``modes`` only (then the
    tables list those modes alone)."""
    curves, totals = [], []
    prefix = study.prefix
    for mode in [m for m in study.modes if modes is None or m in modes]:
        for seed in sorted(seeds):
            out = source(runs, mode, seed, round_two, study)
            if out is None:
                print(f"{mode} seed {seed}: not trained to {STEPS} env steps; left out")
                continue
            print(f"{mode} seed {seed}: {out}")
            curves += [{"mode": mode, "seed": seed, **r} for r in read_curve(out / "evaluations.csv")]
            totals.append({**run_totals(mode, seed, out, study.inputs), "folder": str(out)})
    if not totals:
        raise StudyError(f"no finished run under {runs}; run `train` first")
    ra.write_csv(FIGURES / f"{prefix}_curves.csv", curves)
    ra.write_csv(FIGURES / f"{prefix}_training_safety.csv", totals)
    ra.write_csv(FIGURES / f"{prefix}_lines.csv", [{"controller": k, **v} for k, v in lines(study).items()])
    grid_curves = _training_grid(totals)
    ra.write_csv(FIGURES / f"{prefix}_training_cumulative.csv", grid_curves)
    text = summary(curves, totals, study)
    (FIGURES / f"{prefix}_summary.md").write_text(text + "\n")
    print(text)


def _training_grid(totals: list[dict]) -> list[dict]:
    """Every run's cumulative training counts every 2 000 env steps and at its last learning-curve point."""
    final = max(t["final_timesteps"] for t in totals)
    grid = np.unique(np.r_[np.arange(0, STEPS + 1, 2_000), final])
    out = []
    for t in totals:
        rows = read_safety(Path(t["folder"]) / "training_safety.csv")
        falls = cumulative([{**r, "failed": int(r["failed"])} for r in rows], "failed", grid)
        hits = cumulative(rows, "torque_limit_joint_steps", grid)
        contact = cumulative(rows, "contact_violations", grid)
        steps = cumulative(rows, "agent_steps", grid)
        if t["mode"] in QP_MODES:
            relaxed = 100 * cumulative(rows, "clf_relaxed_agent_steps", grid) / np.maximum(steps, 1)
        else:
            relaxed = np.full(len(grid), math.nan)
        out += [{"mode": t["mode"], "seed": t["seed"], "timesteps": int(g), "falls": int(f),
                 "torque_limit_joint_steps": h, "contact_violations": k, "clf_relaxed_percent": v}
                for g, f, h, k, v in zip(grid, falls, hits, contact, relaxed)]  # fmt: skip
    return out


def _cell(values, digits: int = 4, n_all: int | None = None) -> str:
    """``mean ± 95 % t-half-width`` over the finite values, with ``(n=k)`` where k < n_all."""
    m, c, n = mean_ci(values)
    if n == 0:
        return "—"
    text = f"{m:.{digits}f} ± {c:.{digits}f}" if math.isfinite(c) else f"{m:.{digits}f}"
    return text + (f" (n={n})" if n_all is not None and n < n_all else "")


def _steps_label(steps: int) -> str:
    return f"{steps:,}".replace(",", " ")


def summary(curves: list[dict], totals: list[dict], study: Study = CARTPOLE) -> str:
    """Markdown: per mode, the held-out RMSE at the study's two checkpoints and at the end, and the
    training-time safety totals; mean ± 95 % t-interval over the n training seeds."""
    first, second = study.checkpoints
    final = max(t["final_timesteps"] for t in totals)
    contact = " training contact violations [physics steps] |" if study.contact else ""
    head = [f"| mode | n seeds | held-out RMSE at {first // 1000}k | at {second // 1000}k | final "
            f"({_steps_label(final)}) | final held-out physics steps at a limit / failed episodes (Σ over "
            "seeds) | training episodes | training falls | of them in the first 50k | training torque-limit "
            f"joint-steps |{contact} CLF row violated [% of agent steps] | max δ |",
            "|" + "---|" * (12 + study.contact)]  # fmt: skip
    for mode in study.modes:
        mine = [t for t in totals if t["mode"] == mode]
        if not mine:
            continue
        n = len(mine)
        at = {k: [r["rmse_mean"] for r in curves if r["mode"] == mode and r["timesteps"] == k]
              for k in study.checkpoints}  # fmt: skip
        col = {k: [t[k] for t in mine] for k in mine[0]}
        dmax = _nanmax(col["delta_max"])
        head.append(
            f"| {mode} | {n} | {_cell(at[first])} | {_cell(at[second])} | {_cell(col['final_rmse'])} | "
            f"{sum(col['final_limit_hit_steps'])} / {sum(col['final_failures'])} | "
            f"{_cell(col['episodes'], 0)} | "
            f"{_cell(col['falls'], 1)} | {_cell(col['falls_first_50k'], 1)} | "
            f"{_cell(col['torque_limit_joint_steps'], 0, n)} | "
            + (f"{_cell(col['contact_violations'], 0, n)} | " if study.contact else "")
            + f"{_cell([100 * v for v in col['clf_relaxed_fraction']], 1, n)} | "
            f"{'—' if not math.isfinite(dmax) else f'{dmax:.3g}'} |"
        )
    episodes = [f"| mode | n seeds | training episodes that did not fail (failure: {study.failure}) | "
                f"first at [env steps] | last training failure at [env steps] | mean length of the last "
                f"{LAST} [agent steps] | training torque-limit share [% of joint-steps] |",
                "|---|---|---|---|---|---|---|"]  # fmt: skip
    for mode in study.modes:
        mine = [t for t in totals if t["mode"] == mode]
        if not mine:
            continue
        col = {k: [t[k] for t in mine] for k in mine[0]}
        first = [f"{v:.0f}" if math.isfinite(v) else "none" for v in col["first_completed_at"]]
        last = [f"{v:.0f}" if math.isfinite(v) else "none" for v in col["last_fall_at"]]
        episodes.append(f"| {mode} | {len(mine)} | {_cell(col['completed_episodes'], 1)} | "
                        f"{' / '.join(first)} | {' / '.join(last)} | "
                        f"{_cell(col[f'mean_agent_steps_last_{LAST}'], 1)} | "
                        f"{_cell([100 * v for v in col['torque_limit_share']], 2, len(mine))} |")  # fmt: skip
    runs_ = ["| mode | seed | folder | wall-clock of the run [s] | load before (1/5/15 min) | final held-out "
             "RMSE | training falls | training torque-limit joint-steps |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for t in totals:
        hits = t["torque_limit_joint_steps"]
        folder = Path(t["folder"])
        runs_.append(f"| {t['mode']} | {t['seed']} | {folder.relative_to(folder.parents[1])} "
                     f"| {t['wall_s']:.0f} | {t['load']} | {t['final_rmse']:.4f} | {t['falls']} | "
                     f"{'—' if not math.isfinite(hits) else int(hits)} |")  # fmt: skip
    return "\n".join(head) + "\n\n" + "\n".join(episodes) + "\n\n" + "\n".join(runs_)


def _band(ax, x, ys, label, color, log=False, high=math.inf):
    ys = np.asarray(ys, dtype=float)
    n = ys.shape[0]
    mean = ys.mean(axis=0)
    ax.plot(x, mean, color=color, marker="." if len(x) < 20 else None, label=f"{label} (n={n})")
    if n >= 2:
        half = np.array([ra.ci95(ys[:, j]) for j in range(ys.shape[1])])
        low = mean - half  # counts cannot be negative, a log axis cannot show <= 0: clipped there
        low = np.maximum(low, mean * 0.05) if log else np.maximum(low, 0.0)
        ax.fill_between(x, low, np.minimum(mean + half, high), color=color, alpha=0.2, lw=0)


def _snap(rows: list[dict], every: int = 10_000) -> list[dict]:
    """Learning-curve rows on the common grid: the points at multiples of ``every``, and each run's last
    point at the latest last point of all runs (100 352 for PPO's whole rollouts of 1 024; a run resumed
    after its cap ends a rollout earlier, at 100 287, and its point at the cap is left out)."""
    last = {}
    for r in rows:
        key = (r["mode"], r["seed"])
        last[key] = max(last.get(key, 0), int(r["timesteps"]))
    final = max(last.values())
    out = []
    for r in rows:
        t = int(r["timesteps"])
        if t == last[(r["mode"], r["seed"])]:
            out.append({**r, "timesteps": final})
        elif t % every == 0:
            out.append(r)
    return out


def _group(rows: list[dict], mode: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    mine = [r for r in rows if r["mode"] == mode]
    seeds = sorted({int(r["seed"]) for r in mine})
    xs = sorted({int(r["timesteps"]) for r in mine})
    table = {(int(r["seed"]), int(r["timesteps"])): float(r[key]) for r in mine}
    full = [s for s in seeds if all((s, x) in table and math.isfinite(table[(s, x)]) for x in xs)]
    return np.array(xs), np.array([[table[(s, x)] for x in xs] for s in full])


def figure(study: Study = CARTPOLE) -> list[str]:
    """Draw ``docs/figures/<prefix>.png`` from the CSVs ``evaluate`` wrote; returns the panels' titles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def load(name):
        with (FIGURES / f"{study.prefix}_{name}.csv").open() as f:
            return list(csv.DictReader(f))

    curves, grid, lines_ = _snap(load("curves"), study.eval_every), load("training_cumulative"), load("lines")
    colors = dict(zip(CARTPOLE_MODES, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    cols = 3 + study.contact
    fig, axes = plt.subplots(2, cols, figsize=(5.3 * cols, 8.5))
    top, bottom = list(axes[0]), list(axes[1])
    failure = study.failure
    panels = [  # (axis, rows, column, title, y label)
        (top[0], curves, "rmse_mean", "held-out RMSE", f"held-out RMSE, seeds 9000–9003 [{study.rmse_unit}]"),
        (top[1], curves, "limit_hit_steps", "held-out limit hits",
         "held-out physics steps at a limit (any input; Σ over the 4 episodes)"),
        (top[2], curves, "failures", f"held-out failures ({failure})", "held-out episodes failed (of 4)"),
        (bottom[0], grid, "falls", f"training failures ({failure})", "training episodes failed, cumulative"),
        (bottom[1], grid, "torque_limit_joint_steps", "training torque-limit hits",
         "training torque-limit joint-steps, cumulative"),
        *([(bottom[2], grid, "contact_violations", "training contact violations",
            "training physics steps with a contact violation, cumulative")] if study.contact else []),
        (bottom[-1], grid, "clf_relaxed_percent", "training CLF-row violations (QP modes)",
         "training agent steps with the CLF row violated [%], cumulative"),
    ]  # fmt: skip
    rmse_ax, clf_ax = panels[0][0], panels[-1][0]
    for mode in study.modes:
        for ax, rows, key, _, _ in panels:
            x, ys = _group(rows, mode, key)
            if len(ys):
                high = 100.0 if ax is clf_ax else len(ra.CURVE_SEEDS) if key == "failures" else math.inf
                _band(ax, x, ys, mode, colors[mode], log=ax is rmse_ax, high=high)
    styles = ("--", "-.", ":", (0, (5, 1)))
    if len(lines_) > len(styles):
        raise StudyError(f"{len(lines_)} controller lines; the figure has {len(styles)} line styles")
    for row, ls in zip(lines_, styles):  # the controllers alone, on every held-out panel
        for ax, _, key, _, _ in panels[:3]:
            if row.get(key) not in (None, ""):
                ax.axhline(float(row[key]), color="k", ls=ls, lw=1, label=f"{row['controller']} alone")
    rmse_ax.set_yscale("log")
    for ax, _, key, title, ylabel in panels:
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(ylabel)
        if key in ("torque_limit_joint_steps", "contact_violations"):
            ax.set_yscale("symlog", linthresh=100)
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlabel("env steps (agent steps at 50 Hz, 1 env)")
        if ax is not rmse_ax and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    rmse_ax.legend(fontsize=7, ncol=2)
    for ax in top[3:]:  # the biped's fourth column: what the modes are
        ax.axis("off")
        ax.text(0.0, 1.0, study.legend, va="top", ha="left", fontsize=8.5, wrap=True, transform=ax.transAxes)
    fig.suptitle(f"{study.title}\nmean over n training seeds, band = 95 % t-interval over seeds (clipped at "
                 "0, at the 4 episodes, at 100 % and at 5 % of the mean on the log axis)")  # fmt: skip
    fig.tight_layout()
    path = FIGURES / f"{study.prefix}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")
    return [title for _, _, _, title, _ in panels]


def _sum(key):
    return lambda g: sum(int(r[key]) for r in g)


def _true(value) -> bool:
    return str(value) == "True"  # a bool, or its text in a CSV


def _count_true(key):
    return lambda g: sum(_true(r[key]) for r in g)


def _mean_rmse(g) -> float:
    return float(np.mean([float(r["rmse"]) for r in g])) if g else math.nan


BIPED_COLUMNS = [  # (header, per-seed statistic of a group of episodes, digits over seeds, digits alone)
    ("steps completed", _sum("steps"), 1, 0),
    (
        "of them passing the independent check",
        lambda g: sum(r["independent_check"] == "passed" for r in g),
        1,
        0,
    ),
    ("contact violations (episodes)", _sum("contact_violations"), 1, 0),
    ("limit joint-steps", _sum("limit_hits"), 0, 0),
    ("episode output RMSE", _mean_rmse, 4, 4),
]
CARTPOLE_COLUMNS = [
    ("tracking RMSE (mean over episodes)", _mean_rmse, 4, 4),
    ("episodes with a lower RMSE than mf_pdqp", _sum("better_than_mf"), 1, 0),
    ("worst paired change vs mf_pdqp [%]", lambda g: 100 * max(float(r["change_vs_mf"]) for r in g), 1, 1),
    ("limit joint-steps", _sum("limit_hits"), 0, 0),
    ("failed episodes", lambda g: sum(not _true(r["success"]) for r in g), 1, 0),
]
ARM_COLUMNS = [
    ("episodes completed (10 s, no limit, final error ≤ 0.3 rad)", _count_true("env_success"), 1, 0),
    ("mean time before the end [s]", lambda g: float(np.mean([float(r["t_final"]) for r in g])), 2, 2),
    ("RMSE of the completed episodes (mean)", lambda g: _mean_rmse([r for r in g if _true(r["env_success"])]),
     4, 4),
    ("limit joint-steps", _sum("limit_hits"), 0, 0),
]  # fmt: skip
"""The arm's: most of its failed episodes end within 0.2 s, so an RMSE over one is of a fraction of a second
and is averaged over the completed episodes only (— where none completed)."""
HELDOUT_COLUMNS = {"biped": BIPED_COLUMNS, "cartpole": CARTPOLE_COLUMNS, "arm": ARM_COLUMNS}
HELDOUT_SUCCESS = {
    "biped": lambda r: int(r["steps"]) > 0,
    "cartpole": lambda r: _true(r["success"]),
    "arm": lambda r: _true(r["env_success"]),
}
"""Whether a held-out episode did its task: an honest step, the whole horizon, a completed arm episode."""


def heldout(runs: Path, seeds=CARTPOLE.seeds, study: Study = CARTPOLE, modes=None,
            round_two: Path | None = None) -> None:  # fmt: skip
    """Every final model of the study and the study's :attr:`Study.heldout_controllers` on the held-out
    splits, in the harness's loop: the biped's of ``benchmarks/biped_agents.py`` (test seeds 10000–10029 at
    mass ``default_rng(s).uniform(1, 3)``; outside × 0.5, 3.5 on seeds 10000–10004), the cart-pole's of
    ``benchmarks/published_modes.py`` (the same test split; outside × 0.5, 3.5, 5), the arm's of
    ``benchmarks/residual_agents.py`` (test payload ``default_rng(s).uniform(0, 3)`` kg; outside 4 and 5 kg).
    Writes ``..._heldout.csv`` (an episode per row) and ``..._heldout.md`` (per mode, mean ± 95 %
    t-interval over the training seeds). The cart-pole's episodes are paired with mf_pdqp's on the same
    case; the arm's are not, as most of mf_pdqp's end within 0.2 s there."""
    import gymnasium as gym

    from pdqp_gym import baselines
    from pdqp_gym.agents import make_controller

    key = study.case_key
    if study.split == "biped":
        import biped_agents as ba

        base_id, cases = ba.BASE_ENVS["step"], ba.cases()

        def run(ctrl, mass, seed):
            return ba.episode(ctrl, "step", mass, seed)
    elif study.split == "arm":
        base_id, cases = ra.ENVS["panda"][1], ra.cases(key)

        def run(ctrl, payload, seed):
            return ra.episode(ctrl, base_id, 1.0, seed, payload)
    else:
        import published_modes as pm

        base_id = pm.BASE_ID
        cases = [("test", float(np.random.default_rng(s).uniform(1.0, 3.0)), s) for s in ra.TEST_SEEDS]
        cases += [("outside", m, s) for m in pm.OUTSIDE["mass_scales"] for s in pm.OUTSIDE["seeds"]]

        def run(ctrl, mass, seed):
            return ra.episode(ctrl, base_id, mass, seed)

    env = gym.make(base_id)
    ctrls = {(name, -1): baselines.make(name, env) for name in study.heldout_controllers}
    for mode in modes or study.modes:
        for seed in sorted(seeds):
            out = source(runs, mode, seed, round_two, study)
            if out is None:
                print(f"{mode} seed {seed}: not trained to {STEPS} env steps; left out")
                continue
            ctrls[(mode, seed)] = make_controller(f"residual_{study.algo}:{out / 'model.zip'}", env)
    env.close()
    rows = []
    for i, ((name, seed), ctrl) in enumerate(ctrls.items()):
        start = time.perf_counter()
        for split, mass, case_seed in cases:
            rows.append({"controller": name, "training_seed": seed, "split": split, key: mass,
                         "seed": case_seed, **run(ctrl, mass, case_seed)})  # fmt: skip
        print(f"[{i + 1}/{len(ctrls)}] {name} seed {seed}: {len(cases)} episodes in "
              f"{time.perf_counter() - start:.0f} s", flush=True)  # fmt: skip
    if study.split == "cartpole":
        paired(rows)
    path = FIGURES / f"{study.prefix}_heldout.csv"
    rows += kept_heldout(path, rows, study, key)
    order = [*study.heldout_controllers, *study.modes]
    rows.sort(key=lambda r: order.index(r["controller"]))  # stable: each one's cases stay in order
    ra.write_csv(path, rows)
    heldout_report(study)


def heldout_report(study: Study) -> str:
    """Write ``..._heldout.md`` from ``..._heldout.csv`` (no episode runs again), print it and return it:
    :func:`heldout_summary`, then :func:`heldout_per_seed`."""
    path = FIGURES / f"{study.prefix}_heldout.csv"
    if not path.is_file():
        raise StudyError(f"{path} does not exist; run `heldout --study {study.name}` first")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    columns = HELDOUT_COLUMNS[study.split]
    text = heldout_summary(rows, columns)
    per_seed = heldout_per_seed(rows, columns)
    if per_seed:
        text += "\n\nPer training seed (the values the intervals above are over):\n\n" + per_seed
    key = study.case_key
    missed = missed_by_every_seed(rows, HELDOUT_SUCCESS[study.split], key)
    if missed:
        text += "\n\nTest cases that every training seed of a mode misses (" + key + ", seed):\n\n" + missed
    from pdqp_gym._atomic import write_text

    write_text(FIGURES / f"{study.prefix}_heldout.md", text + "\n")
    print(text)
    return text


def kept_heldout(path: Path, rows: list[dict], study: Study, key: str = "mass_scale") -> list[dict]:
    """The rows of ``path`` (an earlier ``heldout``'s CSV) of the study's modes that ``rows`` does not run
    again (``--modes`` a subset), so that evaluating some modes keeps the others, while the controllers'
    episodes (their case, with ``key`` the case's model-error column, and RMSE and limit count) are
    unchanged (:func:`residual_agents.kept_episodes`; else :class:`StudyError`)."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        old = list(csv.DictReader(f))
    return ra.kept_episodes(path, old, rows, study.modes,
                            lambda r: (r["split"], repr(float(r[key])), str(r["seed"])),
                            lambda r: (repr(float(r["rmse"])), int(r["limit_hits"])),
                            what="held-out episodes", error=StudyError,
                            remedy="run heldout for every mode")  # fmt: skip


def paired(rows: list[dict]) -> None:
    """Add to each episode its change of RMSE against mf_pdqp's on the same case (``change_vs_mf``) and
    whether it is lower (``better_than_mf``); mf_pdqp must be among the rows."""
    base = {
        (r["split"], r["mass_scale"], r["seed"]): float(r["rmse"])
        for r in rows
        if r["controller"] == "mf_pdqp"
    }
    for r in rows:
        ref = base[(r["split"], r["mass_scale"], r["seed"])]
        r["change_vs_mf"] = float(r["rmse"]) / ref - 1.0
        r["better_than_mf"] = int(float(r["rmse"]) < ref)


def _one(value: float, digits: int) -> str:
    return f"{value:.{digits}f}" if math.isfinite(value) else "—"


def _heldout_head(seeds: str, columns) -> list[str]:
    """The header and rule of the held-out tables: controller, ``seeds``, split, episodes, ``columns``."""
    return [f"| controller | {seeds} | split | episodes | " + " | ".join(c[0] for c in columns) + " |",
            "|" + "---|" * (4 + len(columns))]  # fmt: skip


def heldout_summary(rows: list[dict], columns=BIPED_COLUMNS) -> str:
    """Markdown: per controller and split, each of ``columns`` (header, statistic of one training seed's
    episodes, digits): a learned mode as mean ± 95 % t-interval over its training seeds, a controller
    (training seed −1) as its one number."""
    head = _heldout_head("training seeds", columns)
    for name in dict.fromkeys(r["controller"] for r in rows):
        for split in ("test", "outside"):
            mine = [r for r in rows if r["controller"] == name and r["split"] == split]
            if not mine:
                continue
            seeds = sorted({int(r["training_seed"]) for r in mine})
            per = [[r for r in mine if int(r["training_seed"]) == s] for s in seeds]
            cells = [_one(fn(per[0]), one) if seeds == [-1] else _cell([fn(g) for g in per], digits)
                     for _, fn, digits, one in columns]  # fmt: skip
            head.append(f"| {name} | {'—' if seeds == [-1] else len(seeds)} | {split} | {len(per[0])} | "
                        + " | ".join(cells) + " |")  # fmt: skip
    return "\n".join(head)


def heldout_per_seed(rows: list[dict], columns=BIPED_COLUMNS) -> str:
    """Markdown: each learned mode's ``columns`` per training seed and split, one row each (empty when the
    rows hold controllers only)."""
    head = _heldout_head("training seed", columns)
    for name in dict.fromkeys(r["controller"] for r in rows):
        for split in ("test", "outside"):
            mine = [r for r in rows if r["controller"] == name and r["split"] == split]
            for seed in sorted({int(r["training_seed"]) for r in mine} - {-1}):
                group = [r for r in mine if int(r["training_seed"]) == seed]
                cells = [_one(fn(group), one) for _, fn, _, one in columns]
                head.append(f"| {name} | {seed} | {split} | {len(group)} | " + " | ".join(cells) + " |")
    return "\n".join(head) if len(head) > 2 else ""


LISTED = 10
"""Up to this many cases :func:`missed_by_every_seed` names one by one."""


def missed_by_every_seed(rows: list[dict], success, key: str) -> str:
    """Markdown list: per learned mode that some test case defeats on every training seed, how many, and
    when they are at most :data:`LISTED` those cases (``key`` and seed, by ``key``) with the controllers,
    and the modes on every one of their seeds, that do the task there; empty if there are none."""
    test = [r for r in rows if r["split"] == "test"]
    cases = {}  # case -> controller -> [success per training seed]
    for r in test:
        case = (float(r[key]), int(r["seed"]))
        cases.setdefault(case, {}).setdefault(r["controller"], []).append(success(r))
    lines = []
    for name in dict.fromkeys(r["controller"] for r in test if int(r["training_seed"]) >= 0):
        lost = sorted(c for c, by in cases.items() if name in by and not any(by[name]))
        total = sum(name in by for by in cases.values())
        if not lost:
            continue
        line = f"- {name}: {len(lost)} of {total}"
        if len(lost) <= LISTED:
            cells = []
            for value, seed in lost:
                done = [n for n, ok in cases[(value, seed)].items() if all(ok) and n != name]
                cells.append(f"{value:.2f} ({seed}; done by {', '.join(done) or 'none'})")
            line += ": " + ", ".join(cells)
        lines.append(line)
    return "\n".join(lines)


def read_totals(study: Study) -> list[dict]:
    """The rows of ``..._training_safety.csv`` that ``evaluate --study`` wrote (one per finished run)."""
    path = FIGURES / f"{study.prefix}_training_safety.csv"
    if not path.is_file():
        raise StudyError(f"{path} does not exist; run `evaluate --study {study.name}` first")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and "first_completed_at" not in rows[0]:
        raise StudyError(f"{path} predates its first_completed_at column; run `evaluate --study "
                         f"{study.name}` again (it needs the study's run folders)")  # fmt: skip
    return rows


def _times(q: float) -> str:
    """A quotient as ``7.9×``, with 3 significant digits below 1 (``0.127×``)."""
    return f"{q:.1f}×" if q >= 1 else f"{q:.3g}×"


def compare(study: Study, other: Study) -> str:
    """Markdown: per mode and training seed that both studies trained, the env step of the first completed
    training episode under each, their quotient (``study`` / ``other``: how many times sooner ``other``
    gets there) and each one's completed training episodes; then per mode the quotients' range. From the
    two studies' training-safety CSVs; a run that never completed an episode has no quotient."""
    mine, theirs = read_totals(study), read_totals(other)
    key = lambda r: (r["mode"], int(r["seed"]))  # noqa: E731
    by = {key(r): r for r in theirs}
    a, b = study.name, other.name
    lines = [f"| mode | training seed | first completed at ({a}) | ({b}) | {a} / {b} | "
             f"completed episodes ({a}) | ({b}) |", "|" + "---|" * 7]  # fmt: skip
    ratios: dict[str, list[float]] = {}
    cell = lambda v: f"{v:.0f}" if math.isfinite(v) else "none"  # noqa: E731
    for r in mine:
        o = by.get(key(r))
        if o is None:
            continue
        x, y = float(r["first_completed_at"]), float(o["first_completed_at"])
        q = x / y if math.isfinite(x) and math.isfinite(y) else math.nan
        if math.isfinite(q):
            ratios.setdefault(r["mode"], []).append(q)
        lines.append(f"| {r['mode']} | {r['seed']} | {cell(x)} | {cell(y)} | "
                     f"{_times(q) if math.isfinite(q) else '—'} | {r['completed_episodes']} | "
                     f"{o['completed_episodes']} |")  # fmt: skip
    if len(lines) == 2:
        raise StudyError(f"{a} and {b} have no (mode, training seed) in common")
    text = "\n".join(lines)
    spans = [f"- {m}: {_times(q[0])} over 1 seed" if len(q) == 1 else
             f"- {m}: {_times(min(q)).rstrip('×')}–{_times(max(q))} over {len(q)} seeds"
             for m, q in ratios.items()]  # fmt: skip
    return text + ("\n\n" + "\n".join(spans) if spans else "")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = ("train", "evaluate", "figure", "heldout", "heldout-report", "compare")
    parser.add_argument("command", choices=commands)
    parser.add_argument("--study", default="cartpole", choices=tuple(STUDIES), help="the protocol")
    parser.add_argument("--against", default=None, choices=tuple(STUDIES),
                        help="compare: the second study (first completed training episodes)")  # fmt: skip
    parser.add_argument("--runs", default=None,
                        help="run folders (default runs/sample_efficiency, _sac, _biped)")  # fmt: skip
    parser.add_argument("--seeds", default=None, help="training seeds, in queue order (default: the study's)")
    parser.add_argument("--modes", default=None, help="a subset of the study's modes")
    parser.add_argument("--parallel", type=int, default=2, help="training processes at a time")
    parser.add_argument("--round-two", default=None,
                        help="evaluate: round two's run folders (runs/agents2), used as seed 0 where "
                        "this study has none")  # fmt: skip
    parser.add_argument("--max-minutes", type=float, default=None,
                        help="pdqp-train's cap on a run's whole wall-clock time (a safety cap; default: the "
                        "study's)")  # fmt: skip
    parser.add_argument("--steps", type=int, default=STEPS, help="env steps per run (the protocol: 100000)")
    args = parser.parse_args(argv)
    study = STUDIES[args.study]
    suffix = "" if study is CARTPOLE else "_" + study.name.removeprefix("cartpole_")
    runs = Path(args.runs) if args.runs else ROOT / "runs" / f"sample_efficiency{suffix}"
    try:
        seeds = tuple(int(s) for s in args.seeds.split(",")) if args.seeds else study.seeds
    except ValueError:
        parser.error(f"--seeds must be comma-separated integers, not {args.seeds!r}")
    modes = tuple(args.modes.split(",")) if args.modes else tuple(study.modes)
    unknown = [m for m in modes if m not in study.modes]
    if unknown or args.parallel < 1:
        parser.error(f"--modes must be among {', '.join(study.modes)} and --parallel >= 1")
    if args.round_two and not study.round_two:
        parser.error(f"--round-two: the {study.name} study has no earlier runs to reuse")
    try:
        if args.command == "train":
            train(runs, seeds, modes, args.parallel, args.steps, args.max_minutes, study)
        elif args.command == "evaluate":
            evaluate(runs, seeds, Path(args.round_two) if args.round_two else None, study, modes)
        elif args.command == "heldout":
            heldout(runs, seeds, study, modes, Path(args.round_two) if args.round_two else None)
        elif args.command == "heldout-report":  # the held-out tables again from the CSV, no episode rerun
            heldout_report(study)
        elif args.command == "compare":
            if args.against is None:
                parser.error("compare needs --against STUDY")
            print(compare(study, STUDIES[args.against]))
        else:
            figure(study)
    except StudyError as exc:
        print(f"sample_efficiency: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

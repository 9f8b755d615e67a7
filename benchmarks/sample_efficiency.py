"""Sample efficiency over training seeds, and safety during training, on the cart-pole.

    python benchmarks/sample_efficiency.py train      # 15 pdqp-train runs, at most --parallel at a time
    python benchmarks/sample_efficiency.py evaluate   # curves, training-safety totals, tables
    python benchmarks/sample_efficiency.py figure     # docs/figures/sample_efficiency_cartpole.png

Protocol (fixed before any result was looked at): round two's (``benchmarks/published_modes.py``):
PPO with the documented defaults (``pdqp_gym.agents.algorithms``), 100 000 env steps, one env
(``--n-envs 1 --vec dummy --torch-threads 1``), ``pdqp_gym/CartPoleTrackResidual-v0`` (mass scale
~ U(1, 3) per episode), for the modes of :data:`MODES` and the training seeds :data:`SEEDS`
(queued seed by seed, so whole seeds complete first). ``--max-minutes`` is a safety cap only
(:data:`MAX_MINUTES`).

Measured per run, by ``pdqp-train`` itself:

- ``evaluations.csv``: the learning curve, every 10 000 env steps, on seeds 9000–9003 (never used by
  the training env): tracking RMSE, limit joint-steps and failed episodes of the deterministic policy;
- ``training_safety.csv``: one row per *training* episode (``pdqp_gym.agents.callbacks.TrainingSafety``):
  torque-limit joint-steps, CLF-row violations of the QP under the policy, how the episode ended.

``evaluate`` writes ``docs/figures/sample_efficiency_cartpole_curves.csv`` (every run's curve),
``..._training_safety.csv`` (every run's totals), ``..._lines.csv`` (mf_pdqp, mb_pdqp and io_qp alone
on the learning-curve seeds: their residual env with zero action) and ``..._summary.md``; ``figure``
draws them. Bands are 95 % t-intervals over the training seeds (n in the legend).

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
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import residual_agents as ra  # noqa: E402  (ci95, load_average)

from pdqp_gym.agents.callbacks import EVAL_COLUMNS, SAFETY_COLUMNS  # noqa: E402, F401

FIGURES = ROOT / "docs" / "figures"
PREFIX = "sample_efficiency_cartpole"
ENV_ID = "pdqp_gym/CartPoleTrackResidual-v0"
STEPS = 100_000
COMMON = ["--env", ENV_ID, "--algo", "ppo", "--n-envs", "1", "--vec", "dummy", "--torch-threads", "1",
          "--no-progress"]  # fmt: skip
MAX_MINUTES = 30.0
"""pdqp-train's ``--max-minutes``: a safety cap on a run's whole wall-clock time (all its processes),
not part of the protocol; a run stopped by it is partial, and ``train --max-minutes M`` with a larger M
resumes it."""
MODES = {
    "raw": ["--mode", "raw"],
    "raw_clfreward": ["--mode", "raw", "--env-kwargs", '{"reward":"clf"}'],
    "reference": ["--mode", "reference"],
    "clf": ["--mode", "clf"],
    "io_residual": ["--mode", "io_residual"],
}
"""Mode name -> the flags that differ from :data:`COMMON` (round two's runs)."""
SEEDS = (1, 2, 0)
"""Training seeds, in queue order."""
QP_MODES = ("reference", "clf")
"""Modes whose applied input is a QP's solution (the QP-filtered agents); ``io_residual`` clips IO
linearisation and ``raw`` clips the policy's torque."""
LINES = ("mf_pdqp", "mb_pdqp", "io_qp")
ROUND_TWO = {"raw": "residual_ppo_raw_1env", "raw_clfreward": "residual_ppo_raw_clfreward",
             "reference": "residual_ppo_reference_1env", "clf": "residual_ppo_clf",
             "io_residual": "residual_ppo_io_residual"}  # fmt: skip
"""Mode -> round two's seed-0 run of the same protocol (``benchmarks/published_modes.py``, its folder
``runs/agents2/<name>``; its ``--max-minutes 15`` cap was not reached). ``evaluate --round-two DIR``
uses it as seed 0 where this study's own seed-0 run is not done. Those runs predate the
training-safety record: their training falls come from their SB3 Monitor files (an episode shorter
than :data:`HORIZON` agent steps ended in a fall or divergence), their torque-limit and CLF counts
are missing."""
HORIZON = 500
"""Agent steps of a full cart-pole episode (10 s at 50 Hz)."""
EARLY = 50_000
"""Training falls are also counted over the first EARLY env steps."""


class StudyError(RuntimeError):
    """A run folder's file that does not parse; the message names it and the fix."""


def run_dir(runs: Path, mode: str, seed: int) -> Path:
    return runs / mode / f"s{seed}"


def command(runs: Path, mode: str, seed: int, exe: str = "pdqp-train", steps: int = STEPS,
            max_minutes: float = MAX_MINUTES) -> list[str]:  # fmt: skip
    """The ``pdqp-train`` command of one run; ``--resume`` when its folder holds a started run."""
    out = run_dir(runs, mode, seed)
    cmd = [exe, *COMMON, "--max-minutes", f"{max_minutes:g}", "--steps", str(steps), "--seed", str(seed),
           *MODES[mode], "--out", str(out)]  # fmt: skip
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


def queue(runs: Path, seeds=SEEDS, modes=tuple(MODES), steps: int = STEPS) -> list[tuple[str, int]]:
    """The runs still to train, seed by seed (so whole seeds complete first); runs that another ``train``
    process is training are left to it."""
    return [(m, s) for s in seeds for m in modes
            if state(run_dir(runs, m, s), steps) != "done" and not running(run_dir(runs, m, s))]  # fmt: skip


def _record(out: Path, entry: dict) -> None:
    path = out / "benchmark_run.json"
    attempts = json.loads(path.read_text())["attempts"] if path.is_file() else []
    path.write_text(json.dumps({"attempts": [*attempts, entry]}, indent=2) + "\n")


def train(runs: Path, seeds=SEEDS, modes=tuple(MODES), parallel: int = 2, steps: int = STEPS,
          max_minutes: float = MAX_MINUTES) -> None:  # fmt: skip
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
            cmd = command(runs, mode, seed, exe, steps, max_minutes)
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


def run_totals(mode: str, seed: int, out: Path) -> dict:
    """One run's training-time safety totals and its final learning-curve point."""
    rows = read_safety(out / "training_safety.csv")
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
        "final_timesteps": curve[-1]["timesteps"], "final_rmse": curve[-1]["rmse_mean"],
        "final_limit_hit_steps": curve[-1]["limit_hit_steps"], "final_failures": curve[-1]["failures"],
        "wall_s": sum(a["wall_s"] for a in attempts), "load": " / ".join(a["load_before"] for a in attempts),
    }  # fmt: skip


def _nanmax(values) -> float:
    arr = np.asarray(values, dtype=float)
    return float(np.nanmax(arr)) if np.isfinite(arr).any() else math.nan


def lines() -> dict[str, float]:
    """mf_pdqp, mb_pdqp and io_qp alone on the learning-curve seeds (published_modes.curve_lines)."""
    import published_modes as pm

    values = pm.curve_lines()
    return {name: values[name] for name in LINES}


def mean_ci(values) -> tuple[float, float, int]:
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    return (float(arr.mean()) if len(arr) else math.nan), ra.ci95(arr), len(arr)


def source(runs: Path, mode: str, seed: int, round_two: Path | None) -> Path | None:
    """The finished run folder of (mode, seed): this study's, else round two's seed 0, else None."""
    out = run_dir(runs, mode, seed)
    if state(out) == "done":
        return out
    if seed == 0 and round_two is not None and state(round_two / ROUND_TWO[mode]) == "done":
        return round_two / ROUND_TWO[mode]
    return None


def evaluate(runs: Path, seeds=SEEDS, round_two: Path | None = None) -> None:
    curves, totals = [], []
    for mode in MODES:
        for seed in sorted(seeds):
            out = source(runs, mode, seed, round_two)
            if out is None:
                print(f"{mode} seed {seed}: not trained to {STEPS} env steps; left out")
                continue
            print(f"{mode} seed {seed}: {out}")
            curves += [{"mode": mode, "seed": seed, **r} for r in read_curve(out / "evaluations.csv")]
            totals.append({**run_totals(mode, seed, out), "folder": str(out)})
    if not totals:
        raise StudyError(f"no finished run under {runs}; run `train` first")
    _write_csv(FIGURES / f"{PREFIX}_curves.csv", curves)
    _write_csv(FIGURES / f"{PREFIX}_training_safety.csv", totals)
    _write_csv(
        FIGURES / f"{PREFIX}_lines.csv", [{"controller": k, "rmse_mean": v} for k, v in lines().items()]
    )
    grid_curves = _training_grid(totals)
    _write_csv(FIGURES / f"{PREFIX}_training_cumulative.csv", grid_curves)
    text = summary(curves, totals)
    (FIGURES / f"{PREFIX}_summary.md").write_text(text + "\n")
    print(text)


def _training_grid(totals: list[dict]) -> list[dict]:
    grid = np.arange(0, STEPS + 1, 2_000)
    out = []
    for t in totals:
        rows = read_safety(Path(t["folder"]) / "training_safety.csv")
        falls = cumulative([{**r, "failed": int(r["failed"])} for r in rows], "failed", grid)
        hits = cumulative(rows, "torque_limit_joint_steps", grid)
        steps = cumulative(rows, "agent_steps", grid)
        if t["mode"] in QP_MODES:
            relaxed = 100 * cumulative(rows, "clf_relaxed_agent_steps", grid) / np.maximum(steps, 1)
        else:
            relaxed = np.full(len(grid), math.nan)
        out += [{"mode": t["mode"], "seed": t["seed"], "timesteps": int(g), "falls": int(f),
                 "torque_limit_joint_steps": h, "clf_relaxed_percent": v}
                for g, f, h, v in zip(grid, falls, hits, relaxed)]  # fmt: skip
    return out


def _write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _cell(values, digits: int = 4, n_all: int | None = None) -> str:
    """``mean ± 95 % t-half-width`` over the finite values, with ``(n=k)`` where k < n_all."""
    m, c, n = mean_ci(values)
    if n == 0:
        return "—"
    text = f"{m:.{digits}f} ± {c:.{digits}f}" if math.isfinite(c) else f"{m:.{digits}f}"
    return text + (f" (n={n})" if n_all is not None and n < n_all else "")


def summary(curves: list[dict], totals: list[dict]) -> str:
    """Markdown: per mode, the held-out RMSE at 20 000 and 50 000 env steps and at the end, and the
    training-time safety totals; mean ± 95 % t-interval over the n training seeds."""
    head = ["| mode | n seeds | held-out RMSE at 20k | at 50k | final (100 352) | final held-out limit "
            "joint-steps / failed episodes (Σ over seeds) | training episodes | training falls | of them in "
            "the first 50k | training torque-limit joint-steps | CLF row violated [% of agent steps] | "
            "max δ |",
            "|" + "---|" * 12]  # fmt: skip
    for mode in MODES:
        mine = [t for t in totals if t["mode"] == mode]
        if not mine:
            continue
        n = len(mine)
        at = {k: [r["rmse_mean"] for r in curves if r["mode"] == mode and r["timesteps"] == k]
              for k in (20_000, 50_000)}  # fmt: skip
        col = {k: [t[k] for t in mine] for k in mine[0]}
        dmax = _nanmax(col["delta_max"])
        head.append(
            f"| {mode} | {n} | {_cell(at[20_000])} | {_cell(at[50_000])} | {_cell(col['final_rmse'])} | "
            f"{sum(col['final_limit_hit_steps'])} / {sum(col['final_failures'])} | "
            f"{_cell(col['episodes'], 0)} | "
            f"{_cell(col['falls'], 1)} | {_cell(col['falls_first_50k'], 1)} | "
            f"{_cell(col['torque_limit_joint_steps'], 0, n)} | "
            f"{_cell([100 * v for v in col['clf_relaxed_fraction']], 1, n)} | "
            f"{'—' if not math.isfinite(dmax) else f'{dmax:.3g}'} |"
        )
    runs_ = ["| mode | seed | folder | wall-clock of the run [s] | load before (1/5/15 min) | final held-out "
             "RMSE | training falls | training torque-limit joint-steps |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for t in totals:
        hits = t["torque_limit_joint_steps"]
        folder = Path(t["folder"])
        runs_.append(f"| {t['mode']} | {t['seed']} | {folder.relative_to(folder.parents[1])} "
                     f"| {t['wall_s']:.0f} | {t['load']} | {t['final_rmse']:.4f} | {t['falls']} | "
                     f"{'—' if not math.isfinite(hits) else int(hits)} |")  # fmt: skip
    return "\n".join(head) + "\n\n" + "\n".join(runs_)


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


def _snap(rows: list[dict]) -> list[dict]:
    """Learning-curve rows on the common grid: the 10 000-step points, and each run's last point as 100 352
    (a run resumed after its cap ends a rollout earlier, at 100 287; its point at the cap is left out)."""
    last = {}
    for r in rows:
        key = (r["mode"], r["seed"])
        last[key] = max(last.get(key, 0), int(r["timesteps"]))
    out = []
    for r in rows:
        t = int(r["timesteps"])
        if t == last[(r["mode"], r["seed"])]:
            out.append({**r, "timesteps": 100_352})
        elif t % 10_000 == 0:
            out.append(r)
    return out


def _group(rows: list[dict], mode: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    mine = [r for r in rows if r["mode"] == mode]
    seeds = sorted({int(r["seed"]) for r in mine})
    xs = sorted({int(r["timesteps"]) for r in mine})
    table = {(int(r["seed"]), int(r["timesteps"])): float(r[key]) for r in mine}
    full = [s for s in seeds if all((s, x) in table and math.isfinite(table[(s, x)]) for x in xs)]
    return np.array(xs), np.array([[table[(s, x)] for x in xs] for s in full])


def figure() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def load(name):
        with (FIGURES / f"{PREFIX}_{name}.csv").open() as f:
            return list(csv.DictReader(f))

    curves, grid, lines_ = _snap(load("curves")), load("training_cumulative"), load("lines")
    colors = dict(zip(MODES, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    fig, axes = plt.subplots(2, 3, figsize=(16, 8.5))
    (a, b, e), (c, d, f) = axes
    panels = [(a, curves, "rmse_mean"), (b, curves, "limit_hit_steps"), (e, curves, "failures"),
              (c, grid, "falls"), (d, grid, "torque_limit_joint_steps"),
              (f, grid, "clf_relaxed_percent")]  # fmt: skip
    for mode in MODES:
        for ax, rows, key in panels:
            x, ys = _group(rows, mode, key)
            if len(ys):
                _band(ax, x, ys, mode, colors[mode], log=ax is a, high=100.0 if ax is f else math.inf)
    for row, ls in zip(lines_, ("--", "-.", ":")):
        a.axhline(float(row["rmse_mean"]), color="k", ls=ls, lw=1, label=f"{row['controller']} alone")
    a.set_yscale("log")
    a.set_ylabel("held-out RMSE, seeds 9000–9003 [m, rad]")
    b.set_ylabel("held-out limit joint-steps (Σ over the 4 episodes)")
    e.set_ylabel("held-out episodes failed (of 4)")
    c.set_ylabel("training episodes failed (fell/diverged), cumulative")
    d.set_ylabel("training torque-limit joint-steps, cumulative")
    d.set_yscale("symlog", linthresh=100)
    f.set_ylabel("training agent steps with the CLF row violated [%], cumulative")
    titles = ["held-out RMSE", "held-out limit hits", "held-out failures", "training falls",
              "training torque-limit hits", "training CLF-row violations (QP modes)"]  # fmt: skip
    for ax, title in zip((a, b, e, c, d, f), titles):
        ax.set_title(title, fontsize=10)
    for ax in axes.ravel():
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlabel("env steps (agent steps at 50 Hz, 1 env)")
    a.legend(fontsize=7, ncol=2)
    for ax in (b, e, c, d, f):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle("Cart-pole, PPO, mass scale ~ U(1, 3): mean over n training seeds, band = 95 % t-interval "
                 "over seeds (clipped at 0, at 100 % and at 5 % of the mean on the log axis)")  # fmt: skip
    fig.tight_layout()
    fig.savefig(FIGURES / f"{PREFIX}.png", dpi=110)
    plt.close(fig)
    print(f"wrote {FIGURES / f'{PREFIX}.png'}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("command", choices=("train", "evaluate", "figure"))
    parser.add_argument("--runs", default=str(ROOT / "runs" / "sample_efficiency"), help="run folders")
    parser.add_argument("--seeds", default=",".join(map(str, SEEDS)), help="training seeds, in queue order")
    parser.add_argument("--modes", default=",".join(MODES), help=f"subset of {', '.join(MODES)}")
    parser.add_argument("--parallel", type=int, default=2, help="training processes at a time")
    parser.add_argument("--round-two", default=None,
                        help="evaluate: round two's run folders (runs/agents2), used as seed 0 where "
                        "this study has none")  # fmt: skip
    parser.add_argument(
        "--max-minutes",
        type=float,
        default=MAX_MINUTES,
        help="pdqp-train's cap on a run's whole wall-clock time (a safety cap)",
    )
    parser.add_argument("--steps", type=int, default=STEPS, help="env steps per run (the protocol: 100000)")
    args = parser.parse_args(argv)
    runs = Path(args.runs)
    seeds = tuple(int(s) for s in args.seeds.split(","))
    modes = tuple(args.modes.split(","))
    unknown = [m for m in modes if m not in MODES]
    if unknown or args.parallel < 1:
        parser.error(f"--modes must be among {', '.join(MODES)} and --parallel >= 1")
    try:
        if args.command == "train":
            train(runs, seeds, modes, args.parallel, args.steps, args.max_minutes)
        elif args.command == "evaluate":
            evaluate(runs, seeds, Path(args.round_two) if args.round_two else None)
        else:
            figure()
    except StudyError as exc:
        print(f"sample_efficiency: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

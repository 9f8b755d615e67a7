"""Sample efficiency over training seeds, and safety during training, on the cart-pole.

    python benchmarks/sample_efficiency.py train      # 15 pdqp-train runs, at most --parallel at a time
    python benchmarks/sample_efficiency.py evaluate   # curves, training-safety totals, tables
    python benchmarks/sample_efficiency.py figure     # docs/figures/sample_efficiency_cartpole.png

Protocol (fixed before any result was looked at): round two's (``benchmarks/published_modes.py``):
PPO with the documented defaults (``pdqp_gym.agents.algorithms``), 100 000 env steps, one env
(``--n-envs 1 --vec dummy --torch-threads 1``), ``pdqp_gym/CartPoleTrackResidual-v0`` (mass scale
~ U(1, 3) per episode), for the modes of :data:`MODES` and the training seeds :data:`SEEDS`
(queued seed by seed, so whole seeds complete first). ``--max-minutes 30`` is a safety cap only.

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

FIGURES = ROOT / "docs" / "figures"
PREFIX = "sample_efficiency_cartpole"
ENV_ID = "pdqp_gym/CartPoleTrackResidual-v0"
STEPS = 100_000
COMMON = ["--env", ENV_ID, "--algo", "ppo", "--n-envs", "1", "--vec", "dummy",
          "--torch-threads", "1", "--max-minutes", "30", "--no-progress"]  # fmt: skip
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
EARLY = 50_000
"""Training falls are also counted over the first EARLY env steps."""


class StudyError(RuntimeError):
    """A run folder's file that does not parse; the message names it and the fix."""


def run_dir(runs: Path, mode: str, seed: int) -> Path:
    return runs / mode / f"s{seed}"


def command(runs: Path, mode: str, seed: int, exe: str = "pdqp-train", steps: int = STEPS) -> list[str]:
    """The ``pdqp-train`` command of one run; ``--resume`` when its folder holds a started run."""
    out = run_dir(runs, mode, seed)
    cmd = [exe, *COMMON, "--steps", str(steps), "--seed", str(seed), *MODES[mode], "--out", str(out)]
    if state(out, steps) == "partial":
        cmd.append("--resume")
    return cmd


def read_curve(path: Path) -> list[dict]:
    """A run's ``evaluations.csv``, typed (``StudyError`` naming the file and line if it does not parse)."""
    from pdqp_gym.agents.callbacks import EVAL_COLUMNS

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
    from pdqp_gym.agents.callbacks import TrainingSafetyError, read_safety

    try:
        return read_safety(path)
    except TrainingSafetyError as exc:
        raise StudyError(f"{exc} (or delete {path.parent} to train that run again)") from None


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


def queue(runs: Path, seeds=SEEDS, modes=tuple(MODES), steps: int = STEPS) -> list[tuple[str, int]]:
    """The runs still to train, seed by seed (so whole seeds complete first)."""
    return [(m, s) for s in seeds for m in modes if state(run_dir(runs, m, s), steps) != "done"]


def _record(out: Path, entry: dict) -> None:
    path = out / "benchmark_run.json"
    attempts = json.loads(path.read_text())["attempts"] if path.is_file() else []
    path.write_text(json.dumps({"attempts": [*attempts, entry]}, indent=2) + "\n")


def train(runs: Path, seeds=SEEDS, modes=tuple(MODES), parallel: int = 2, steps: int = STEPS) -> None:
    """Train the queue, at most ``parallel`` runs at a time, each under ``nice -n 10``."""
    exe = str(Path(sys.executable).with_name("pdqp-train"))
    todo = queue(runs, seeds, modes, steps)
    running: dict = {}
    while todo or running:
        while todo and len(running) < parallel:
            mode, seed = todo.pop(0)
            out = run_dir(runs, mode, seed)
            out.parent.mkdir(parents=True, exist_ok=True)
            cmd = command(runs, mode, seed, exe, steps)
            log = out.with_suffix(".log").open("a")
            proc = subprocess.Popen(["nice", "-n", "10", *cmd], stdout=log, stderr=subprocess.STDOUT)
            running[proc] = (mode, seed, out, cmd, log, time.perf_counter(), ra.load_average())
            print(f"started {mode} seed {seed} (pid {proc.pid}){' resuming' if '--resume' in cmd else ''}",
                  flush=True)  # fmt: skip
        time.sleep(2.0)
        for proc in [p for p in running if p.poll() is not None]:
            mode, seed, out, cmd, log, start, load = running.pop(proc)
            log.close()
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
    attempts = json.loads(bench.read_text())["attempts"] if bench.is_file() else []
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
        "delta_max": max((r["delta_max"] for r in rows), default=math.nan) if mode in QP_MODES else math.nan,
        "final_timesteps": curve[-1]["timesteps"], "final_rmse": curve[-1]["rmse_mean"],
        "final_limit_hit_steps": curve[-1]["limit_hit_steps"], "final_failures": curve[-1]["failures"],
        "wall_s": sum(a["wall_s"] for a in attempts), "load": " / ".join(a["load_before"] for a in attempts),
    }  # fmt: skip


def lines() -> dict[str, float]:
    """mf_pdqp, mb_pdqp and io_qp alone on the learning-curve seeds (published_modes.curve_lines)."""
    import published_modes as pm

    values = pm.curve_lines()
    return {name: values[name] for name in LINES}


def mean_ci(values) -> tuple[float, float, int]:
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    return (float(arr.mean()) if len(arr) else math.nan), ra.ci95(arr), len(arr)


def evaluate(runs: Path, seeds=SEEDS) -> None:
    curves, totals = [], []
    for mode in MODES:
        for seed in sorted(seeds):
            out = run_dir(runs, mode, seed)
            if state(out) != "done":
                print(f"{mode} seed {seed}: not trained to {STEPS} env steps ({state(out)}); left out")
                continue
            curves += [{"mode": mode, "seed": seed, **r} for r in read_curve(out / "evaluations.csv")]
            totals.append(run_totals(mode, seed, out))
    if not totals:
        raise StudyError(f"no finished run under {runs}; run `train` first")
    _write_csv(FIGURES / f"{PREFIX}_curves.csv", curves)
    _write_csv(FIGURES / f"{PREFIX}_training_safety.csv", totals)
    _write_csv(
        FIGURES / f"{PREFIX}_lines.csv", [{"controller": k, "rmse_mean": v} for k, v in lines().items()]
    )
    grid_curves = _training_grid(runs, totals)
    _write_csv(FIGURES / f"{PREFIX}_training_cumulative.csv", grid_curves)
    text = summary(curves, totals)
    (FIGURES / f"{PREFIX}_summary.md").write_text(text + "\n")
    print(text)


def _training_grid(runs: Path, totals: list[dict]) -> list[dict]:
    grid = np.arange(0, STEPS + 1, 2_000)
    out = []
    for t in totals:
        rows = read_safety(run_dir(runs, t["mode"], t["seed"]) / "training_safety.csv")
        falls = cumulative([{**r, "failed": int(r["failed"])} for r in rows], "failed", grid)
        hits = cumulative(rows, "torque_limit_joint_steps", grid)
        out += [{"mode": t["mode"], "seed": t["seed"], "timesteps": int(g), "falls": int(f),
                 "torque_limit_joint_steps": int(h)} for g, f, h in zip(grid, falls, hits)]  # fmt: skip
    return out


def _write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _fmt(m: float, c: float, digits: int = 4) -> str:
    if not math.isfinite(m):
        return "—"
    return f"{m:.{digits}f} ± {c:.{digits}f}" if math.isfinite(c) else f"{m:.{digits}f}"


def summary(curves: list[dict], totals: list[dict]) -> str:
    """Markdown: per mode, the held-out RMSE at 20 000 and 50 000 env steps and at the end, and the
    training-time safety totals; mean ± 95 % t-interval over the n training seeds."""
    lines_ = ["| mode | n seeds | held-out RMSE at 20k | at 50k | final (100 352) | final held-out limit "
              "joint-steps / failures | training episodes | training falls (first 50k) | training "
              "torque-limit joint-steps | CLF row violated [% of agent steps] | max δ |",
              "|" + "---|" * 11]  # fmt: skip
    for mode in MODES:
        mine = [t for t in totals if t["mode"] == mode]
        if not mine:
            continue
        at = {}
        for k in (20_000, 50_000):
            at[k] = mean_ci([r["rmse_mean"] for r in curves if r["mode"] == mode and r["timesteps"] == k])
        fin = mean_ci([t["final_rmse"] for t in mine])
        falls, early = mean_ci([t["falls"] for t in mine]), mean_ci([t["falls_first_50k"] for t in mine])
        hits = mean_ci([t["torque_limit_joint_steps"] for t in mine])
        relaxed = mean_ci([100 * t["clf_relaxed_fraction"] for t in mine])
        eps = mean_ci([t["episodes"] for t in mine])
        dmax = max((t["delta_max"] for t in mine), default=math.nan)
        lines_.append(
            f"| {mode} | {fin[2]} | {_fmt(*at[20_000][:2])} | {_fmt(*at[50_000][:2])} | {_fmt(*fin[:2])} | "
            f"{sum(t['final_limit_hit_steps'] for t in mine)} / {sum(t['final_failures'] for t in mine)} | "
            f"{_fmt(*eps[:2], 0)} | {_fmt(*falls[:2], 1)} ({_fmt(*early[:2], 1)}) | {_fmt(*hits[:2], 0)} | "
            f"{_fmt(*relaxed[:2], 1)} | {dmax:.3g} |".replace("| nan |", "| — |")
        )
    runs_ = ["| mode | seed | training wall-clock [s] | load before (1/5/15 min) | final held-out RMSE | "
             "falls | torque-limit joint-steps |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for t in totals:
        runs_.append(f"| {t['mode']} | {t['seed']} | {t['wall_s']:.0f} | {t['load']} | "
                     f"{t['final_rmse']:.4f} | {t['falls']} | {t['torque_limit_joint_steps']} |")  # fmt: skip
    return "\n".join(lines_) + "\n\n" + "\n".join(runs_)


def _band(ax, x, ys, label, color, log=False):
    ys = np.asarray(ys, dtype=float)
    n = ys.shape[0]
    mean = ys.mean(axis=0)
    ax.plot(x, mean, color=color, marker="." if len(x) < 20 else None, label=f"{label} (n={n})")
    if n >= 2:
        half = np.array([ra.ci95(ys[:, j]) for j in range(ys.shape[1])])
        low = mean - half
        if log:
            low = np.maximum(low, mean * 0.05)
        ax.fill_between(x, low, mean + half, color=color, alpha=0.2, lw=0)


def _group(rows: list[dict], mode: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    mine = [r for r in rows if r["mode"] == mode]
    seeds = sorted({int(r["seed"]) for r in mine})
    xs = sorted({int(r["timesteps"]) for r in mine})
    table = {(int(r["seed"]), int(r["timesteps"])): float(r[key]) for r in mine}
    full = [s for s in seeds if all((s, x) in table for x in xs)]
    return np.array(xs), np.array([[table[(s, x)] for x in xs] for s in full])


def figure() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def load(name):
        with (FIGURES / f"{PREFIX}_{name}.csv").open() as f:
            return list(csv.DictReader(f))

    curves, grid, lines_ = load("curves"), load("training_cumulative"), load("lines")
    colors = dict(zip(MODES, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    (a, b), (c, d) = axes
    for mode in MODES:
        x, ys = _group(curves, mode, "rmse_mean")
        if len(ys):
            _band(a, x, ys, mode, colors[mode], log=True)
            _band(b, x, _group(curves, mode, "limit_hit_steps")[1], mode, colors[mode])
        x, ys = _group(grid, mode, "falls")
        if len(ys):
            _band(c, x, ys, mode, colors[mode])
            _band(d, x, _group(grid, mode, "torque_limit_joint_steps")[1], mode, colors[mode])
    for row, ls in zip(lines_, ("--", "-.", ":")):
        a.axhline(float(row["rmse_mean"]), color="k", ls=ls, lw=1, label=f"{row['controller']} alone")
    a.set_yscale("log")
    a.set_ylabel("held-out RMSE, seeds 9000–9003 [m, rad]")
    b.set_ylabel("held-out limit joint-steps (4 episodes)")
    c.set_ylabel("training episodes failed (fell/diverged), cumulative")
    d.set_ylabel("training torque-limit joint-steps, cumulative")
    for ax in axes.ravel():
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlabel("env steps (agent steps at 50 Hz, 1 env)")
    a.legend(fontsize=7)
    c.legend(fontsize=7)
    fig.suptitle("Cart-pole, PPO, mass scale ~ U(1, 3): mean over training seeds, 95 % t-interval band")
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
            train(runs, seeds, modes, args.parallel, args.steps)
        elif args.command == "evaluate":
            evaluate(runs, seeds)
        else:
            figure()
    except StudyError as exc:
        print(f"sample_efficiency: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

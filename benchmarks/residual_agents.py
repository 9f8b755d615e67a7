"""Residual agents against the model-free PD-QP: train, evaluate on held-out seeds, plot.

    python benchmarks/residual_agents.py train [--robot cartpole] [--only NAME ...]
    python benchmarks/residual_agents.py evaluate [--robot cartpole] [--runs DIR]
    python benchmarks/residual_agents.py ship [--robot cartpole]   # copy the models into the package
    python benchmarks/residual_agents.py export                    # portable exports of the shipped agents

``train`` runs ``pdqp-train`` once per entry of :data:`RUNS` (one after the other, under ``nice``,
each with a hard 10-minute wall-clock limit; its log beside the run), ``evaluate`` scores every
trained agent and the plain model-free PD-QP with the evaluation harness's metrics, in the
harness's loop (the controller at every physics step of the base env, ``make_controller``):

- **test set**: seeds 10000–10029, never used in training (the training envs are seeded 0, 1 and
  then continue their generators; the learning curves use 9000–9003), mass scale of each
  drawn uniformly from (1, 3) by ``numpy.random.default_rng(seed)``;
- **outside the training range**: mass scales 0.5, 4 and 5 on seeds 10000–10004.

Per controller: tracking RMSE (√ mean ‖e‖² over the episode's physics steps; cart-pole e =
q − q_d [m, rad]) mean, 95% CI (t-distribution) and worst over seeds, the paired RMSE reduction
against the model-free PD-QP on the same seeds, torque-limit joint-steps (the harness's
``limit_hits``), failures and success rate. Writes ``docs/figures/residual_agents_<robot>_episodes.csv``,
``..._summary.csv``, ``..._summary.md`` and ``docs/figures/residual_*_<robot>.png``.
Not a timed test; wall-clock numbers depend on the machine's load (recorded with each run).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "docs" / "figures"

ENVS = {"cartpole": ("pdqp_gym/CartPoleTrackResidual-v0", "pdqp_gym/CartPoleTrack-v0"),
        "biped5": ("pdqp_gym/Biped5StepResidual-v0", "pdqp_gym/Biped5Step-v1"),
        "panda": ("pdqp_gym/ArmTrackResidual-v0", "pdqp_gym/ArmTrack-v0")}  # fmt: skip
"""robot -> (residual env id for training, base env id for evaluation: the residual id's base)."""

SHIPPED = {"cartpole": ["residual_ppo", "residual_ppo_torque", "residual_ppo_raw"],
           "biped5": ["residual_ppo", "residual_ppo_torque", "residual_ppo_raw"],
           "panda": ["residual_ppo"]}  # fmt: skip
"""The runs shipped as package data (the leaderboard's three: both residual modes and the plain agent)."""

RUNS: dict[str, dict[str, list[str]]] = {
    "cartpole": {
        "residual_ppo": ["--algo", "ppo", "--mode", "reference", "--steps", "100000", "--seed", "0"],
        "residual_ppo_torque": ["--algo", "ppo", "--mode", "torque", "--steps", "100000", "--seed", "0"],
        "residual_ppo_raw": ["--algo", "ppo", "--mode", "raw", "--steps", "100000", "--seed", "0"],
        "residual_sac": ["--algo", "sac", "--mode", "reference", "--steps", "40000", "--seed", "0"],
        "residual_td3": ["--algo", "td3", "--mode", "reference", "--steps", "40000", "--seed", "0"],
    },
    "biped5": {
        "residual_ppo": ["--algo", "ppo", "--mode", "reference", "--steps", "100000", "--seed", "0"],
        "residual_ppo_torque": ["--algo", "ppo", "--mode", "torque", "--steps", "100000", "--seed", "0"],
        "residual_ppo_raw": ["--algo", "ppo", "--mode", "raw", "--steps", "100000", "--seed", "0"],
    },
    "panda": {
        "residual_ppo": ["--algo", "ppo", "--mode", "reference", "--steps", "200000", "--seed", "0"],
    },
}
"""The benchmark's runs: name -> pdqp-train flags (the three modes share algorithm, budget and seed)."""

TARGET = {"cartpole": 0.25, "biped5": 0.10, "panda": 0.10}
"""The issue's targets: this much lower RMSE than the model-free PD-QP on held-out seeds."""
ERROR_LABEL = {"cartpole": "configuration error q − q_d [m, rad]", "biped5": "output error y of (39) [rad]",
               "panda": "joint error q − q_d [rad]"}  # fmt: skip
MAX_MINUTES = {"cartpole": 10.0, "biped5": 10.0, "panda": 30.0}
"""Hard wall-clock limit of one training run [min]: the arm's 7-DOF episodes cost 5× the cart-pole's."""
TEST_SEEDS = list(range(10000, 10030))
OUT_OF_RANGE = {"mass_scales": [0.5, 4.0, 5.0], "seeds": list(range(10000, 10005))}
AXIS = {"cartpole": "mass_scale", "biped5": "mass_scale", "panda": "payload_mass"}
"""The model error each robot's agents train and are tested on: the arm's is its payload (mass scale 1)."""
HELD_OUT = {"mass_scale": (1.0, 3.0), "payload_mass": (0.0, 3.0)}
"""The training range of each model error, from which the test set draws its values."""
OUTSIDE = {"mass_scale": [0.5, 4.0, 5.0], "payload_mass": [4.0, 5.0]}
AXIS_LABEL = {"mass_scale": "true mass scale (controllers keep the nominal model)",
              "payload_mass": "payload at the TCP [kg] (the controllers' model has none)"}  # fmt: skip
CURVE_SEEDS = [9000, 9001, 9002, 9003]


def load_average() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


# ---------------------------------------------------------------------- train
def train(robot: str, runs_dir: Path, only: list[str] | None) -> None:
    exe = Path(sys.executable).with_name("pdqp-train")
    env_id = ENVS[robot][0]
    for name, flags in RUNS[robot].items():
        if only and name not in only:
            continue
        out = runs_dir / name
        if (out / "model.zip").is_file():
            print(f"{name}: done already ({out / 'model.zip'})")
            continue
        cmd = ["nice", "-n", "10", str(exe), "--env", env_id, *flags, "--out", str(out), "--no-progress",
               "--max-minutes", str(MAX_MINUTES[robot])]  # fmt: skip
        if (out / "config.json").is_file():
            cmd.append("--resume")
        out.mkdir(parents=True, exist_ok=True)
        print(f"{name}: {' '.join(cmd[3:])}  (load {load_average()})", flush=True)
        run_training(name, cmd, out, out / "train.log")


def pending(name: str, out: Path, cmd: list[str]) -> list[str] | None:
    """``cmd`` with ``--out out`` (and ``--resume`` after an interrupted run), or None when ``out``
    holds a finished model already."""
    if (out / "model.zip").is_file():
        print(f"{name}: done already ({out / 'model.zip'})")
        return None
    cmd = [*cmd, "--out", str(out)]
    return [*cmd, "--resume"] if (out / "config.json").is_file() else cmd


def ship_agent(name: str, src: Path, robot: str, runs_dir: Path) -> dict:
    """Copy the model ``src`` of run ``name`` to ``agents/data/<robot>/<name>.zip``, export it (numpy),
    and write the record of how it was made beside it (``<name>.json``)."""
    from pdqp_gym.agents import metadata
    from pdqp_gym.agents.export import export_file

    dest = DATA / robot / f"{name}.zip"
    shutil.copyfile(src, dest)
    export_file(dest)
    meta = metadata.read(src)
    bench = runs_dir / name / "benchmark_run.json"
    load = json.loads(bench.read_text())["load_before"] if bench.is_file() else "unknown"
    entry = {"name": name, "robot": robot, "mode": meta["wrapper"]["mode"], "command": meta["command"],
             "seed": meta["seed"], "env_steps": meta["timesteps"],
             "train_wall_s": round(meta["train_wall_s"], 1), "load_before": load,
             "bytes": src.stat().st_size}  # fmt: skip
    dest.with_suffix(".json").write_text(json.dumps(entry, indent=2) + "\n")
    print(f"shipped {name} ({entry['bytes'] / 1024:.0f} KiB)")
    return entry


def run_training(name: str, cmd: list[str], out: Path, log_path: Path) -> dict:
    """Run ``cmd`` (``nice -n 10 pdqp-train ...``) with its output in ``log_path``; write and return the
    record of the run (``out/benchmark_run.json``: command, exit code, wall time, load before and after)."""
    load_before = load_average()
    start = time.perf_counter()
    with log_path.open("a") as log:
        code = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT)
    record = {"name": name, "command": " ".join(["pdqp-train", *cmd[4:]]), "exit_code": code,
              "wall_s": time.perf_counter() - start, "load_before": load_before,
              "load_after": load_average(), "cpus": os.cpu_count()}  # fmt: skip
    (out / "benchmark_run.json").write_text(json.dumps(record, indent=2) + "\n")
    print(f"{name}: exit {code} after {record['wall_s']:.0f} s (load {record['load_after']})", flush=True)
    return record


# ---------------------------------------------------------------------- evaluate
def cases(axis: str) -> list[tuple[str, float, int]]:
    """(split, value along ``axis`` (mass scale, or payload [kg]), seed) of the held-out protocol: test
    seeds at ``default_rng(s).uniform(*HELD_OUT[axis])``, then :data:`OUTSIDE` on the out-of-range seeds."""
    out = [("test", float(np.random.default_rng(s).uniform(*HELD_OUT[axis])), s) for s in TEST_SEEDS]
    return out + [("outside", m, s) for m in OUTSIDE[axis] for s in OUT_OF_RANGE["seeds"]]


def episode(ctrl, env_id: str, mass_scale: float, seed: int, payload_mass: float | None = None) -> dict:
    """The harness's loop: ctrl at every physics step; its metrics (pdqp_gym.evaluation.metrics).
    ``success``: the episode ended for the task's reason (the horizon, or the biped's completed step);
    ``env_success``: the env's own :meth:`is_success`, which adds a final tracking tolerance where the
    task has one (the arm's 0.3 rad; ``CartPole-v0``'s regulation tolerance)."""
    import gymnasium as gym

    kwargs = {} if payload_mass is None else {"payload_mass": payload_mass}
    env = gym.make(env_id, mass_scale=mass_scale, disable_env_checker=True, **kwargs)
    try:
        _, info = env.reset(seed=seed)
        ctrl.reset()
        sq, n, hits, limit_steps = 0.0, 0, 0, 0
        deltas, ctrl_us = [], []
        while True:
            start = time.perf_counter()
            u = ctrl(info["t"], info["q"], info["qd"])
            ctrl_us.append((time.perf_counter() - start) * 1e6)
            d = ctrl.diagnostics
            deltas.append(d.delta if d.status != "no_qp" else math.nan)
            _, _, terminated, truncated, info = env.step(u)
            e2 = float(info["error"] @ info["error"])
            if math.isfinite(e2):
                sq += e2
                n += 1
            hits += int(info["limit_hit"].sum())
            limit_steps += bool(info["limit_hit"].any())
            if terminated or truncated:
                break
        reason = info["termination_reason"]
        env_success = bool(env.unwrapped.is_success(info))
    finally:
        env.close()
    success = reason == ("step_complete" if env_id.startswith("pdqp_gym/Biped") else "time_limit")
    deltas = np.array(deltas)
    qp = np.isfinite(deltas)
    return {"rmse": math.sqrt(sq / n) if n else math.nan, "limit_hits": hits, "limit_hit_steps": limit_steps,
            "termination_reason": reason, "success": success, "env_success": env_success,
            "t_final": info["t"],
            "delta_max": float(deltas[qp].max()) if qp.any() else math.nan,
            "delta_mean": float(deltas[qp].mean()) if qp.any() else math.nan,
            "delta_steps": int((deltas[qp] > 1e-8).sum()),  # the harness's DELTA_TOL
            "ctrl_us_median": float(np.median(ctrl_us))}  # fmt: skip


def controllers(robot: str, runs_dir: Path, env) -> dict:
    from pdqp_gym import baselines
    from pdqp_gym.agents import make_controller

    out = {"mf_pdqp": baselines.make("mf_pdqp", env)}
    for name, flags in RUNS[robot].items():
        path = runs_dir / name / "model.zip"
        if path.is_file():
            algo = flags[flags.index("--algo") + 1]
            out[name] = make_controller(f"residual_{algo}:{path}", env)
        else:
            print(f"{name}: no model at {path}; skipped (run `train` first)")
    return out


def ci95(values: np.ndarray) -> float:
    from scipy import stats

    values = values[np.isfinite(values)]
    if len(values) < 2:
        return math.nan
    return float(stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / math.sqrt(len(values)))


def kept_episodes(path: Path, old: list[dict], fresh: list[dict], runs, case, outcome, what: str = "episodes",
                  error: type[Exception] = RuntimeError,
                  remedy: str = "evaluate those runs again (retrain them if their model is gone)",
                  ) -> list[dict]:  # fmt: skip
    """The rows of ``old`` (an earlier evaluation's CSV at ``path``) of the ``runs`` that ``fresh`` does not
    evaluate again (their model is gone, or a subset was asked for), so that they stay beside the new rows.

    They were compared with the controllers' episodes of that earlier evaluation (the rows whose controller
    is not one of ``runs``). If a controller's episodes changed since, case by case (``case(row)`` ->
    ``outcome(row)``, compared as given: make NaN equal to NaN there), that comparison no longer holds, and
    this raises ``error`` naming the controller and the runs it would mix, and ending with ``remedy``."""
    evaluated = {r["controller"] for r in fresh}
    kept = [r for r in old if r["controller"] in runs and r["controller"] not in evaluated]
    if not kept:
        return []

    def episodes(rows: list[dict]) -> dict:  # controller -> case -> outcome
        out: dict = {}
        for r in rows:
            if r["controller"] not in runs:
                out.setdefault(r["controller"], {})[case(r)] = outcome(r)
        return out

    before = episodes(old)
    for name, now in episodes(fresh).items():
        if before.get(name, {}) != now:
            raise error(f"{name}'s {what} differ from {path}'s (other cases or outcomes), so the rows kept "
                        f"there for {sorted({r['controller'] for r in kept})} cannot join the new ones; "
                        f"{remedy}")  # fmt: skip
    for name in dict.fromkeys(r["controller"] for r in kept):
        n = sum(r["controller"] == name for r in kept)
        print(f"kept {n} {what} of {name} from {path.name} (the controllers' episodes are unchanged)")
    return kept


def evaluate(robot: str, runs_dir: Path, reuse: bool = False) -> None:
    import gymnasium as gym

    import pdqp_gym  # noqa: F401

    out = FIGURES / f"residual_agents_{robot}"  # a prefix: out_episodes.csv, out_summary.csv, out_summary.md
    if reuse and _file(out, "episodes.csv").is_file():  # re-summarise and re-plot without rerunning
        with _file(out, "episodes.csv").open() as f:
            rows = [_typed(r) for r in csv.DictReader(f)]
        return _report(robot, runs_dir, rows, out)
    residual_id, base_id = ENVS[robot]
    env = gym.make(base_id)
    ctrls = controllers(robot, runs_dir, env)
    env.close()
    axis = AXIS[robot]
    rows = []
    start = time.perf_counter()
    for name, ctrl in ctrls.items():
        for split, value, seed in cases(axis):
            mass, payload = (value, None) if axis == "mass_scale" else (1.0, value)
            rows.append({"controller": name, "split": split, "mass_scale": mass,
                         "payload_mass": payload or 0.0, "seed": seed,
                         **episode(ctrl, base_id, mass, seed, payload)})  # fmt: skip
        print(f"evaluated {name} ({time.perf_counter() - start:.0f} s)", flush=True)
    FIGURES.mkdir(parents=True, exist_ok=True)
    write_csv(_file(out, "episodes.csv"), rows)
    _report(robot, runs_dir, rows, out)


def write_csv(path: Path, rows: list[dict], fields: list[str] | None = None) -> None:
    """``rows`` to ``path`` with the columns ``fields`` (default: the first row's keys), whole or not at all
    (a crash while writing leaves the old file)."""
    from pdqp_gym._atomic import replacing

    with replacing(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields or list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _file(prefix: Path, name: str) -> Path:
    return prefix.with_name(f"{prefix.name}_{name}")


def _typed(row: dict) -> dict:
    out = dict(row)
    out["payload_mass"] = float(row.get("payload_mass", 0.0))
    for key in ("mass_scale", "rmse", "t_final", "delta_max", "delta_mean", "ctrl_us_median"):
        out[key] = float(row[key])
    for key in ("seed", "limit_hits", "limit_hit_steps", "delta_steps"):
        out[key] = int(row[key])
    out["success"] = row["success"] == "True"
    return out


def _report(robot: str, runs_dir: Path, rows: list[dict], out: Path) -> None:
    summary = summarize(rows, runs_dir, robot)
    write_csv(_file(out, "summary.csv"), summary, list(dict.fromkeys(k for s in summary for k in s)))
    table = markdown(summary)
    _file(out, "summary.md").write_text(table + "\n")
    print(table)
    plot_learning_curves(robot, runs_dir)
    plot_mass_sweep(robot, rows)


def summarize(rows: list[dict], runs_dir: Path, robot: str) -> list[dict]:
    out = []
    names = list(dict.fromkeys(r["controller"] for r in rows))
    base = {
        (r["split"], r["mass_scale"], r["payload_mass"], r["seed"]): r
        for r in rows
        if r["controller"] == "mf_pdqp"
    }
    for name in names:
        info = {}
        run = runs_dir / name / "model.zip"
        if run.is_file():
            from pdqp_gym.agents import metadata

            meta = metadata.read(run)
            info = {"env_steps": meta.get("timesteps"),
                    "train_wall_s": round(meta.get("train_wall_s", math.nan), 1),
                    "wall_s": round(meta.get("wall_s", math.nan), 1)}  # fmt: skip
            bench = runs_dir / name / "benchmark_run.json"
            if bench.is_file():
                b = json.loads(bench.read_text())
                info["load"] = f"{b['load_before']} -> {b['load_after']}"
        for split in ("test", "outside"):
            mine = [r for r in rows if r["controller"] == name and r["split"] == split]
            rmse = np.array([r["rmse"] for r in mine])
            ref = np.array(
                [base[(r["split"], r["mass_scale"], r["payload_mass"], r["seed"])]["rmse"] for r in mine]
            )
            reduction = 1.0 - rmse / ref
            out.append({
                "controller": name, "split": split, "episodes": len(mine),
                "rmse_mean": float(np.nanmean(rmse)), "rmse_ci95": ci95(rmse),
                "rmse_max": float(np.nanmax(rmse)),
                "reduction_of_mean": float(1.0 - np.nanmean(rmse) / np.nanmean(ref)),
                "reduction_paired_mean": float(np.nanmean(reduction)),
                "reduction_paired_min": float(np.nanmin(reduction)),
                "limit_hits": int(sum(r["limit_hits"] for r in mine)),
                "delta_steps_fraction": float(sum(r["delta_steps"] for r in mine) / max(1.0, sum(
                    r["t_final"] * 1000.0 for r in mine))),
                "delta_max": float(np.nanmax([r["delta_max"] for r in mine])) if any(
                    math.isfinite(r["delta_max"]) for r in mine) else math.nan,
                "ctrl_us_median": float(np.median([r["ctrl_us_median"] for r in mine])),
                "success_rate": float(np.mean([r["success"] for r in mine])),
                "failures": int(sum(not r["success"] for r in mine)),
                **info,
            })  # fmt: skip
    return out


def markdown(summary: list[dict]) -> str:
    head = (
        "| controller | split | episodes | RMSE mean ± 95% CI | worst | change of mean RMSE vs mf_pdqp | "
        "paired change mean (worst) | limit joint-steps | success | steps with δ > 1e-8 | max δ | "
        "ctrl call median [µs] | env steps | train wall [s] |"
    )
    lines = [head, "|" + "---|" * 14]
    for s in summary:
        lines.append(
            f"| {s['controller']} | {s['split']} | {s['episodes']} | "
            f"{s['rmse_mean']:.4f} ± {s['rmse_ci95']:.4f} | "
            f"{s['rmse_max']:.4f} | {-100 * s['reduction_of_mean']:+.1f}% | "
            f"{-100 * s['reduction_paired_mean']:+.1f}% "
            f"({-100 * s['reduction_paired_min']:+.1f}%) | {s['limit_hits']} | "
            f"{100 * s['success_rate']:.0f}% | "
            f"{100 * s['delta_steps_fraction']:.0f}% | {s['delta_max']:.3g} | {s['ctrl_us_median']:.1f} | "
            f"{s.get('env_steps', '')} | {s.get('train_wall_s', '')} |"
        )
    return "\n".join(lines)


def baseline_curve_rmse(robot: str) -> float:
    """The model-free PD-QP's RMSE on the learning-curve seeds (the residual env with zero action)."""
    import gymnasium as gym

    import pdqp_gym  # noqa: F401
    from pdqp_gym.agents.callbacks import rollout

    class Zero:
        def predict(self, obs, deterministic=True):
            return np.zeros(env.action_space.shape, dtype=np.float32), None

    env = gym.make(ENVS[robot][0]).unwrapped
    try:
        return float(np.mean([rollout(Zero(), env, s)["rmse"] for s in CURVE_SEEDS]))
    finally:
        env.close()


def plot_learning_curves(robot: str, runs_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    curves = []
    for name in RUNS[robot]:
        path = runs_dir / name / "evaluations.csv"
        if not path.is_file():
            continue
        with path.open() as f:
            data = list(csv.DictReader(f))
        curves += [{"run": name, **r} for r in data]
        steps = [int(r["timesteps"]) for r in data]
        rmse = [float(r["rmse_mean"]) for r in data]
        wall = [float(r["train_wall_s"]) / 60 for r in data]
        axes[0].plot(steps, rmse, marker=".", label=name)
        axes[1].plot(wall, rmse, marker=".", label=name)
    base = baseline_curve_rmse(robot)
    for ax in axes:
        ax.axhline(base, color="k", ls="--", lw=1, label="mf_pdqp (no residual)")
        ax.axhline((1 - TARGET[robot]) * base, color="k", ls=":", lw=1, label=f"target: −{TARGET[robot]:.0%}")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_xlabel("env steps (agent steps at 50 Hz, 2 envs)")
    axes[1].set_xlabel("training wall-clock [min] (2 shared cores, without evaluations)")
    axes[0].set_ylabel(f"RMSE on seeds 9000–9003,\n{ERROR_LABEL[robot]}")
    axes[1].legend(fontsize=8)
    if curves:  # the plotted data, beside the figure
        with (FIGURES / f"residual_agents_{robot}_learning_curves.csv").open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(curves[0]))
            writer.writeheader()
            writer.writerows(curves)
    low, high = HELD_OUT[AXIS[robot]]
    fig.suptitle(
        f"Residual agents on {ENVS[robot][0]}: learning curves ({AXIS[robot]} ~ U({low:g}, {high:g}))"
    )
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURES / f"residual_learning_curves_{robot}.png", dpi=120)
    plt.close(fig)


def plot_mass_sweep(robot: str, rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.2))
    axis = AXIS[robot]
    for name in dict.fromkeys(r["controller"] for r in rows):
        mine = sorted((r for r in rows if r["controller"] == name), key=lambda r: r[axis])
        style = {"ls": "-" if name == "mf_pdqp" else "", "color": "k" if name == "mf_pdqp" else None}
        masses = [r[axis] for r in mine]
        ax.plot(masses, [r["rmse"] for r in mine], ".", alpha=0.7, label=name, **style)
        bx.plot(masses, [r["limit_hit_steps"] / (r["t_final"] * 1000.0) for r in mine], ".", alpha=0.7,
                label=name, **style)  # fmt: skip
    for a in (ax, bx):
        a.axvspan(*HELD_OUT[axis], color="0.9", zorder=0, label="training range")
        a.set_xlabel(AXIS_LABEL[axis])
        a.grid(True, which="both", alpha=0.3)
    ax.set_yscale("log")
    ax.set_ylabel(f"episode RMSE, {ERROR_LABEL[robot]}")
    bx.set_ylabel("fraction of physics steps with an input at its limit")
    ax.legend(fontsize=8)
    fig.suptitle(
        f"Held-out seeds 10000+: inside and outside the training range of the {axis.replace('_', ' ')}"
    )
    fig.tight_layout()
    fig.savefig(FIGURES / f"residual_rmse_vs_mass_{robot}.png", dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------------- ship
DATA = ROOT / "agents" / "data"


def ship(robot: str, runs_dir: Path) -> None:
    """Copy each run's model.zip to agents/data/<robot>/<name>.zip, export it (portable format) and
    record how it was made."""
    import shutil

    from pdqp_gym.agents import metadata
    from pdqp_gym.agents.export import export_file

    (DATA / robot).mkdir(parents=True, exist_ok=True)
    for name in SHIPPED[robot]:
        src = runs_dir / name / "model.zip"
        if not src.is_file():
            print(f"{name}: no model at {src}; not shipped")
            continue
        shutil.copyfile(src, DATA / robot / f"{name}.zip")
        export_file(DATA / robot / f"{name}.zip")
        meta = metadata.read(src)
        bench = runs_dir / name / "benchmark_run.json"
        load = json.loads(bench.read_text())["load_before"] if bench.is_file() else "unknown"
        entry = {"name": name, "robot": robot, "mode": meta["wrapper"]["mode"], "command": meta["command"],
                 "seed": meta["seed"],
                 "env_steps": meta["timesteps"], "train_wall_s": round(meta["train_wall_s"], 1),
                 "load_before": load, "bytes": src.stat().st_size}  # fmt: skip
        (DATA / robot / f"{name}.json").write_text(json.dumps(entry, indent=2) + "\n")
        print(f"shipped {name} ({entry['bytes'] / 1024:.0f} KiB)")
    write_data_readme()


def export_shipped() -> None:
    """Write the portable export (``<name>.policy.json`` + ``.npz``) of every shipped .zip, in place.

    The shipped files are the package's own, hence trusted; the export is byte-for-byte
    reproducible, so rerunning this on unchanged agents changes no file.
    """
    from pdqp_gym.agents.export import export_file

    for zip_path in sorted(DATA.glob("*/*.zip")):
        json_path, npz_path = export_file(zip_path)
        print(f"{zip_path.relative_to(ROOT)} -> {json_path.name}, {npz_path.name}")


def write_data_readme() -> None:
    lines = [
        "# Shipped residual agents",
        "",
        "Trained by `python benchmarks/residual_agents.py train` (one `pdqp-train` run each, the exact",
        "command below; seeded, so rerunning it reproduces the agent up to floating-point differences",
        "between machines) and copied here by `python benchmarks/residual_agents.py ship`. Load one as a",
        'controller with `pdqp_gym.agents.make_controller("<name>", env)` or',
        "`pdqp-eval --controllers mf_pdqp,<name>`. Names ending in `_torque` add the residual to the QP's",
        "output; `_raw` is a plain SB3 agent on raw torques (no QP); the others filter it through the QP.",
        "The cart-pole's `_clf` (Choi et al., RSS 2020: corrections of the model-based PD-QP's CLF row),",
        "`_io_residual` (Castañeda et al., L4DC 2020: an additive correction on IO linearisation) and",
        "`_raw_clfreward` (the plain agent with the CLF-RL reward) were trained and shipped by",
        "`python benchmarks/published_modes.py train` and `ship` (docs/residual_agents.md, round two).",
        "A command that repeats a flag ran with its last value (argparse), e.g. the walks' `--mode clf`.",
        "",
        "Each `<name>.zip` has its portable export, `<name>.policy.json` + `<name>.policy.npz`, written by",
        "`python benchmarks/residual_agents.py export`: the weights and the forward pass, which",
        "`make_controller` runs with numpy alone (no torch, nothing unpickled; `pdqp_gym.agents.portable`).",
        "",
        "Evaluation lists a shipped agent on the env it was trained on and on the envs of that env's task",
        "family (`pdqp_gym.agents.registry.listed_on`, from the residual id in its export).",
        "",
        "**The biped5 agents `residual_ppo`, `residual_ppo_raw` and `residual_ppo_torque` are kept as the",
        "record of `Biped5Step-v1`, not as biped results.** They were",
        "trained on `pdqp_gym/Biped5StepResidual-v0`, whose base env `Biped5Step-v1` counts physically",
        "impossible steps as successes. They stay so that the round-one tables of docs/residual_agents.md",
        "reproduce from the shipped files, and evaluation lists them on the pinned `Biped5Step-v1` and `-v0`",
        "only (the honest envs set `lists_shipped_agents = False`). Loaded on `Biped5Step-v2`,",
        "`Biped5Walk-v0` or their residual views they raise an error that names both envs (their",
        "observation has no step clock).",
        "The agents trained on the honest views (`benchmarks/biped_agents.py`) are shipped only when they",
        'meet that script\'s ship rule; docs/residual_agents.md ("Round two on the honest biped") says',
        "which: `residual_ppo_step_v2` (on `Biped5StepResidual-v1`, listed on `Biped5Step-v2` only) and the",
        "three walks in the `clf` mode, `residual_ppo_walk_clf_seed0`, `_seed1` and `_seed2` (on",
        "`Biped5WalkResidual-v0`, listed on `Biped5Walk-v0` only; corrections of the model-based PD-QP's CLF",
        "row), meet it; the PPO walks in the reference mode (the residual on the model-free PD-QP) do not",
        "and are not shipped.",
        "",
        "| robot | name | command | seed | env steps | training wall-clock [s] | load (1/5/15 min) | "
        "size [KiB] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    entries = [
        json.loads(p.read_text())
        for p in sorted(DATA.glob("*/*.json"))
        if not p.name.endswith(".policy.json")
    ]
    for e in entries:
        lines.append(f"| {e['robot']} | `{e['name']}` | `{e['command']}` | {e['seed']} | {e['env_steps']} | "
                     f"{e['train_wall_s']} | {e['load_before']} | {e['bytes'] / 1024:.0f} |")  # fmt: skip
    notes = sorted({e.get("note", "") for e in entries} - {""})
    for n in notes:
        named = ", ".join(f"`{e['name']}`" for e in entries if e.get("note") == n)
        lines += ["", f"Note on {named}: {n}."]
    (DATA / "README.md").write_text("\n".join(lines) + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("command", choices=("train", "evaluate", "ship", "export"))
    parser.add_argument("--robot", default="cartpole", choices=sorted(RUNS))
    parser.add_argument("--runs", default=str(ROOT / "runs" / "residual_benchmark"), help="run folders")
    parser.add_argument("--only", nargs="*", help="train only these runs")
    parser.add_argument(
        "--reuse", action="store_true", help="evaluate: re-summarise the episodes.csv of a previous run"
    )
    args = parser.parse_args()
    runs_dir = Path(args.runs) / args.robot
    if args.command == "train":
        train(args.robot, runs_dir, args.only)
    elif args.command == "ship":
        ship(args.robot, runs_dir)
    elif args.command == "export":
        export_shipped()
    else:
        evaluate(args.robot, runs_dir, reuse=args.reuse)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The published learned-CLF-QP baselines and the CLF-shaped reward against the PD-QPs, on the cart-pole.

    python benchmarks/published_modes.py train       # 5 pdqp-train runs, one after the other (<= 15 min each)
    python benchmarks/published_modes.py evaluate    # held-out seeds, tables, learning-curve figure
    python benchmarks/published_modes.py ship        # copy the candidates meeting SHIP_RULE to agents/data

Runs (:data:`RUNS`, fixed before any result was looked at): PPO with the documented defaults
(``pdqp_gym.agents.algorithms``), 100 000 env steps, seed 0, one env (``--n-envs 1 --vec dummy
--torch-threads 1``), on ``pdqp_gym/CartPoleTrackResidual-v0`` (mass scale ~ U(1, 3) per episode):

- ``residual_ppo_clf``: mode ``clf`` (Choi et al., RSS 2020) on the model-based PD-QP (18);
- ``residual_ppo_io_residual``: mode ``io_residual`` (Castañeda et al., L4DC 2020) on IO
  linearisation (37), limit_cost 1;
- ``residual_ppo_raw_clfreward``: the plain agent (mode ``raw``) with the CLF-RL reward
  (``reward="clf"``, Li et al. 2025);
- ``residual_ppo_raw_1env``, ``residual_ppo_reference_1env``: round one's plain agent and
  reference-mode residual with the same setup (1 env, tracking reward), the comparisons for the
  CLF reward and for the ``clf`` mode.

``evaluate`` runs, in the harness's loop (the controller at every physics step of
``CartPoleTrack-v0``, ``benchmarks/residual_agents.py``'s ``episode``), the registered controllers
``mf_pdqp``, ``mb_pdqp``, ``io_linearization``, ``io_qp``, the shipped ``residual_ppo`` and
``residual_ppo_raw`` (round one: 2 envs, tracking reward) and the runs above on

- **test**: seeds 10000–10029, never used in training (training seeds 0 and its continuation; the
  learning curves use 9000–9003), mass scale of seed s = ``numpy.random.default_rng(s).uniform(1, 3)``;
- **outside**: mass scales 0.5, 3.5 and 5 on seeds 10000–10004.

It writes ``docs/figures/published_modes_cartpole_episodes.csv``, ``..._summary.md`` and the learning
curves ``docs/figures/published_modes_learning_curves_cartpole.png`` with the controllers underneath as
horizontal lines (their RMSE on the learning-curve seeds).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import residual_agents as ra  # noqa: E402  (episode, ci95, load_average, the held-out protocol)

FIGURES = ROOT / "docs" / "figures"
ENV_ID, BASE_ID = ra.ENVS["cartpole"]
COMMON = ["--env", ENV_ID, "--algo", "ppo", "--steps", "100000", "--seed", "0", "--n-envs", "1",
          "--vec", "dummy", "--torch-threads", "1", "--max-minutes", "15", "--no-progress"]  # fmt: skip
RUNS = {
    "residual_ppo_clf": ["--mode", "clf"],
    "residual_ppo_io_residual": ["--mode", "io_residual"],
    "residual_ppo_raw_clfreward": ["--mode", "raw", "--env-kwargs", '{"reward":"clf"}'],
    "residual_ppo_raw_1env": ["--mode", "raw"],
    "residual_ppo_reference_1env": ["--mode", "reference"],
}
"""name -> the flags that differ from :data:`COMMON`."""
CONTROLLERS = ["mf_pdqp", "mb_pdqp", "io_linearization", "io_qp", "residual_ppo", "residual_ppo_raw"]
"""Registered controllers and shipped agents evaluated beside the runs."""
OUTSIDE = {"mass_scales": [0.5, 3.5, 5.0], "seeds": list(range(10000, 10005))}
CURVE_LINES = {"mf_pdqp": ("reference", None), "mb_pdqp": ("clf", None), "io_qp": ("clf", "io_qp"),
               "io_linearization": ("io_residual", None)}  # fmt: skip
"""Controller -> (mode, controller) whose zero action is that controller alone (tested to 1e-12)."""
SHIP_RULE = "lower RMSE than mf_pdqp on every test seed and no more limit joint-steps on the test split"
SHIP_CANDIDATES = ["residual_ppo_clf", "residual_ppo_io_residual", "residual_ppo_raw_clfreward"]
"""The round's new agents; the two 1-env runs are comparisons (round one ships their modes already)."""


def train(runs_dir: Path) -> None:
    exe = Path(sys.executable).with_name("pdqp-train")
    for name, flags in RUNS.items():
        out = runs_dir / name
        if (out / "model.zip").is_file():
            print(f"{name}: done already ({out / 'model.zip'})")
            continue
        cmd = ["nice", "-n", "10", str(exe), *COMMON, *flags, "--out", str(out)]
        if (out / "config.json").is_file():
            cmd.append("--resume")
        out.parent.mkdir(parents=True, exist_ok=True)
        ra.run_training(name, cmd, out, out.with_suffix(".log"))


def controllers(runs_dir: Path, env) -> dict:
    from pdqp_gym import baselines
    from pdqp_gym.agents import make_controller

    out = {name: baselines.make(name, env) for name in CONTROLLERS}
    for name in RUNS:
        path = runs_dir / name / "model.zip"
        if path.is_file():
            out[name] = make_controller(f"residual_ppo:{path}", env)
        else:
            print(f"{name}: no model at {path}; skipped (run `train` first)")
    return out


def evaluate(runs_dir: Path) -> None:
    import gymnasium as gym

    import pdqp_gym  # noqa: F401

    env = gym.make(BASE_ID)
    ctrls = controllers(runs_dir, env)
    env.close()
    cases = [("test", float(np.random.default_rng(s).uniform(1.0, 3.0)), s) for s in ra.TEST_SEEDS]
    cases += [("outside", m, s) for m in OUTSIDE["mass_scales"] for s in OUTSIDE["seeds"]]
    rows, start = [], time.perf_counter()
    for name, ctrl in ctrls.items():
        for split, mass, seed in cases:
            rows.append({"controller": name, "split": split, "mass_scale": mass, "seed": seed,
                         **ra.episode(ctrl, BASE_ID, mass, seed)})  # fmt: skip
        print(f"evaluated {name} ({time.perf_counter() - start:.0f} s)", flush=True)
    prefix = FIGURES / "published_modes_cartpole"
    ra.write_csv(prefix.with_name(prefix.name + "_episodes.csv"), rows)
    table = markdown(summarize(rows, runs_dir)) + "\n\n" + training_failures(runs_dir)
    test = [c for c in cases if c[0] == "test"]
    lines = ["| controller (test split) | physics steps | nominal row (18) ψ0 + ψ1 u > 1e-8 | "
             "max ψ0 + ψ1 u |", "|---|---|---|---|"]  # fmt: skip
    for name in ("mb_pdqp", "residual_ppo_clf"):
        if name in ctrls:
            r = nominal_row(ctrls[name], test)
            lines.append(f"| {name} | {r['steps']} | {100 * r['fraction_over']:.1f}% | {r['max']:.4g} |")
    table += "\n\n" + "\n".join(lines)
    prefix.with_name(prefix.name + "_summary.md").write_text(table + "\n")
    print(table)
    plot_learning_curves(runs_dir)


def summarize(rows: list[dict], runs_dir: Path) -> list[dict]:
    base = {(r["split"], r["mass_scale"], r["seed"]): r for r in rows if r["controller"] == "mf_pdqp"}
    out = []
    for name in dict.fromkeys(r["controller"] for r in rows):
        for split in ("test", "outside"):
            mine = [r for r in rows if r["controller"] == name and r["split"] == split]
            rmse = np.array([r["rmse"] for r in mine])
            ref = np.array([base[(r["split"], r["mass_scale"], r["seed"])]["rmse"] for r in mine])
            ref_hits = sum(base[(r["split"], r["mass_scale"], r["seed"])]["limit_hits"] for r in mine)
            change = rmse / ref - 1.0
            hits = int(sum(r["limit_hits"] for r in mine))
            deltas = [r["delta_max"] for r in mine if math.isfinite(r["delta_max"])]
            out.append({
                "controller": name, "split": split, "episodes": len(mine),
                "rmse_mean": float(np.nanmean(rmse)), "rmse_ci95": ra.ci95(rmse),
                "rmse_max": float(np.nanmax(rmse)),
                "change_of_mean": float(np.nanmean(rmse) / np.nanmean(ref) - 1.0),
                "paired_mean": float(np.nanmean(change)), "paired_worst": float(np.nanmax(change)),
                "better_seeds": int(np.sum(change < 0)), "limit_hits": hits,
                "success_rate": float(np.mean([r["success"] for r in mine])),
                "delta_max": max(deltas) if deltas else math.nan,
                "beats_mf_pdqp": bool(np.all(change < 0) and hits <= ref_hits),
            })  # fmt: skip
    return out


def markdown(summary: list[dict]) -> str:
    lines = [
        "| controller | split | episodes | RMSE mean ± 95% CI | worst | change of mean vs mf_pdqp | "
        "paired change mean (worst) | seeds better than mf_pdqp | limit joint-steps | success | max δ |",
        "|" + "---|" * 11,
    ]
    for s in summary:
        lines.append(
            f"| {s['controller']} | {s['split']} | {s['episodes']} | "
            f"{s['rmse_mean']:.4f} ± {s['rmse_ci95']:.4f} | "
            f"{s['rmse_max']:.4f} | {100 * s['change_of_mean']:+.1f}% | {100 * s['paired_mean']:+.1f}% "
            f"({100 * s['paired_worst']:+.1f}%) | {s['better_seeds']}/{s['episodes']} | {s['limit_hits']} | "
            f"{100 * s['success_rate']:.0f}% | {s['delta_max']:.3g} |"
        )
    return "\n".join(lines)


def nominal_row(ctrl, cases: list) -> dict:
    """The *uncorrected* CLF row of the model-based PD-QP (18), ψ0 + ψ1 u, at the input a ``clf``-mode
    agent applies: how far the corrected QP leaves the nominal row (the agent can move the row anywhere
    within its scales). Fraction of physics steps with ψ0 + ψ1 u > 1e-8 and the largest value."""
    import gymnasium as gym

    from pdqp_gym import baselines

    over = total = 0
    worst = -math.inf
    for _, mass, seed in cases:
        env = gym.make(BASE_ID, mass_scale=mass, disable_env_checker=True)
        shadow = baselines.make("mb_pdqp", env)
        _, info = env.reset(seed=seed)
        ctrl.reset()
        while True:
            t, q, qd = info["t"], [float(v) for v in info["q"]], [float(v) for v in info["qd"]]
            u = ctrl(t, q, qd)
            value = shadow.build(t, q, qd).clf_value(u.tolist())
            over += value > 1e-8
            worst = max(worst, value)
            total += 1
            _, _, terminated, truncated, info = env.step(u)
            if terminated or truncated:
                break
        env.close()
    return {"steps": total, "fraction_over": over / total, "max": worst}


HORIZON_STEPS = 500
"""Agent steps of a full cart-pole episode (10 s at 50 Hz); a shorter one fell or diverged."""


def training_failures(runs_dir: Path) -> str:
    """Falls during training, from the SB3 Monitor files: episodes that ended before the horizon
    (the cart-pole terminates only on "fell", "diverged" or "nan"), in all and in the first 50 000
    env steps. Torque-limit hits during training are not recorded by the Monitor."""
    lines = ["| run | training episodes | ended early (fell or diverged) | of them in the first 50 000 "
             "env steps |", "|---|---|---|---|"]  # fmt: skip
    for name in RUNS:
        lengths = []
        for path in sorted((runs_dir / name / "monitor").glob("*/*.monitor.csv")):
            with path.open() as f:
                next(f)  # the JSON header line
                lengths += [int(r["l"]) for r in csv.DictReader(f)]
        if not lengths:
            continue
        steps = np.cumsum(lengths)
        early = [n < HORIZON_STEPS for n in lengths]
        first = sum(e for e, k in zip(early, steps) if k <= 50_000)
        lines.append(f"| {name} | {len(lengths)} | {sum(early)} ({100 * np.mean(early):.0f}%) | {first} |")
    return "\n".join(lines)


def curve_line_rows(env_id: str = ENV_ID, names=tuple(CURVE_LINES)) -> dict[str, dict]:
    """Each controller of ``names`` (keys of :data:`CURVE_LINES`) on the learning-curve seeds, its residual
    view of ``env_id`` with zero action: its mean RMSE, its limit joint-steps and failed episodes (Σ over
    the seeds), the learning curve's columns."""
    import gymnasium as gym

    from pdqp_gym.agents.callbacks import rollout

    out = {}
    for name in names:
        mode, controller = CURVE_LINES[name]
        kwargs = {"mode": mode} if controller is None else {"mode": mode, "controller": controller}
        env = gym.make(env_id, **kwargs).unwrapped

        class Zero:
            def predict(self, obs, deterministic=True, _env=env):
                return np.zeros(_env.action_space.shape, dtype=np.float32), None

        try:
            runs = [rollout(Zero(), env, s) for s in ra.CURVE_SEEDS]
        finally:
            env.close()
        out[name] = {"rmse_mean": float(np.mean([r["rmse"] for r in runs])),
                     "limit_hit_steps": int(sum(r["limit_hit_steps"] for r in runs)),
                     "failures": int(sum(r["failed"] for r in runs))}  # fmt: skip
    return out


def curve_lines(env_id: str = ENV_ID, names=tuple(CURVE_LINES)) -> dict[str, float]:
    """Each controller's mean RMSE on the learning-curve seeds (:func:`curve_line_rows`)."""
    return {name: row["rmse_mean"] for name, row in curve_line_rows(env_id, names).items()}


def plot_learning_curves(runs_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for name in RUNS:
        path = runs_dir / name / "evaluations.csv"
        if path.is_file():
            with path.open() as f:
                data = list(csv.DictReader(f))
            ax.plot([int(r["timesteps"]) for r in data], [float(r["rmse_mean"]) for r in data], marker=".",
                    label=f"{name} (1 seed)")  # fmt: skip
    for (name, value), ls in zip(curve_lines().items(), ("--", "-.", ":", (0, (5, 1)))):
        ax.axhline(value, color="k", ls=ls, lw=1, label=f"{name} alone")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_xlabel("env steps (agent steps at 50 Hz, 1 env)")
    ax.set_ylabel("RMSE on seeds 9000–9003 [m, rad]")
    ax.legend(fontsize=7)
    ax.set_title("Cart-pole, mass scale ~ U(1, 3): one training seed per run, no confidence band")
    fig.tight_layout()
    fig.savefig(FIGURES / "published_modes_learning_curves_cartpole.png", dpi=120)
    plt.close(fig)


def ship(runs_dir: Path) -> None:
    """Copy the runs whose summary says ``beats_mf_pdqp`` (:data:`SHIP_RULE`) into agents/data/cartpole/,
    with their portable export and the record of how they were made."""

    rows = []
    with (FIGURES / "published_modes_cartpole_episodes.csv").open() as f:
        rows = [ra._typed(r) for r in csv.DictReader(f)]
    summary = {(s["controller"], s["split"]): s for s in summarize(rows, runs_dir)}
    for name in SHIP_CANDIDATES:
        src = runs_dir / name / "model.zip"
        s = summary.get((name, "test"))
        if s is None or not src.is_file():
            print(f"{name}: not evaluated; not shipped")
            continue
        if not s["beats_mf_pdqp"]:
            print(f"{name}: does not meet '{SHIP_RULE}'; not shipped")
            continue
        ra.ship_agent(name, src, "cartpole", runs_dir)
    ra.write_data_readme()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("command", choices=("train", "evaluate", "ship"))
    parser.add_argument("--runs", default=str(ROOT / "runs" / "agents2"), help="run folders")
    args = parser.parse_args()
    runs_dir = Path(args.runs)
    {"train": train, "evaluate": evaluate, "ship": ship}[args.command](runs_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

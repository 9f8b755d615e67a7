"""Residual agents on the honest bipeds (PPO; SAC too on the walk): the walk (``Biped5WalkResidual-v0``)
and one step (``Biped5StepResidual-v1``).

    python benchmarks/biped_agents.py train [--only NAME ...]   # pdqp-train runs, one after the other
    python benchmarks/biped_agents.py evaluate [--only walk|step]  # held-out seeds, tables, goals
    python benchmarks/biped_agents.py report [--only walk|step]    # the summary again from the episodes CSV
    python benchmarks/biped_agents.py figure                    # the walk over training seeds (PNG)
    python benchmarks/biped_agents.py ship                      # the runs that meet their SHIP_RULE

**Protocol, each run fixed before it was trained** (docs/residual_agents.md, "Round two on the honest
biped"). Runs (:data:`RUNS`), unless their entry below says otherwise: PPO with the documented defaults
(``pdqp_gym.agents.algorithms``: 64×64 MLPs, n_steps 1024, batch 256, 10 epochs, γ = 0.98, λ = 0.95,
lr 3e-4, clip 0.2, log σ₀ = −1), mode
``reference`` on the model-free PD-QP (its documented defaults, on the step clock), seed 0, one env
(``--n-envs 1 --vec dummy --torch-threads 1``), mass scale ~ U(1, 3) per episode (the residual ids'
default), 50 Hz agent, tracking reward of the residual view (σ = 0.1 rad), learning-curve seeds
9000–9003. The step budget was chosen from the measured agent steps/s so that one run takes ≤ 25 min
on the shared 2 cores; ``--max-minutes 25`` stops a run that would take longer (its metadata then
says how many steps it took).

- ``residual_ppo_walk``: ``pdqp_gym/Biped5WalkResidual-v0``, 200 000 env steps.
- ``residual_ppo_step_v2``: ``pdqp_gym/Biped5StepResidual-v1``, 100 000 env steps.
- ``residual_ppo_walk_long``: the walk run again with a larger budget, fixed before it was trained: the
  same protocol and hyperparameters, except two envs in SB3's ``SubprocVecEnv`` (``--n-envs 2 --vec
  subproc``: one per core, so each PPO update sees 2 × 1024 agent steps) and as many env steps as fit in
  35 minutes (``--steps 600000 --max-minutes 35``: the cap, not the step count, is meant to stop it).
  It is a larger budget, not a tuned default; ``residual_ppo_walk`` stays the first run as it was.
- ``residual_ppo_walk_long_seed1`` and ``residual_ppo_walk_long_seed2``: the walk over training seeds,
  fixed before either was trained. ``residual_ppo_walk_long``'s command with ``--seed 1`` and ``--seed 2``
  and ``--steps 552960``: the 270 PPO updates of 2 048 agent steps that seed 0 made before its 35-minute
  cap stopped it 948 env steps into a 271st rollout, which it did not train on. Their budget is that step
  count, not a time (``--max-minutes 150`` only guards against a hung run). The two train side by side.
  Seed 0's model is not on disk any more; its episodes stay in the CSV (``evaluate`` keeps the rows of a
  run whose model is absent), so the walk is reported over seeds 0, 1 and 2 (:func:`over_seeds`).
- ``residual_ppo_walk_limitcost_seed0``, ``_seed1`` and ``_seed2``: the walk with a limit-hit cost, fixed
  before any of the three was trained, after the walk over training seeds had missed goal (c) on limit
  joint-steps on every seed. ``residual_ppo_walk_long_seed1``'s command (552 960 env steps, two
  ``SubprocVecEnv`` envs, ``--max-minutes 150`` as a guard only) on seeds 0, 1 and 2, with one change: the
  residual view's ``limit_hit_cost`` = 1 (``--env-kwargs '{"limit_hit_cost": 1.0}'``), which charges each
  agent step the share of its joint-steps with the applied input at ±5 N·m. At weight 1 an agent step with
  every input at its limit costs what perfect tracking pays (the tracking reward is in (0, 1] per agent
  step): the term's own scale, chosen before training and not tuned afterwards. Goals and ship rule as for
  the walk; all three seeds are reported, whatever they give. The three train side by side.
- ``residual_ppo_walk_clf_seed0``, ``_seed1`` and ``_seed2``: the walk in the ``clf`` mode (Choi et al., RSS
  2020: corrections to the CLF row of the model-based PD-QP, ``mb_pdqp`` with the nominal model), fixed
  before any of the three was trained. ``residual_ppo_walk_limitcost_seed*``'s command (two ``SubprocVecEnv``
  envs, ``limit_hit_cost`` = 1) with ``--mode clf`` and 200 000 env steps (``residual_ppo_walk``'s budget;
  PPO ends on a whole rollout, so a run records 200 704 = 98 × 2 048): a clf-mode run measured at 270 env
  steps/s on the 2 cores (16 384 steps in 60 s, about half the reference mode's rate: ``mb_pdqp`` evaluates
  the nominal model's dynamics at every physics step), so three of 552 960 steps would take 100 minutes.
  The curves compare with the reference mode's over the first 200 000 env steps. With a = 0 the mode
  is ``mb_pdqp`` alone, which already meets (a)-(c) against ``mf_pdqp``; the agent is also set against
  ``mb_pdqp`` itself, and it does not sit on the model-free PD-QP that the issue's walk goal names. Goals and
  ship rule as for the walk; all three seeds are reported. The three train side by side.
- ``residual_sac_walk_seed0``, ``_seed1`` and ``_seed2``: SAC on the walk, fixed before any of the three was
  trained. The reference mode with ``limit_hit_cost`` = 1 (``residual_ppo_walk_limitcost_seed*``'s env) and
  SAC's documented defaults (those of ``benchmarks/sample_efficiency.py``'s SAC studies: 64×64, buffer
  300 000, batch 256, 2 000 random steps first, one gradient step per env step), one env (SAC's one gradient
  step per env step), 100 000 env steps (the SAC studies' budget; a SAC run on the biped's step took 828–1 561
  s of a shared core for it), ``--max-minutes 150`` as a guard only. Goals and ship rule as for the walk; all
  three seeds are reported. They train one after another, beside other runs.

``evaluate`` runs, in the harness's loop (the controller at every physics step of the base env, the
same loop as ``benchmarks/residual_agents.py``), ``mf_pdqp``, ``mb_pdqp`` and the runs on

- **test**: seeds 10000–10029, never used in training, mass scale of seed s =
  ``numpy.random.default_rng(s).uniform(1, 3)``;
- **outside**: mass scales 0.5 and 3.5 on seeds 10000–10004.

Per episode: how it ended, steps walked (``steps_completed``; 1 for a completed one step), the per-step
output RMSE (the mean of the env's ``step_rmse`` over the completed steps), the episode's output RMSE,
the contact violations (the walk's ``contact_violations``: physics steps with the stance foot in the air
or sliding; the one step's: the episode ended as ``"liftoff"`` or ``"slip"``), the limit joint-steps (Σ
over physics steps of the inputs at their limit, the harness's ``limit_hits``) and the physics steps.

The goals of the walk (the issue's, on the test split), each met or missed:

- (a) the agent walks at least as many steps as ``mb_pdqp`` on every test seed;
- (b) its mean per-step output RMSE is ≥ 30 % lower than ``mf_pdqp``'s;
- (c) its total contact violations and its total limit joint-steps are no more than ``mf_pdqp``'s.

**Ship rule** (:data:`SHIP_RULE`): the walk agent ships if (a), (b) and (c) are met; the one-step agent
ships if, on the test split, it completes at least as many steps as ``mf_pdqp``, has a lower mean output
RMSE, and no more contact violations and limit joint-steps.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import residual_agents as ra  # noqa: E402  (load_average, ci95, the held-out seeds, write_data_readme)

FIGURES = ROOT / "docs" / "figures"
COMMON = ["--algo", "ppo", "--mode", "reference", "--seed", "0", "--n-envs", "1", "--vec", "dummy",
          "--torch-threads", "1", "--max-minutes", "25", "--eval-every", "20000",
          "--no-progress"]  # fmt: skip
WALK_ENV = "pdqp_gym/Biped5WalkResidual-v0"
"""The residual view the walk runs train on (and the learning-curve lines of :func:`figure` run on)."""
RUNS = {
    "residual_ppo_walk": ("walk", ["--env", WALK_ENV, "--steps", "200000"]),
    "residual_ppo_step_v2": ("step", ["--env", "pdqp_gym/Biped5StepResidual-v1", "--steps", "100000"]),
    "residual_ppo_walk_long": ("walk", ["--env", WALK_ENV, "--steps", "600000",
                                        "--n-envs", "2", "--vec", "subproc", "--max-minutes", "35"]),
    **{f"residual_ppo_walk_long_seed{seed}": ("walk", [
        "--env", WALK_ENV, "--seed", str(seed), "--steps", "552960",
        "--n-envs", "2", "--vec", "subproc", "--max-minutes", "150"]) for seed in (1, 2)},
    **{f"residual_ppo_walk_limitcost_seed{seed}": ("walk", [
        "--env", WALK_ENV, "--seed", str(seed), "--steps", "552960",
        "--n-envs", "2", "--vec", "subproc", "--max-minutes", "150",
        "--env-kwargs", '{"limit_hit_cost": 1.0}']) for seed in (0, 1, 2)},
    **{f"residual_ppo_walk_clf_seed{seed}": ("walk", [
        "--env", WALK_ENV, "--mode", "clf", "--seed", str(seed), "--steps", "200000",
        "--n-envs", "2", "--vec", "subproc", "--max-minutes", "150",
        "--env-kwargs", '{"limit_hit_cost": 1.0}']) for seed in (0, 1, 2)},
    **{f"residual_sac_walk_seed{seed}": ("walk", [
        "--env", WALK_ENV, "--algo", "sac", "--seed", str(seed), "--steps", "100000", "--max-minutes", "150",
        "--env-kwargs", '{"limit_hit_cost": 1.0}']) for seed in (0, 1, 2)},
}  # fmt: skip
"""name -> (task, the flags that differ from :data:`COMMON`; they come after it, so they override it)."""
BASE_ENVS = {"walk": "pdqp_gym/Biped5Walk-v0", "step": "pdqp_gym/Biped5Step-v2"}
CONTROLLERS = ["mf_pdqp", "mb_pdqp"]
TEST_SEEDS = ra.TEST_SEEDS
OUTSIDE = {"mass_scales": [0.5, 3.5], "seeds": list(range(10000, 10005))}
SHIP_RULE = {
    "walk": "goals (a), (b) and (c) met on the test split",
    "step": "on the test split: at least as many completed steps as mf_pdqp, a lower mean output RMSE, "
    "no more contact violations and limit joint-steps",
}


def train(runs_dir: Path, only: list[str] | None) -> None:
    exe = Path(sys.executable).with_name("pdqp-train")
    for name, (_, flags) in RUNS.items():
        if only and name not in only:
            continue
        out = runs_dir / name
        cmd = ra.pending(name, out, ["nice", "-n", "10", str(exe), *COMMON, *flags])
        if cmd is None:
            continue
        out.parent.mkdir(parents=True, exist_ok=True)
        ra.run_training(name, cmd, out, out.with_suffix(".log"))


def episode(ctrl, task: str, mass_scale: float, seed: int) -> dict:
    """The harness's loop on the base env of ``task``: ctrl at every physics step; the module's metrics."""
    import gymnasium as gym

    env = gym.make(BASE_ENVS[task], mass_scale=mass_scale, disable_env_checker=True)
    try:
        _, info = env.reset(seed=seed)
        ctrl.reset()
        sq, n, hits = 0.0, 0, 0
        qs = [info["q"].copy()]
        gait = env.unwrapped.gait
        while True:
            u = ctrl(info["t"], info["q"], info["qd"])
            _, _, terminated, truncated, info = env.step(u)
            if task == "step":
                qs.append(info["q"].copy())
            e2 = float(info["error"] @ info["error"])
            if math.isfinite(e2):
                sq, n = sq + e2, n + 1
            hits += int(info["limit_hit"].sum())
            if terminated or truncated:
                break
    finally:
        env.close()
    reason = info["termination_reason"]
    if task == "walk":
        steps, step_rmse = int(info["steps_completed"]), list(info["step_rmse"])
        violations = int(info["contact_violations"])
        lengths, durations = list(info["step_lengths"]), list(info["step_durations"])
    else:
        steps = int(reason == "step_complete")
        step_rmse = [math.sqrt(sq / n)] if steps else []
        violations = int(reason in ("liftoff", "slip"))
        touchdown = info.get("touchdown") if steps else None
        lengths = [touchdown["step_length"]] if touchdown else []
        durations = [touchdown["t"]] if touchdown else []
    check = ""
    if task == "step" and steps:  # docs/biped_walk.md's independent check of a completed step
        from pdqp_gym.evaluation.biped_walk import contact_check

        passed = contact_check(np.array(qs), mass_scale, env.unwrapped.friction, lengths[0], gait.step_length)
        check = "passed" if passed["passed"] else "FAILED"
    return {"end": reason, "steps": steps, "t_end": round(float(info["t"]), 3),
            "step_rmse_mean": float(np.mean(step_rmse)) if step_rmse else math.nan,
            "rmse": math.sqrt(sq / n) if n else math.nan, "contact_violations": violations,
            "limit_hits": hits, "physics_steps": n,
            "step_length_mean": float(np.mean(lengths)) if lengths else math.nan,
            "step_duration_mean": float(np.mean(durations)) if durations else math.nan,
            "independent_check": check}  # fmt: skip


def cases() -> list[tuple[str, float, int]]:
    """(split, mass scale, seed) of the protocol (module docstring)."""
    out = [("test", float(np.random.default_rng(s).uniform(1.0, 3.0)), s) for s in TEST_SEEDS]
    return out + [("outside", m, s) for m in OUTSIDE["mass_scales"] for s in OUTSIDE["seeds"]]


def algo(flags: list[str]) -> str:
    """The algorithm of a run (its last ``--algo``; :data:`COMMON`'s PPO unless its flags override it)."""
    full = [*COMMON, *flags]
    return full[len(full) - full[::-1].index("--algo")]  # the value after the last --algo


def controllers(task: str, runs_dir: Path) -> dict:
    import gymnasium as gym

    from pdqp_gym import baselines
    from pdqp_gym.agents import make_controller

    env = gym.make(BASE_ENVS[task])
    out = {name: baselines.make(name, env) for name in CONTROLLERS}
    for name, (run_task, flags) in RUNS.items():
        path = runs_dir / name / "model.zip"
        if run_task != task:
            continue
        if path.is_file():
            out[name] = make_controller(f"residual_{algo(flags)}:{path}", env)
        else:
            print(f"{name}: no model at {path}; skipped (run `train` first)")
    env.close()
    return out


def summarize(rows: list[dict]) -> list[dict]:
    """Per controller and split: steps, per-step RMSE, contact violations, limit hits, and the goals (NaN
    means where no episode completed a step)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the mean of no completed step is NaN
        return _summarize(rows)


def _summarize(rows: list[dict]) -> list[dict]:
    keyed = {(r["controller"], r["split"], r["mass_scale"], r["seed"]): r for r in rows}
    out = []
    for name in dict.fromkeys(r["controller"] for r in rows):
        for split in ("test", "outside"):
            mine = [r for r in rows if r["controller"] == name and r["split"] == split]
            if not mine:
                continue
            mf = [keyed[("mf_pdqp", split, r["mass_scale"], r["seed"])] for r in mine]
            mb = [keyed[("mb_pdqp", split, r["mass_scale"], r["seed"])] for r in mine]
            steps = np.array([r["steps"] for r in mine], dtype=float)
            step_rmse = np.array([r["step_rmse_mean"] for r in mine], dtype=float)
            mf_step_rmse = float(np.nanmean([r["step_rmse_mean"] for r in mf]))
            physics = sum(r["physics_steps"] for r in mine)
            s = {
                "controller": name, "split": split, "episodes": len(mine),
                "steps_mean": float(steps.mean()), "steps_min": int(steps.min()),
                "successes": sum(r["end"] in ("walked", "step_complete") for r in mine),
                "step_rmse_mean": float(np.nanmean(step_rmse)), "step_rmse_ci95": ra.ci95(step_rmse),
                "rmse_mean": float(np.nanmean([r["rmse"] for r in mine])),
                "contact_violations": sum(r["contact_violations"] for r in mine),
                "limit_hits": sum(r["limit_hits"] for r in mine), "physics_steps": physics,
                "checks_passed": (sum(r.get("independent_check") == "passed" for r in mine)
                                  if any(r.get("independent_check") for r in mine) else None),  # none run
                "step_length": float(np.nanmean([r["step_length_mean"] for r in mine])),
                "step_duration": float(np.nanmean([r["step_duration_mean"] for r in mine])),
                "goal_a": all(r["steps"] >= b["steps"] for r, b in zip(mine, mb)),
                "step_rmse_change": float(np.nanmean(step_rmse)) / mf_step_rmse - 1.0,
            }  # fmt: skip
            s["goal_b"] = s["step_rmse_change"] <= -0.30
            s["goal_c"] = (s["contact_violations"] <= sum(r["contact_violations"] for r in mf)
                           and s["limit_hits"] <= sum(r["limit_hits"] for r in mf))  # fmt: skip
            s["ship_step"] = (s["successes"] >= sum(r["end"] == "step_complete" for r in mf) and s["goal_c"]
                              and s["rmse_mean"] < float(np.nanmean([r["rmse"] for r in mf])))  # fmt: skip
            out.append(s)
    return out


def markdown(summary: list[dict]) -> str:
    def yes(v: bool) -> str:
        return "met" if v else "missed"

    lines = [
        "| controller | split | episodes | steps mean (min) | successes (independent check passed) | "
        "per-step output RMSE ± 95% CI | "
        "change vs mf_pdqp | episode RMSE | contact violations | limit joint-steps | physics steps | "
        "step [m] in [s] | (a) | (b) | (c) |",
        "|" + "---|" * 15,
    ]
    for s in summary:
        lines.append(
            f"| {s['controller']} | {s['split']} | {s['episodes']} | "
            f"{s['steps_mean']:.1f} ({s['steps_min']}) | "
            f"{s['successes']}/{s['episodes']} ({'—' if s['checks_passed'] is None else s['checks_passed']}) "
            "| "
            f"{s['step_rmse_mean']:.4f} ± {s['step_rmse_ci95']:.4f} | "
            f"{100 * s['step_rmse_change']:+.1f}% | {s['rmse_mean']:.4f} | {s['contact_violations']} | "
            f"{s['limit_hits']} | {s['physics_steps']} | "
            f"{s['step_length']:.3f} in {s['step_duration']:.3f} | "
            f"{yes(s['goal_a'])} | {yes(s['goal_b'])} | "
            f"{yes(s['goal_c'])} |"
        )
    return "\n".join(lines)


def evaluate(runs_dir: Path, only: list[str] | None) -> None:
    import pdqp_gym  # noqa: F401

    for task in ("walk", "step"):
        if only and task not in only:
            continue
        ctrls = controllers(task, runs_dir)
        fresh, start = {}, time.perf_counter()
        for name, ctrl in ctrls.items():
            fresh[name] = [{"controller": name, "split": split, "mass_scale": mass, "seed": seed,
                            **episode(ctrl, task, mass, seed)} for split, mass, seed in cases()]  # fmt: skip
            print(f"{task}: evaluated {name} ({time.perf_counter() - start:.0f} s, load {ra.load_average()})",
                  flush=True)  # fmt: skip
        path = FIGURES / f"biped_agents_{task}_episodes.csv"
        order = [*CONTROLLERS, *RUNS]
        rows = sorted(
            [r for name in fresh for r in fresh[name]] + kept_rows(task, fresh),
            key=lambda r: order.index(r["controller"]),
        )  # stable: each run's cases in order
        ra.write_csv(path, rows)
        report(task, runs_dir)


def kept_rows(task: str, fresh: dict[str, list[dict]]) -> list[dict]:
    """The episodes CSV's rows of the runs of ``task`` that were not evaluated again (their model is
    absent), kept beside the new rows while ``mf_pdqp``'s and ``mb_pdqp``'s episodes are unchanged
    (:func:`residual_agents.kept_episodes`)."""
    path = FIGURES / f"biped_agents_{task}_episodes.csv"
    if not path.is_file():
        return []

    def outcome(r: dict) -> tuple:  # NaN (no step completed) written as "nan" compares equal as text
        return (r["end"], int(r["steps"]), int(r["limit_hits"]), int(r["contact_violations"]),
                repr(float(r["step_rmse_mean"])), repr(float(r["rmse"])))  # fmt: skip

    evaluated = [r for rows in fresh.values() for r in rows]
    case = lambda r: (r["split"], float(r["mass_scale"]), int(r["seed"]))  # noqa: E731
    return ra.kept_episodes(path, read_episodes(task), evaluated, RUNS, case, outcome)


WALK_SEEDS = {
    "tracking": {0: "residual_ppo_walk_long", **{s: f"residual_ppo_walk_long_seed{s}" for s in (1, 2)}},
    "limit-hit cost 1": {s: f"residual_ppo_walk_limitcost_seed{s}" for s in (0, 1, 2)},
    "clf mode, limit-hit cost 1": {s: f"residual_ppo_walk_clf_seed{s}" for s in (0, 1, 2)},
    "SAC, limit-hit cost 1": {s: f"residual_sac_walk_seed{s}" for s in (0, 1, 2)},
}
"""Family (the reward, and the mode or algorithm where not ``reference`` or PPO) -> training seed -> run:
the walks over training seeds (module docstring)."""


def over_seeds(summary: list[dict]) -> str:
    """The walks over training seeds (:data:`WALK_SEEDS`), one block per family: each seed's row of
    :func:`summarize` and, per split, the mean ± 95 % CI (Student t) over the seeds of the per-seed numbers,
    and on how many seeds each goal is met. A family (or split) with fewer than two seeds evaluated on it
    has no block; with none, the text is empty."""
    keyed = {(s["controller"], s["split"]): s for s in summary}
    lines = [
        "| family | training seed | split | walked 20 | steps mean | per-step output RMSE [rad] | "
        "vs mf_pdqp | contact violations | limit joint-steps | (a) | (b) | (c) |",
        "|" + "---|" * 12,
    ]
    header = len(lines)
    for family, seeds in WALK_SEEDS.items():
        lines += _seed_block(family, seeds, keyed)
    return "\n".join(lines) if len(lines) > header else ""


GOALS = ("goal_a", "goal_b", "goal_c")


def _seed_block(family: str, seeds: dict[int, str], keyed: dict) -> list[str]:
    """:func:`over_seeds`' rows of one family."""
    lines = []
    splits = {split: [(seed, keyed[(name, split)]) for seed, name in seeds.items()
                      if (name, split) in keyed] for split in ("test", "outside")}  # fmt: skip
    if len(splits["test"]) < 2:
        return []
    for split, mine in splits.items():
        if len(mine) < 2:
            continue
        for seed, r in mine:
            cells = [family, seed, split, f"{r['successes']}/{r['episodes']}", f"{r['steps_mean']:.1f}",
                     f"{r['step_rmse_mean']:.4f}", f"{100 * r['step_rmse_change']:+.1f} %",
                     r["contact_violations"], r["limit_hits"],
                     *("met" if r[g] else "missed" for g in GOALS)]  # fmt: skip
            lines.append("| " + " | ".join(map(str, cells)) + " |")

        def cell(key: str, fmt: str, scale: float = 1.0) -> str:
            v = scale * np.array([r[key] for _, r in mine], dtype=float)
            return f"{v.mean():{fmt}} ± {ra.ci95(v):{fmt.lstrip('+')}}"

        cells = [family, f"mean ± 95 % CI (n = {len(mine)})", split, cell("successes", ".1f"),
                 cell("steps_mean", ".1f"), cell("step_rmse_mean", ".4f"),
                 f"{cell('step_rmse_change', '+.1f', 100)} %", cell("contact_violations", ".0f"),
                 cell("limit_hits", ".0f"),
                 *(f"{sum(r[g] for _, r in mine)}/{len(mine)} seeds" for g in GOALS)]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def walk_curves(family: str) -> dict[int, list[dict]]:
    """Training seed -> the learning curve ``report`` copied to ``docs/figures/biped_agents_<run>_curve.csv``
    (the points every 20 000 env steps on the curve seeds 9000–9003, and the final model's), for the walks
    of ``family`` (:data:`WALK_SEEDS`)."""
    out = {}
    for seed, name in WALK_SEEDS[family].items():
        path = FIGURES / f"biped_agents_{name}_curve.csv"
        if path.is_file():
            with path.open() as f:
                out[seed] = [{k: float(v) for k, v in r.items() if k != "seeds"} for r in csv.DictReader(f)]
    return out


def figure() -> Path:
    """``docs/figures/biped_agents_walk_seeds.png``: the walks' learning curves over the training seeds, one
    mean and 95 % band per family of :data:`WALK_SEEDS` with at least two curves, with ``mf_pdqp`` and
    ``mb_pdqp`` alone on the same curve seeds as lines. Each run's last point is its final model; they are
    drawn at the largest final step count of their family."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import published_modes as pm
    import sample_efficiency as se

    families = {family: c for family in WALK_SEEDS if len(c := walk_curves(family)) >= 2}
    if not families:
        raise SystemExit("figure: no family has the curves of two training seeds; run `report`")
    lines = pm.curve_line_rows(WALK_ENV, ("mf_pdqp", "mb_pdqp"))
    panels = [("rmse_mean", "output RMSE [rad], mean of 4 episodes", True, math.inf),
              ("failures", "episodes that did not walk 20 steps (of 4)", False, 4.0),
              ("limit_hit_steps", "physics steps at a limit\n(any input; Σ over 4 episodes)", True,
               math.inf)]  # fmt: skip
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.0))
    for i, (family, curves) in enumerate(families.items()):
        color = ("C0", "C1", "C4", "C5", "C6", "C7")[i % 6]  # C2 and C3: the controllers' lines
        final = max(int(c[-1]["timesteps"]) for c in curves.values())
        grid = sorted(set.intersection(*[{int(r["timesteps"]) for r in c[:-1] if r["timesteps"] % 20_000 == 0}
                                         for c in curves.values()]))  # fmt: skip
        x = np.array([*grid, final])

        def column(key: str, curves=curves, grid=grid) -> np.ndarray:
            return np.array([[next(r[key] for r in c if r["timesteps"] == t) for t in grid] + [c[-1][key]]
                             for c in curves.values()])  # fmt: skip

        for ax, (key, _, log, high) in zip(axes, panels):
            se._band(ax, x, column(key), f"{family} (seeds {', '.join(map(str, curves))})", color, log=log,
                     high=high)  # fmt: skip
    for ax, (key, label, log, _) in zip(axes, panels):
        for color, name in (("C3", "mf_pdqp"), ("C2", "mb_pdqp")):
            ax.axhline(lines[name][key], color=color, ls="--", lw=1.2, label=f"{name} alone")
        ax.set_xlabel("env steps (agent steps at 50 Hz)")
        ax.set_ylabel(label)
        if log:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="center right")
    fig.suptitle("Biped5WalkResidual-v0 over training seeds, by family (reward; mode and algorithm where not "
                 "reference and PPO)\ncurve seeds 9000–9003, mass scale ~ U(1, 3); mean and 95 % band; the "
                 "last point is each run's final model", fontsize=10)  # fmt: skip
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    out = FIGURES / "biped_agents_walk_seeds.png"
    fig.savefig(out, dpi=120)
    plt.close(fig)
    print(f"wrote {out} ({', '.join(f'{k} {v}' for k, v in lines.items())})")
    return out


def read_episodes(task: str) -> list[dict]:
    """The rows ``evaluate`` wrote to ``docs/figures/biped_agents_<task>_episodes.csv``, typed."""
    with (FIGURES / f"biped_agents_{task}_episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for key in ("mass_scale", "t_end", "step_rmse_mean", "rmse", "step_length_mean",
                    "step_duration_mean"):  # fmt: skip
            r[key] = float(r[key])
        for key in ("seed", "steps", "contact_violations", "limit_hits", "physics_steps"):
            r[key] = int(r[key])
        r.setdefault("independent_check", "")
    return rows


def by_mass(rows: list[dict]) -> str:
    """Every test episode by mass scale: each controller's steps and ending (and limit joint-steps)."""
    names = list(dict.fromkeys(r["controller"] for r in rows))
    keyed = {(r["controller"], r["seed"]): r for r in rows if r["split"] == "test"}
    head = " | ".join(f"{n}: steps, end (limit joint-steps)" for n in names)
    lines = [f"| mass scale | seed | {head} |", "|" + "---|" * (2 + len(names))]
    for seed in sorted({k[1] for k in keyed}, key=lambda s: keyed[(names[0], s)]["mass_scale"]):
        cells = [f"{keyed[(n, seed)]['steps']}, {keyed[(n, seed)]['end']} ({keyed[(n, seed)]['limit_hits']})"
                 for n in names]  # fmt: skip
        lines.append(f"| {keyed[(names[0], seed)]['mass_scale']:.2f} | {seed} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def report(task: str, runs_dir: Path) -> None:
    """Write ``docs/figures/biped_agents_<task>_summary.md`` from the episodes CSV (and print it)."""
    rows = read_episodes(task)
    for name, (run_task, _) in RUNS.items():
        curve = runs_dir / name / "evaluations.csv"
        if run_task == task and curve.is_file() and (runs_dir / name / "model.zip").is_file():  # finished
            shutil.copyfile(curve, FIGURES / f"biped_agents_{name}_curve.csv")
    summary = summarize(rows)
    parts = [markdown(summary), *([over_seeds(summary)] if task == "walk" else []),
             training_record(task, runs_dir), by_mass(rows)]  # fmt: skip
    table = "\n\n".join(p for p in parts if p)
    (FIGURES / f"biped_agents_{task}_summary.md").write_text(table + "\n")
    print(table)


TRAINING_FIELDS = ["run", "task", "env_steps", "train_wall_s", "whole_run_s", "load_before", "load_after",
                   "training_episodes", "mean_episode_length", "failed_episodes", "timed_out_episodes",
                   "limit_share_pct", "contact_violations"]  # fmt: skip
INPUTS = 4
SAFETY_FIELDS = ("failed_episodes", "timed_out_episodes", "limit_share_pct", "contact_violations")
"""The biped's actuated joints: the limit share's joint-steps are physics steps × 4."""


def training_safety(out: Path) -> dict:
    """The training episodes' safety totals of the run in ``out`` (its ``training_safety.csv``, one row per
    training episode, written by ``pdqp-train``): episodes that failed, of them those that reached the
    horizon (a walk too slow, not a fall), the share of joint-steps at a torque limit [%] and the contact
    violations [physics steps]; empty strings for a run without that file."""
    from pdqp_gym.agents.callbacks import read_safety

    path = out / "training_safety.csv"
    if not path.is_file():
        return dict.fromkeys(SAFETY_FIELDS, "")
    rows = read_safety(path)
    physics = sum(r["physics_steps"] for r in rows)
    limit = sum(r["torque_limit_joint_steps"] for r in rows)
    return {"failed_episodes": sum(r["failed"] for r in rows),
            "timed_out_episodes": sum(r["termination_reason"] == "time_limit" for r in rows),
            "limit_share_pct": f"{100 * limit / (INPUTS * physics):.2f}" if physics else "",
            "contact_violations": sum(r["contact_violations"] for r in rows)}  # fmt: skip


def training_record(task: str, runs_dir: Path) -> str:
    """Each run's steps, wall time and load, its training episodes from the SB3 Monitor (how many, how long)
    and their safety from its ``training_safety.csv`` (:func:`training_safety`).

    The rows live in ``docs/figures/biped_agents_training.csv``: a run found in ``runs_dir`` updates its
    row, a run whose folder is gone keeps the row it had."""
    from pdqp_gym.agents import metadata

    path = FIGURES / "biped_agents_training.csv"
    rows = {}
    if path.is_file():
        with path.open() as f:
            rows = {r["run"]: r for r in csv.DictReader(f)}
    for name, (run_task, _) in RUNS.items():
        out = runs_dir / name
        if not (out / "model.zip").is_file():
            continue
        meta = metadata.read(out / "model.zip")
        bench = (
            json.loads((out / "benchmark_run.json").read_text())
            if (out / "benchmark_run.json").is_file()
            else {}
        )
        lengths = []
        for monitor in sorted((out / "monitor").glob("*/*.monitor.csv")):
            with monitor.open() as f:
                next(f)
                lengths += [int(r["l"]) for r in csv.DictReader(f)]
        rows[name] = {"run": name, "task": run_task, "env_steps": meta["timesteps"],
                      "train_wall_s": f"{meta['train_wall_s']:.1f}",
                      "whole_run_s": f"{bench.get('wall_s', math.nan):.0f}",
                      "load_before": bench.get("load_before", "?"),
                      "load_after": bench.get("load_after", "?"),
                      "training_episodes": len(lengths),
                      "mean_episode_length": f"{np.mean(lengths) if lengths else math.nan:.1f}",
                      **training_safety(out)}  # fmt: skip
    ordered = [rows[n] for n in RUNS if n in rows] + [r for n, r in rows.items() if n not in RUNS]
    ra.write_csv(path, ordered, TRAINING_FIELDS)
    lines = ["| run | env steps | training wall-clock [s] | whole run [s] | load before → after | training "
             "episodes | mean episode length [agent steps] | failed | of them at the horizon | at a torque "
             "limit [% of joint-steps] | contact violations [physics steps] |",
             "|" + "---|" * 11]  # fmt: skip
    for r in ordered:
        if r["task"] == task:
            safety = ("—" if r.get(k) in (None, "") else r[k] for k in SAFETY_FIELDS)  # 0 is a count
            cells = [r["run"], r["env_steps"], r["train_wall_s"], r["whole_run_s"],
                     f"{r['load_before']} → {r['load_after']}", r["training_episodes"],
                     r["mean_episode_length"], *safety]  # fmt: skip
            lines.append("| " + " | ".join(map(str, cells)) + " |")
    return "\n".join(lines)


def ship(runs_dir: Path) -> None:
    """Copy the runs that meet :data:`SHIP_RULE` into agents/data/biped5/ with their portable export and
    the record of how they were made. Evaluation lists a shipped agent on the env it was trained on
    (``pdqp_gym.agents.registry.listed_on``), so the one-step agent runs on ``Biped5Step-v2`` only."""

    for name, (task, _) in RUNS.items():
        path = FIGURES / f"biped_agents_{task}_episodes.csv"
        src = runs_dir / name / "model.zip"
        if not path.is_file() or not src.is_file():
            print(f"{name}: not evaluated; not shipped")
            continue
        rows = read_episodes(task)
        summary = {(s["controller"], s["split"]): s for s in summarize(rows)}
        s = summary.get((name, "test"))
        ok = s is not None and (
            s["goal_a"] and s["goal_b"] and s["goal_c"] if task == "walk" else s["ship_step"]
        )
        if not ok:
            print(f"{name}: does not meet '{SHIP_RULE[task]}'; not shipped")
            continue
        ra.ship_agent(name, src, "biped5", runs_dir)
    ra.write_data_readme()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("command", choices=("train", "evaluate", "report", "figure", "ship"))
    parser.add_argument("--runs", default=str(ROOT / "runs" / "bipedrl"), help="run folders")
    parser.add_argument("--only", nargs="*", help="only these runs (train) or tasks (evaluate: walk, step)")
    args = parser.parse_args()
    runs_dir = Path(args.runs)
    if args.command == "train":
        train(runs_dir, args.only)
    elif args.command == "evaluate":
        evaluate(runs_dir, args.only)
    elif args.command == "report":  # the summary again from the episodes CSV, no episode rerun
        for task in args.only or ("walk", "step"):
            report(task, runs_dir)
    elif args.command == "figure":
        figure()
    else:
        ship(runs_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Wall time of ``pdqp-train`` on the cart-pole residual env: the default vec env against ``--vec native``.

    python benchmarks/training_wall_time.py run --vec subproc --out runs/wall/subproc [-- EXTRA FLAGS]
    python benchmarks/training_wall_time.py run --vec native --n-envs 16 --out runs/wall/native16 \
        -- --hyperparams '{"n_steps": 128}'
    python benchmarks/training_wall_time.py rmse runs/wall/subproc runs/wall/native16

``run`` trains the shipped ``residual_ppo`` cart-pole agent's command (PPO, mode ``reference``, 100,000 env
steps, seed 0; agents/data/README.md) under ``nice -n 10`` with the chosen ``--vec`` and ``--n-envs``, and
prints the whole command's wall time and the load average (1/5/15 min) before and after. ``rmse`` scores
each run's ``model.zip`` on the held-out test set of ``benchmarks/residual_agents.py`` (seeds 10000–10029,
mass scale drawn from (1, 3)), in the harness's loop, and prints the mean RMSE against the shipped agent's.
Not a timed test: the wall time depends on the load, so run the variants back to back.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from residual_agents import HELD_OUT, TEST_SEEDS, episode, load_average  # noqa: E402

ENV_ID = "pdqp_gym/CartPoleTrackResidual-v0"
BASE_ID = "pdqp_gym/CartPoleTrack-v0"
FLAGS = ["--algo", "ppo", "--mode", "reference", "--steps", "100000", "--seed", "0", "--no-progress",
         "--max-minutes", "30"]  # fmt: skip
"""The shipped agent's flags (agents/data/README.md), with room for a slow run under load."""


def run(vec: str, n_envs: int, out: Path, extra: list[str]) -> None:
    exe = Path(sys.executable).with_name("pdqp-train")
    cmd = ["nice", "-n", "10", str(exe), "--env", ENV_ID, *FLAGS, "--vec", vec, "--n-envs", str(n_envs),
           "--out", str(out), *extra]  # fmt: skip
    print(f"command: pdqp-train {' '.join(cmd[4:])}", flush=True)
    print(f"load before: {load_average()}", flush=True)
    start = time.perf_counter()
    code = subprocess.call(cmd)
    wall = time.perf_counter() - start
    print(f"exit {code}; wall time {wall:.1f} s; load after: {load_average()}", flush=True)


def rmse(runs: list[Path]) -> None:
    import gymnasium as gym

    import pdqp_gym  # noqa: F401
    from pdqp_gym.agents import make_controller

    env = gym.make(BASE_ID)
    cases = [(float(np.random.default_rng(s).uniform(*HELD_OUT["mass_scale"])), s) for s in TEST_SEEDS]
    named = {"shipped residual_ppo": "residual_ppo"}
    named.update({str(r): f"residual_ppo:{r / 'model.zip'}" for r in runs})
    print(f"{'agent':40s} {'held-out RMSE (mean of 30)':>28s}")
    for label, spec in named.items():
        ctrl = make_controller(spec, env)
        values = [episode(ctrl, BASE_ID, mass, seed)["rmse"] for mass, seed in cases]
        print(f"{label:40s} {float(np.mean(values)):28.4f}", flush=True)
    env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run")
    p_run.add_argument("--vec", default="subproc")
    p_run.add_argument("--n-envs", type=int, default=2)
    p_run.add_argument("--out", type=Path, required=True)
    p_run.add_argument("extra", nargs="*")
    p_rmse = sub.add_parser("rmse")
    p_rmse.add_argument("runs", nargs="+", type=Path)
    args = parser.parse_args()
    if args.command == "run":
        run(args.vec, args.n_envs, args.out, args.extra)
    else:
        rmse(args.runs)


if __name__ == "__main__":
    main()

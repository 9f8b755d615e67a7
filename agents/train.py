"""``pdqp-train``: PPO, SAC or TD3 on a residual env; vectorised, seeded, checkpointed, resumable.

    pdqp-train --algo sac --mode reference --steps 100000 --seed 0 --out runs/sac_ref

writes into ``--out``:

- ``config.json``: the run's full configuration (written first; a second run into the same
  folder refuses to start unless ``--resume``);
- ``checkpoints/model_<steps>_steps.zip`` every ``--checkpoint-every`` env steps (and the newest
  replay buffer for SAC/TD3), each loadable as a controller; on Ctrl-C a last checkpoint is
  written before exiting;
- ``evaluations.csv``: the learning curve, the deterministic policy's tracking RMSE on fixed
  evaluation seeds (never used by the training envs) every ``--eval-every`` env steps, with the
  wall-clock time (``pdqp_gym.agents.callbacks.EVAL_COLUMNS``);
- ``monitor/``: SB3 Monitor files of the training episodes; ``tb/`` with ``--tensorboard``;
- ``model.zip``: the final agent (``pdqp-eval --controllers residual_<algo>:OUT/model.zip``), and
  its portable export ``model.policy.json`` + ``model.policy.npz`` (``pdqp_gym.agents.portable``:
  what ``pdqp-eval`` loads, with numpy alone); each checkpoint has its export too.

``kill <pid>`` (SIGTERM) and Ctrl-C save a last checkpoint before exiting; ``--max-minutes`` stops
training at a wall-clock limit (the model is saved as usual).

``--resume`` continues from the newest checkpoint up to ``--steps`` in total (the run's saved
configuration wins over the other flags). Resuming is exact in its bookkeeping but not bit-for-bit
identical to an uninterrupted run (SB3 does not save the random generators' states).

Env steps are agent steps (50 Hz by default), summed over the vectorised envs; one is
``substeps`` (20) physics steps. Hyperparameter defaults: ``pdqp_gym.agents.algorithms``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import sys
import time
from pathlib import Path
from typing import Any

from pdqp_gym.agents.algorithms import ALGOS, algo_class, build, check_algo, hyperparameters

from pdqp_gym.wrappers.residual import MODES, check_mode

DEFAULT_ENV = "pdqp_gym/CartPoleTrackResidual-v0"
DEFAULT_STEPS = {"ppo": 600_000, "sac": 100_000, "td3": 100_000}
"""Default budgets [env steps]: what fits in about 10 minutes on 2 shared cores (docs/residual_agents.md)."""
EVAL_SEEDS = (9000, 9001, 9002, 9003)
"""Seeds of the learning-curve evaluation (the benchmark's test seeds are 10000 and up)."""


class EnvFactory:
    """Picklable ``env_id -> env`` for SubprocVecEnv workers (imports pdqp_gym there)."""

    def __init__(self, env_id: str) -> None:
        self.env_id = env_id

    def __call__(self, **kwargs: Any):
        import gymnasium as gym

        import pdqp_gym  # noqa: F401  (registers the ids in the worker)

        return gym.make(self.env_id, **kwargs).unwrapped


def _interrupt_on_sigterm() -> dict:
    """SIGTERM (and SIGINT, even where a background shell ignores it) raise KeyboardInterrupt.

    So ``kill <pid>`` of a background run saves a last checkpoint like Ctrl-C does.
    Returns the previous handlers (restored when training ends).
    """

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = {}
    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread: leave signals alone
            pass
    return previous


def _latest_checkpoint(folder: Path) -> Path | None:
    zips = sorted(folder.glob("model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[-2]))
    return zips[-1] if zips else None


def train(
    *,
    env_id: str = DEFAULT_ENV,
    algo: str = "sac",
    mode: str = "reference",
    total_timesteps: int | None = None,
    seed: int = 0,
    out: str | Path | None = None,
    n_envs: int = 2,
    vec: str = "subproc",
    env_kwargs: dict[str, Any] | None = None,
    hyperparams: dict[str, Any] | None = None,
    checkpoint_every: int = 20_000,
    eval_every: int = 10_000,
    eval_seeds: tuple[int, ...] = EVAL_SEEDS,
    resume: bool = False,
    tensorboard: bool = False,
    progress_bar: bool = True,
    torch_threads: int = 1,
    max_minutes: float | None = None,
    command: str | None = None,
    verbose: int = 0,
) -> Path:
    """Train an agent; returns the path of the final ``model.zip`` (module docstring: files)."""
    algo_class(algo)  # without the [rl] extra: ImportError naming the pip command
    import torch
    from pdqp_gym.agents import metadata
    from pdqp_gym.agents.callbacks import MetadataCheckpoint, TrackingEvaluation, WallClockLimit
    from pdqp_gym.agents.export import export
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    algo, mode = check_algo(algo), check_mode(mode)
    if vec not in ("subproc", "dummy"):
        raise ValueError(f"vec must be 'subproc' or 'dummy', got {vec!r}")
    if int(n_envs) < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs!r}")
    out = Path(out or f"runs/{env_id.split('/')[-1]}_{algo}_{mode}_s{seed}")
    config_path = out / "config.json"
    if resume:
        if not config_path.is_file():
            raise FileNotFoundError(f"--resume: no run in {out} (no config.json)")
        config = json.loads(config_path.read_text())
        if total_timesteps is not None:
            config["total_timesteps"] = int(total_timesteps)  # resuming may extend the budget
    else:
        if config_path.exists():
            raise FileExistsError(
                f"{out} already holds a run; pass --resume to continue it or choose another --out"
            )
        config = {
            "env_id": env_id,
            "algo": algo,
            "mode": mode,
            "total_timesteps": int(total_timesteps or DEFAULT_STEPS[algo]),
            "seed": int(seed),
            "n_envs": int(n_envs),
            "vec": vec,
            "env_kwargs": dict(env_kwargs or {}),
            "hyperparameters": hyperparameters(algo, hyperparams),
            "checkpoint_every": int(checkpoint_every),
            "eval_every": int(eval_every),
            "eval_seeds": [int(s) for s in eval_seeds],
            "torch_threads": int(torch_threads),
            "command": command,
            "versions": metadata.versions(),
        }
        out.mkdir(parents=True, exist_ok=True)
        config_path.write_text(json.dumps(config, indent=2) + "\n")
    env_id, algo, seed, n_envs = config["env_id"], config["algo"], config["seed"], config["n_envs"]
    env_kwargs = {**config["env_kwargs"], "mode": config["mode"]}
    total = config["total_timesteps"]

    torch.set_num_threads(config["torch_threads"])
    set_random_seed(seed)
    progress_path = out / "progress.json"
    progress = (
        json.loads(progress_path.read_text()) if progress_path.is_file() else {"wall_s": 0.0, "eval_s": 0.0}
    )
    part = len(list((out / "monitor").glob("part*"))) if (out / "monitor").is_dir() else 0
    vec_cls = SubprocVecEnv if config["vec"] == "subproc" else DummyVecEnv
    venv = make_vec_env(EnvFactory(env_id), n_envs=n_envs, seed=seed, env_kwargs=env_kwargs,
                        vec_env_cls=vec_cls, monitor_dir=str(out / "monitor" / f"part{part}"))  # fmt: skip
    eval_env = EnvFactory(env_id)(**env_kwargs)
    wrapper_config = eval_env.config()

    def meta() -> dict[str, Any]:
        return {
            "algo": algo,
            "env_id": env_id,
            "env_kwargs": config["env_kwargs"],
            "wrapper": wrapper_config,
            "seed": seed,
            "n_envs": n_envs,
            "hyperparameters": config["hyperparameters"],
            "command": config["command"],
            "versions": config["versions"],
        }

    checkpoints = out / "checkpoints"
    latest = _latest_checkpoint(checkpoints) if resume else None
    tb = str(out / "tb") if tensorboard else None
    if latest is not None:
        model = algo_class(algo).load(latest, env=venv, device="cpu", tensorboard_log=tb)
        buffer = checkpoints / f"model_replay_buffer_{model.num_timesteps}_steps.pkl"
        if hasattr(model, "replay_buffer") and buffer.is_file():
            model.load_replay_buffer(buffer)
        print(f"resuming {out} from {latest.name} ({model.num_timesteps} of {total} env steps)")
    else:
        model = build(algo, venv, seed, config["hyperparameters"], tensorboard_log=tb, verbose=verbose)
    done = int(model.num_timesteps)
    checkpoint = MetadataCheckpoint(max(config["checkpoint_every"] // n_envs, 1), checkpoints, meta)
    evaluation = TrackingEvaluation(eval_env, config["eval_seeds"], config["eval_every"],
                                    out / "evaluations.csv", wall_offset=progress["wall_s"],
                                    eval_offset=progress["eval_s"])  # fmt: skip
    start = time.perf_counter()
    callbacks = [checkpoint, evaluation]
    if max_minutes is not None:
        callbacks.append(WallClockLimit(max_minutes * 60.0, offset=progress["wall_s"]))

    def save_progress() -> None:
        progress_path.write_text(json.dumps({"timesteps": int(model.num_timesteps),
                                             "wall_s": evaluation.wall_s,
                                             "eval_s": evaluation.eval_s}) + "\n")  # fmt: skip

    previous = _interrupt_on_sigterm()
    try:
        if done < total:
            model.learn(total_timesteps=total - done, callback=callbacks, progress_bar=progress_bar,
                        reset_num_timesteps=latest is None, tb_log_name="run")  # fmt: skip
        if evaluation.last_timesteps != model.num_timesteps:
            evaluation.evaluate()  # the final point of the learning curve
    except KeyboardInterrupt:
        path = checkpoint.save_now()
        save_progress()
        print(
            f"\ninterrupted: saved {path} ({model.num_timesteps} env steps); continue with --resume",
            file=sys.stderr,
        )
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        try:
            venv.close()
        except (BrokenPipeError, EOFError, ConnectionError):  # workers already gone (Ctrl-C hits them too)
            pass
        eval_env.close()
    save_progress()
    final = out / "model.zip"
    model.save(final)
    metadata.write(final, {**meta(), "timesteps": int(model.num_timesteps), "wall_s": evaluation.wall_s,
                           "train_wall_s": evaluation.wall_s - evaluation.eval_s})  # fmt: skip
    export(model, final)  # model.policy.json + .npz: loads with numpy alone, unpickles nothing
    elapsed = time.perf_counter() - start
    print(f"trained {algo} ({config['mode']}) for {model.num_timesteps} env steps in {elapsed:.0f} s "
          f"(this process); model: {final}; learning curve: {out / 'evaluations.csv'}")  # fmt: skip
    return final


def _seeds(text: str) -> tuple[int, ...]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            lo, hi = part.split("-")
            out += range(int(lo), int(hi) + 1)
        elif part:
            out.append(int(part))
    return tuple(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="pdqp-train",
        description="Train a Stable-Baselines3 agent on a pdqp_gym residual env (PD-QP underneath).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--env", default=DEFAULT_ENV, help="residual env id")
    parser.add_argument("--algo", default="sac", choices=ALGOS)
    parser.add_argument(
        "--mode",
        default="reference",
        choices=MODES,
        help="residual added to the QP's u_ref (reference), to its output (torque), or no QP (raw)",
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help=f"total env steps (agent steps over all envs); default per algo: {DEFAULT_STEPS}",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="run folder (default runs/<env>_<algo>_<mode>_s<seed>)")
    parser.add_argument("--n-envs", type=int, default=2, help="parallel envs")
    parser.add_argument("--vec", default="subproc", choices=("subproc", "dummy"), help="SB3 vec env class")
    parser.add_argument(
        "--env-kwargs", default="{}", help="JSON dict for gym.make, e.g. '{\"policy_rate\": 25}'"
    )
    parser.add_argument("--hyperparams", default="{}", help="JSON dict overriding the algorithm's defaults")
    parser.add_argument("--checkpoint-every", type=int, default=20_000, help="env steps between checkpoints")
    parser.add_argument(
        "--eval-every", type=int, default=10_000, help="env steps between learning-curve points"
    )
    parser.add_argument("--eval-seeds", default="9000-9003", help="learning-curve seeds (list and ranges)")
    parser.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its newest checkpoint"
    )
    parser.add_argument("--tensorboard", action="store_true", help="write TensorBoard logs to OUT/tb")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (for logs)")
    parser.add_argument("--torch-threads", type=int, default=1)
    parser.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="stop training (and save) once the run's wall-clock time exceeds this",
    )
    args = parser.parse_args(argv)
    try:
        env_kwargs = json.loads(args.env_kwargs)
        hyper = json.loads(args.hyperparams)
    except json.JSONDecodeError as exc:
        parser.error(f"--env-kwargs/--hyperparams must be JSON: {exc}")
    if "mode" in env_kwargs:
        parser.error("give the mode with --mode, not in --env-kwargs")
    command = "pdqp-train " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    try:
        train(env_id=args.env, algo=args.algo, mode=args.mode, total_timesteps=args.steps, seed=args.seed,
              out=args.out, n_envs=args.n_envs, vec=args.vec, env_kwargs=env_kwargs, hyperparams=hyper,
              checkpoint_every=args.checkpoint_every, eval_every=args.eval_every,
              eval_seeds=_seeds(args.eval_seeds),
              resume=args.resume, tensorboard=args.tensorboard, progress_bar=not args.no_progress,
              torch_threads=args.torch_threads, max_minutes=args.max_minutes, command=command)  # fmt: skip
    except (FileExistsError, FileNotFoundError, ValueError, ImportError) as exc:
        print(f"pdqp-train: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

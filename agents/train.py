"""``pdqp-train``: PPO, SAC or TD3 on a residual env; vectorised, seeded, checkpointed, resumable.

    pdqp-train --algo sac --mode reference --steps 100000 --seed 0 --out runs/sac_ref
    pdqp-train --algo ppo --mode clf --n-envs 1 --vec dummy --out runs/ppo_clf
    pdqp-train --algo ppo --mode raw --env-kwargs '{"reward": "clf"}' --out runs/ppo_raw_clf_reward

``--mode`` is one of ``pdqp_gym.wrappers.law.MODES`` (that module derives each); the CLF-shaped
reward (CLF-RL) is the env kwarg ``reward="clf"`` (``pdqp_gym.wrappers.ResidualPDQP``).

writes into ``--out``:

- ``config.json``: the run's full configuration (written first, once every input is checked:
  ``pdqp_gym.agents.inputs``; a second run into the same folder refuses to start unless ``--resume``);
- ``checkpoints/model_<steps>_steps.zip`` every ``--checkpoint-every`` env steps and at the end (and
  the newest replay buffer for SAC/TD3), each loadable as a controller and each written atomically
  (a kill never leaves a torn one); on Ctrl-C a last checkpoint is written before exiting;
- ``evaluations.csv``: the learning curve, the deterministic policy's tracking RMSE on fixed
  evaluation seeds (never used by the training envs) every ``--eval-every`` env steps, with the
  wall-clock time (``pdqp_gym.agents.callbacks.EVAL_COLUMNS``); its last point is an evaluation
  of the saved ``model.zip``;
- ``training_safety.csv``: safety during training, one row per training episode (torque-limit
  joint-steps, contact and joint-range violations, CLF-row violations of the QP under the policy, how
  it ended: ``pdqp_gym.agents.callbacks.TrainingSafety``);
- ``monitor/``: SB3 Monitor files of the training episodes; ``tb/`` with ``--tensorboard``;
- ``model.zip``: the final agent (``pdqp-eval --controllers residual_<algo>:OUT/model.zip``), and
  its portable export ``model.policy.json`` + ``model.policy.npz`` (``pdqp_gym.agents.portable``:
  what ``pdqp-eval`` loads, with numpy alone); each checkpoint has its export too.

``kill <pid>`` (SIGTERM) and Ctrl-C save a last checkpoint before exiting; ``--max-minutes`` stops
training at a wall-clock limit (the model is saved as usual).

``--resume`` continues from the newest checkpoint that loads up to ``--steps`` in total (the run's
saved configuration wins over the other flags); a newer one that does not load (a copy cut short)
is skipped with a warning, and the learning curve past the checkpoint is dropped. Resuming is
exact in its bookkeeping but not bit-for-bit identical to an uninterrupted run (SB3 does not save
the random generators' states).

A bad input (a count below 1, an unknown env, env kwargs or hyperparameters the env or SB3
refuses, an ``--out`` that cannot be a folder) is one line on stderr and exit code 2, before
anything is written.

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
import warnings
from pathlib import Path
from typing import Any

from pdqp_gym.evaluation.backends import quiet_pybullet

quiet_pybullet()  # before anything imports it: its banner on stderr would hide a one-line error

from pdqp_gym._atomic import write_text  # noqa: E402
from pdqp_gym.agents import inputs  # noqa: E402
from pdqp_gym.agents.algorithms import ALGOS, algo_class, build, check_algo, hyperparameters  # noqa: E402
from pdqp_gym.agents.inputs import TrainInputError  # noqa: E402
from pdqp_gym.wrappers.law import MODES, check_mode  # noqa: E402

DEFAULT_ENV = "pdqp_gym/CartPoleTrackResidual-v0"
DEFAULT_STEPS = {"ppo": 600_000, "sac": 100_000, "td3": 100_000}
"""Default budgets [env steps]: what fits in about 10 minutes on 2 shared cores (docs/residual_agents.md)."""
VEC_CHOICES = ("subproc", "dummy", "native")
"""``--vec``: SB3's SubprocVecEnv or DummyVecEnv over single envs, or the env's native vector env
(``pdqp_gym.agents.vec_env.NativeVecEnv``: one process, the PD-QP batched over the envs)."""
CLF_ROW_MODES = ("reference", "torque", "clf")
"""Modes with a QP's CLF row under the policy (its violations are counted during training)."""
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


def _load_checkpoint(folder: Path, algo: str, venv: Any, tensorboard_log: str | None):
    """``(model, path)`` of the newest checkpoint in ``folder`` that loads (``(None, None)``: there is none).

    A newer checkpoint that does not load (cut short by a kill, damaged) gets a warning and is skipped.
    """
    from pdqp_gym.agents import metadata
    from pdqp_gym.agents.algorithms import algo_class
    from pdqp_gym.agents.callbacks import steps_of

    skipped = []
    for path in sorted(folder.glob("model_*_steps.zip"), key=steps_of, reverse=True):
        try:
            metadata.read(path)
            model = algo_class(algo).load(path, env=venv, device="cpu", tensorboard_log=tensorboard_log)
        except Exception as exc:  # noqa: BLE001 - a damaged file fails in zipfile, torch or SB3
            skipped.append(f"{path.name} is not a readable checkpoint ({inputs.one_line(exc)})")
            continue
        if skipped:
            warnings.warn(f"--resume: {'; '.join(skipped)}; resuming from {path.name}, the newest that loads",
                          stacklevel=3)  # fmt: skip
        return model, path
    if skipped:
        raise TrainInputError(f"--resume: no checkpoint in {folder} loads: {'; '.join(skipped)}")
    return None, None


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
    """Train an agent; returns the path of the final ``model.zip`` (module docstring: files).

    Raises:
        TrainInputError: a bad input (a ``ValueError``), before anything is written.
        ImportError: without the ``[rl]`` extra (the message names the pip command).
    """
    try:
        algo, mode = check_algo(algo), check_mode(mode)
    except ValueError as exc:
        raise TrainInputError(str(exc)) from None
    algo_class(algo)  # without the [rl] extra: ImportError naming the pip command
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from pdqp_gym.agents import metadata
    from pdqp_gym.agents.callbacks import (
        MetadataCheckpoint,
        TrackingEvaluation,
        TrainingSafety,
        TrainingSafetyError,
        WallClockLimit,
        save_model,
    )

    if vec not in VEC_CHOICES:
        raise TrainInputError(f"--vec must be one of {', '.join(VEC_CHOICES)}, got {vec!r}")
    for flag, value in (("--n-envs", n_envs), ("--checkpoint-every", checkpoint_every),
                        ("--eval-every", eval_every), ("--torch-threads", torch_threads)):  # fmt: skip
        inputs.count(flag, value)
    if total_timesteps is not None:
        inputs.count("--steps", total_timesteps)
    inputs.seed(seed)
    inputs.minutes(max_minutes)
    eval_seeds = inputs.seed_list(eval_seeds)
    out = inputs.out_folder(Path(out or f"runs/{env_id.split('/')[-1]}_{algo}_{mode}_s{seed}"))
    config_path = out / "config.json"
    if resume:
        config = inputs.saved_config(config_path)
        if total_timesteps is not None:
            config["total_timesteps"] = int(total_timesteps)  # resuming may extend the budget
    else:
        if config_path.exists():
            raise TrainInputError(
                f"{out} already holds a run; pass --resume to continue it or choose another --out"
            )
        env_kwargs = inputs.mapping("--env-kwargs", env_kwargs)
        params = hyperparameters(algo, inputs.mapping("--hyperparams", hyperparams))
        inputs.env_and_hyperparameters(env_id, env_kwargs, mode, algo, params, seed)
        config = {
            "env_id": env_id,
            "algo": algo,
            "mode": mode,
            "total_timesteps": int(DEFAULT_STEPS[algo] if total_timesteps is None else total_timesteps),
            "seed": int(seed),
            "n_envs": int(n_envs),
            "vec": vec,
            "env_kwargs": dict(env_kwargs),
            "hyperparameters": params,
            "checkpoint_every": int(checkpoint_every),
            "eval_every": int(eval_every),
            "eval_seeds": [int(s) for s in eval_seeds],
            "torch_threads": int(torch_threads),
            "command": command,
            "versions": metadata.versions(),
        }
        out.mkdir(parents=True, exist_ok=True)
        write_text(config_path, json.dumps(config, indent=2) + "\n")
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
    monitor_dir = out / "monitor" / f"part{part}"
    if config["vec"] == "native":  # the env's own vector env in this process, SB3's VecMonitor on top
        import gymnasium as gym
        from stable_baselines3.common.vec_env import VecMonitor

        from pdqp_gym.agents.vec_env import NativeVecEnv

        monitor_dir.mkdir(parents=True, exist_ok=True)
        native = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **env_kwargs)
        venv = VecMonitor(NativeVecEnv(native), filename=str(monitor_dir / "native"))
        venv.seed(seed)
    else:
        vec_cls = SubprocVecEnv if config["vec"] == "subproc" else DummyVecEnv
        venv = make_vec_env(EnvFactory(env_id), n_envs=n_envs, seed=seed, env_kwargs=env_kwargs,
                            vec_env_cls=vec_cls, monitor_dir=str(monitor_dir))  # fmt: skip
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
    tb = str(out / "tb") if tensorboard else None
    model, latest = _load_checkpoint(checkpoints, algo, venv, tb) if resume else (None, None)
    if model is not None:
        buffer = checkpoints / f"model_replay_buffer_{model.num_timesteps}_steps.pkl"
        if hasattr(model, "replay_buffer"):
            if buffer.is_file():
                model.load_replay_buffer(buffer)
            else:
                warnings.warn(f"--resume: no replay buffer saved with {latest.name}; it starts empty",
                              stacklevel=2)  # fmt: skip
        print(f"resuming {out} from {latest.name} ({model.num_timesteps} of {total} env steps)")
    else:
        model = build(algo, venv, seed, config["hyperparameters"], tensorboard_log=tb, verbose=verbose)
    done = int(model.num_timesteps)
    checkpoint = MetadataCheckpoint(max(config["checkpoint_every"] // n_envs, 1), checkpoints, meta)
    evaluation = TrackingEvaluation(eval_env, config["eval_seeds"], config["eval_every"],
                                    out / "evaluations.csv", wall_offset=progress["wall_s"],
                                    eval_offset=progress["eval_s"], final_timesteps=total)  # fmt: skip
    try:
        safety = TrainingSafety(out / "training_safety.csv", clf_row=config["mode"] in CLF_ROW_MODES,
                                resume_from=done if resume else None)  # fmt: skip
    except TrainingSafetyError as exc:  # a damaged record: refuse before training, lose nothing
        venv.close()
        eval_env.close()
        raise TrainInputError(str(exc)) from None
    start = time.perf_counter()
    callbacks = [checkpoint, evaluation, safety]
    if max_minutes is not None:
        callbacks.append(WallClockLimit(max_minutes * 60.0, offset=progress["wall_s"]))

    def save_progress() -> None:
        write_text(progress_path, json.dumps({"timesteps": int(model.num_timesteps),
                                              "wall_s": evaluation.wall_s,
                                              "eval_s": evaluation.eval_s}) + "\n")  # fmt: skip

    try:
        previous = _interrupt_on_sigterm()
        try:
            if done < total:
                model.learn(total_timesteps=total - done, callback=callbacks, progress_bar=progress_bar,
                            reset_num_timesteps=latest is None, tb_log_name="run")  # fmt: skip
        except KeyboardInterrupt:
            safety.flush_unfinished()
            path = checkpoint.save_now(model)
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
            except (BrokenPipeError, EOFError, ConnectionError):  # workers gone (Ctrl-C hits them too)
                pass
        save_progress()
        facts = {"timesteps": int(model.num_timesteps), "wall_s": evaluation.wall_s,
                 "train_wall_s": evaluation.wall_s - evaluation.eval_s}  # fmt: skip
        final = save_model(model, out / "model.zip", {**meta(), **facts})
        if int(model.num_timesteps) != done or latest is None:
            checkpoint.save_now(model)  # the newest checkpoint is the final model: --resume continues from it
        # The learning curve's last point: the saved file, not the model in memory (SB3 applies its
        # last update after the last callback, so a point taken during training would be older).
        row = evaluation.evaluate(algo_class(algo).load(final, device="cpu"))
        save_progress()
    finally:
        eval_env.close()
    elapsed = time.perf_counter() - start
    print(f"trained {algo} ({config['mode']}) for {model.num_timesteps} env steps in {elapsed:.0f} s "
          f"(this process); model: {final} (RMSE {row['rmse_mean']:.6g} on seeds {row['seeds']}); "
          f"learning curve: {out / 'evaluations.csv'}")  # fmt: skip
    return final


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors as one :class:`TrainInputError` line (not usage text and a SystemExit)."""

    def error(self, message: str):
        raise TrainInputError(f"{message} (pdqp-train --help lists the options)")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(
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
        help="residual added to the model-free PD-QP's u_ref (reference), to its output (torque), no QP "
        "(raw), corrections of the model-based QP's CLF row (clf, Choi et al. RSS 2020), or an additive "
        "correction on IO linearisation (io_residual, Castañeda et al. L4DC 2020); pdqp_gym.wrappers.law",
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
    parser.add_argument(
        "--vec", default="subproc", choices=VEC_CHOICES, help="SB3 vec env class, or the env's 'native' one"
    )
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
    command = "pdqp-train " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    try:
        args = parser.parse_args(argv)
        env_kwargs = inputs.json_object("--env-kwargs", args.env_kwargs)
        hyper = inputs.json_object("--hyperparams", args.hyperparams)
        train(env_id=args.env, algo=args.algo, mode=args.mode, total_timesteps=args.steps, seed=args.seed,
              out=args.out, n_envs=args.n_envs, vec=args.vec, env_kwargs=env_kwargs, hyperparams=hyper,
              checkpoint_every=args.checkpoint_every, eval_every=args.eval_every,
              eval_seeds=inputs.seeds(args.eval_seeds),
              resume=args.resume, tensorboard=args.tensorboard, progress_bar=not args.no_progress,
              torch_threads=args.torch_threads, max_minutes=args.max_minutes, command=command)  # fmt: skip
    except (TrainInputError, ImportError) as exc:
        print(f"pdqp-train: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

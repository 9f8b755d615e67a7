"""``make_controller(spec, env)``: trained agents by name or by file, as controllers for ``pdqp-eval``.

Specs (every one begins with ``residual``, the prefix the evaluation harness routes here):

- ``residual_<algo>:<path.zip>``: the agent that ``pdqp-train --algo <algo>`` saved at ``path``
  (any of its checkpoints too). Its mode, policy rate and observation come from the file.
- ``residual:<path.zip>``: the same, whatever the algorithm.
- ``<name>`` without a path: a shipped agent for the env's robot (``available()``), e.g.
  ``residual_sac``. Shipped names end in the mode when it is not ``reference``:
  ``residual_sac_torque``, ``residual_ppo_clf``, ``residual_ppo_io_residual``; ``..._raw`` is the
  plain SB3 agent on raw torques (no QP), trained on the same view for the comparison.

A path may also name a portable export (``path.policy.json``). For a ``.zip``, its portable export
beside it is used when it exists (numpy, no torch); otherwise the ``.zip`` is loaded with
Stable-Baselines3, which needs the ``[rl]`` extra and, for a file that is not the package's own,
``trust=True`` (:mod:`pdqp_gym.agents.loading`).

The shipped agents live in ``pdqp_gym/agents/data/<robot>/<name>.zip``, each with its portable
export; ``data/README.md`` gives the command and seed that produced each.
"""

from __future__ import annotations

import warnings
from importlib.resources import files
from pathlib import Path
from typing import Any

from pdqp_gym.agents.algorithms import ALGOS
from pdqp_gym.agents.loading import open_agent

PREFIX = "residual"


def _data_dir() -> Path:
    return Path(str(files("pdqp_gym.agents").joinpath("data")))


def available(robot: str | None = None) -> list[str]:
    """Names of the shipped agents (all robots, or one) that can run here.

    An agent runs on top of its robot's model-free PD-QP (its observation uses the QP's
    reference even in ``"raw"`` mode), so a robot without a registered ``mf_pdqp`` lists none.
    """
    from pdqp_gym import baselines

    root = _data_dir()
    robots = (
        [robot] if robot else sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    )
    names = set()
    for r in robots:
        folder = root / r
        if folder.is_dir() and "mf_pdqp" in baselines.available(r):
            names.update(zip_path.stem for zip_path in folder.glob("residual*.zip"))
    return sorted(names)


def register_shipped(register) -> None:
    """Register every shipped agent into the controller registry (``pdqp_gym.baselines``), no torch.

    The entry point of the group ``pdqp_gym.controllers``; ``make`` then loads an agent with
    :func:`make_controller`.
    """
    root = _data_dir()
    for folder in sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []:
        for name in available(folder.name):
            register(name, folder.name, "pdqp_gym.agents.registry:make_controller", kind="agent")


def shipped_path(name: str, robot: str) -> Path:
    path = _data_dir() / robot / f"{name}.zip"
    if not path.is_file():
        valid = available(robot)
        raise ValueError(
            f"no shipped agent {name!r} for robot {robot!r}; shipped: {', '.join(valid) or 'none'} "
            f"(or give a file: {PREFIX}_<algo>:path/to/model.zip)"
        )
    return path


def trained_on(name: str, robot: str) -> str | None:
    """The base env id the shipped agent ``name`` of ``robot`` was trained on (the env under its residual
    id, :data:`pdqp_gym.wrappers.registration.RESIDUAL_BASES`), read from its portable export; None when
    the export records no residual id the package knows."""
    import json

    from pdqp_gym.wrappers.registration import RESIDUAL_BASES

    export = _data_dir() / robot / f"{name}.policy.json"
    if not export.is_file():
        return None
    return RESIDUAL_BASES.get(json.loads(export.read_text()).get("agent", {}).get("env_id"))


def listed_on(name: str, robot: str, env_id: str) -> bool:
    """Whether evaluation lists the shipped agent ``name`` on ``env_id`` by default.

    It is listed on the env it was trained on. On another env of its robot it is listed only if both
    envs list shipped agents (``lists_shipped_agents``: the envs of one task family, e.g. the cart-pole's
    regulation and tracking, or the pinned ``Biped5Step-v0`` and ``-v1``). So an agent trained on the
    honest ``Biped5Step-v2`` is listed there only, and the ``Biped5Step-v1`` agents are not listed on it.
    """
    base = trained_on(name, robot)
    return base == env_id or (_lists_shipped(env_id) and (base is None or _lists_shipped(base)))


def _lists_shipped(env_id: str) -> bool:
    """A registered env class's ``lists_shipped_agents`` flag (shared by the envs of one task family)."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    entry = gym.spec(env_id).entry_point
    return bool((load_env_creator(entry) if isinstance(entry, str) else entry).lists_shipped_agents)


def parse_spec(spec: str) -> tuple[str, str | None, str | None]:
    """``(name, algo or None, path or None)`` of a controller spec; ``ValueError`` if malformed."""
    if not isinstance(spec, str) or not spec.startswith(PREFIX):
        raise ValueError(f"agent specs begin with {PREFIX!r} (e.g. 'residual_sac:model.zip'), got {spec!r}")
    name, _, path = spec.partition(":")
    parts = name.split("_")
    algo = parts[1] if len(parts) > 1 else None
    if algo is not None and algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r} in {spec!r}; valid: {', '.join(ALGOS)}")
    return name, algo, (path or None)


def env_name(env: Any) -> str:
    """The env's registered id, or its class name when it was not made by ``gym.make``."""
    spec = getattr(getattr(env, "unwrapped", env), "spec", None)
    return spec.id if spec is not None else type(getattr(env, "unwrapped", env)).__name__


def check_trained_for(meta: dict[str, Any], env: Any, path: Any) -> None:
    """``ValueError`` naming both sides unless ``env`` is what the agent in ``path`` was trained for.

    ``env`` is a pdqp_gym base env (the robot and its torque limits are checked) or a residual env
    (``pdqp_gym.wrappers.ResidualPDQP``: also its mode, its observation space and its action space).
    The message ends with the env id the agent was trained on and this env's id.
    """
    try:
        _check_trained_for(meta, env, path)
    except ValueError as exc:
        raise ValueError(f"{exc} [trained on {meta.get('env_id', 'an unrecorded env')}; this env is "
                         f"{env_name(env)}]") from None  # fmt: skip


def _check_trained_for(meta: dict[str, Any], env: Any, path: Any) -> None:
    cfg = meta["wrapper"]
    base = getattr(env, "env", env) if callable(getattr(env, "config", None)) else env
    base = getattr(base, "unwrapped", base)
    robot = getattr(base, "robot", None)
    if robot is None:
        raise ValueError(f"make_controller needs a pdqp_gym env, got {type(base).__name__}")
    if cfg["robot"] != robot:
        raise ValueError(f"{path} was trained on robot {cfg['robot']!r}; this env is robot {robot!r} "
                         f"({type(base).__name__})")  # fmt: skip
    if [float(v) for v in cfg["u_max"]] != base.u_max.tolist():
        raise ValueError(
            f"{path} was trained with torque limits {cfg['u_max']}, the env has {base.u_max.tolist()}"
        )
    if not callable(getattr(env, "config", None)):
        return
    mode = getattr(env, "mode", None)
    if cfg["mode"] != mode:
        raise ValueError(f"{path} was trained in residual mode {cfg['mode']!r}; this env is in mode {mode!r} "
                         f"(make the env with mode={cfg['mode']!r})")  # fmt: skip
    trained_obs = len(cfg["observation"]["names"])
    env_obs = env.observation_space.shape
    if (trained_obs,) != env_obs:
        raise ValueError(f"{path} was trained on an observation of shape ({trained_obs},); this env's "
                         f"observation space has shape {env_obs}")  # fmt: skip
    trained_act = int(cfg.get("action_dim", len(cfg["u_max"])))
    if (trained_act,) != env.action_space.shape:
        raise ValueError(f"{path} acts with ({trained_act},) values; this env's action space has shape "
                         f"{env.action_space.shape}")  # fmt: skip


def _warn_other_task(meta: dict[str, Any], env: Any, path: Any) -> None:
    """A warning naming both envs when ``env`` is not the base env the agent trained on nor of its task
    family (the envs that all list shipped agents, :func:`listed_on`): e.g. a walk agent on the one step,
    whose observation and reference agree, so that nothing else tells them apart."""
    import gymnasium as gym

    from pdqp_gym.wrappers.registration import RESIDUAL_BASES

    trained = RESIDUAL_BASES.get(meta.get("env_id"))
    here = env_name(env)
    if trained is None or here == trained or here not in gym.registry:
        return
    if not (_lists_shipped(here) and _lists_shipped(trained)):
        warnings.warn(f"{path} was trained on {trained} (through {meta['env_id']}); this env is {here}: "
                      "the agent runs off its training task", stacklevel=4)  # fmt: skip


def _layout_difference(trained: list[str], env: list[str]) -> str:
    """Where two observation layouts first differ, for an error message."""
    for i, (a, b) in enumerate(zip(trained, env)):
        if a != b:
            return f"entry {i} is {a!r} in training, {b!r} here"
    return f"{len(trained)} entries in training, {len(env)} here"


def make_controller(spec: str, env: Any, trust: bool = False):
    """The agent ``spec`` (module docstring) as a controller for ``env`` (a pdqp_gym base env, or the
    residual env it was trained in).

    The policy comes from the agent's portable export when it exists (numpy, no torch), else
    from its SB3 ``.zip``, which must be the package's own or trusted (``trust=True``; see
    :mod:`pdqp_gym.agents.loading`: loading an SB3 file can run code).

    The controller builds the controller its mode runs on (the model-free PD-QP; the model-based
    PD-QP or IO-QP for ``clf``; IO linearisation for ``io_residual``) for ``env`` with the
    parameters saved in the agent, and checks that the env is the one the agent was trained for
    (:func:`check_trained_for`: robot, torque limits, and for a residual env its mode and spaces;
    then the control rate dividing the policy rate and the observation layout), each with an error
    that names both; an env of the same robot with another reference gets a warning (the agent is
    then evaluated off its training task).
    """
    from pdqp_gym import baselines
    from pdqp_gym.agents.controller import ResidualAgentController
    from pdqp_gym.wrappers.law import ResidualLaw, substeps_for
    from pdqp_gym.wrappers.observation import observation_for
    from pdqp_gym.wrappers.residual import default_controller

    name, algo, path = parse_spec(spec)
    if callable(getattr(env, "config", None)) and hasattr(env, "env"):  # a residual env: its base env
        residual_env, env = env, env.env
    else:
        residual_env = None
    base = getattr(env, "unwrapped", env)
    robot = getattr(base, "robot", None)
    if robot is None:
        raise ValueError(f"make_controller needs a pdqp_gym env, got {type(base).__name__}")
    if path is None:
        path = shipped_path(name, robot)
    agent = open_agent(path)  # reads JSON only; the policy loads at the end
    meta = agent.meta
    if algo is not None and meta["algo"] != algo:
        raise ValueError(f"{path} holds a {meta['algo']} agent, the spec {spec!r} says {algo}")
    check_trained_for(meta, residual_env if residual_env is not None else env, path)
    cfg = meta["wrapper"]
    substeps = substeps_for(cfg["policy_rate"], base.control_dt)
    saved = cfg["controller"] or {}
    ctrl_name = saved.get("name", "mf_pdqp")
    overrides = {k: saved[k] for k in ("Kp", "Kd", "k0", "delta_weight", "eps") if k in saved}
    if ctrl_name not in baselines.available(robot):
        raise ValueError(f"{path} runs on the controller {ctrl_name!r} (mode {cfg['mode']!r}), which is not "
                         f"registered for robot {robot!r}")  # fmt: skip
    try:
        ctrl = baselines.make(ctrl_name, env, **overrides)
    except ValueError:
        try:
            ctrl = default_controller(env, ctrl_name)  # raises the explanatory error
        except ValueError as exc:
            raise ValueError(f"{path} cannot run on this env: {exc} [trained on "
                             f"{meta.get('env_id', 'an unrecorded env')}; this env is {env_name(env)}]"
                             ) from None  # fmt: skip
    observer = ctrl if ctrl_name == "mf_pdqp" else default_controller(env)
    action_dim = int(cfg.get("action_dim", len(cfg["u_max"])))
    observation = observation_for(env, observer, cfg["previews"], action_dim=action_dim)
    saved_obs = cfg["observation"]
    if observation.names != saved_obs["names"] or observation.scales.as_dict() != saved_obs["scales"]:
        if observation.names != saved_obs["names"]:
            where = _layout_difference(saved_obs["names"], observation.names)
        else:
            where = f"scales {saved_obs['scales']} in training, {observation.scales.as_dict()} here"
        trained_env = meta.get("env_id", "an unrecorded env")
        raise ValueError(f"{path} was trained on another observation layout than this env "
                         f"({type(base).__name__}) gives: {where}; retrain it for this env [trained on "
                         f"{trained_env}; this env is {env_name(env)}]")  # fmt: skip
    if repr(observation.reference) != cfg["reference"]:
        warnings.warn(f"{path} was trained on reference {cfg['reference']}, the env tracks "
                      f"{observation.reference!r}", stacklevel=3)  # fmt: skip
    else:
        _warn_other_task(meta, env, path)
    # The phase entry is t / (the training horizon) whatever the env's horizon: a shorter or
    # longer evaluation episode shows the policy the same time signal it learned on.
    observation.horizon = float(saved_obs["horizon"])
    law = ResidualLaw(ctrl, cfg["mode"], base.u_max, cfg["residual_scale"])
    policy = agent.load_policy(trust)
    info = {"algo": meta["algo"], "path": str(agent.path), "format": agent.format,
            **{k: meta.get(k) for k in ("timesteps", "seed", "command")}}  # fmt: skip
    return ResidualAgentController(policy, law, observation, substeps * base.control_dt, base.control_dt,
                                   name=name, info=info, observer=observer)  # fmt: skip

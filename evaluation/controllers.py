"""Controller specs: from a name in a sweep to a controller in the loop.

A *controller spec* is a string:

- a name of the controller registry (``pdqp_gym.baselines.available(robot, kind=None)``): the
  paper's controllers (``pd``, ``mf_pdqp``, ...) and the shipped learned agents
  (``residual_ppo``, ...), built by ``pdqp_gym.baselines.make(name, env, **overrides)`` with
  their documented defaults, the gain set's overrides replacing some of them;
- a learned agent's file, ``residual_<algo>:path/to/model.zip``: loaded by
  ``pdqp_gym.agents.make_controller(spec, env)``.

``pdqp_gym.agents`` (and torch) is imported only when an agent is built, so a sweep of the QP
controllers never imports torch.

A *Controller-like* object is what the episode loop calls (``pdqp_gym.baselines.Controller``
is one):

- required: ``ctrl(t, q, qd) -> u``, the input (m,) [N or N·m] at time t [s] and state (q, q̇),
  called once per env step (the physics rate with the default ``frame_skip=1``); it must be
  deterministic given the episode (seed your policy's sampling or act deterministically);
- optional: ``reset()`` (called before each episode), ``diagnostics`` with ``delta``,
  ``solve_us`` and ``status`` (``"no_qp"`` when no QP was solved) as in
  ``pdqp_gym.baselines.Diagnostics``, ``fallbacks`` (an int counter) and ``parameters()``
  (a JSON-able dict recorded in ``episodes.jsonl``). Missing ones read as "no QP", 0 fallbacks,
  no parameters.
"""

from __future__ import annotations

import contextlib
import importlib
from typing import Any

from pdqp_gym import baselines
from pdqp_gym.evaluation.errors import SpecError, unknown

AGENT_SPEC_HELP = "residual_<algo>:PATH.zip"


def is_agent_file(spec: str) -> bool:
    """Whether ``spec`` names a learned agent's file (``name:path``), resolved by ``pdqp_gym.agents``."""
    return ":" in spec


def agent_file(spec: str) -> str | None:
    """The file an agent spec names (``residual_ppo:PATH`` -> ``PATH``); None for a registered name."""
    return (spec.partition(":")[2] or None) if is_agent_file(spec) else None


def trusting(specs: list[str], trust: bool):
    """A context in which the agent files of ``specs`` may be unpickled (``trust``), here and in workers.

    The trust boundary is ``pdqp_gym.agents.loading``; without ``trust`` this context does nothing.
    """
    if not trust:
        return contextlib.nullcontext()
    from pdqp_gym.agents.loading import trusted

    return trusted(sorted({f for f in map(agent_file, specs) if f}))


def available(robot: str, env_id: str | None = None) -> list[str]:
    """Every registered name for ``robot``: the paper's controllers, then the shipped agents; with
    ``env_id``, only the agents evaluation lists on that env (``pdqp_gym.agents.registry.listed_on``: the
    env they were trained on, and the envs of its task family)."""
    agents = baselines.available(robot, kind="agent")
    if env_id is not None and agents:
        from pdqp_gym.agents.registry import listed_on

        agents = [a for a in agents if listed_on(a, robot, env_id)]
    return baselines.available(robot) + agents


def validate_name(spec: str) -> None:
    """Raise the one-line ``SpecError`` unless ``spec`` is a registered name or an agent file spec."""
    if not isinstance(spec, str) or not spec:
        raise SpecError(f"a controller spec must be a non-empty string, got {spec!r}")
    if not is_agent_file(spec) and spec not in baselines.available(kind=None):
        raise unknown("controller", spec, [*baselines.available(kind=None), AGENT_SPEC_HELP])


def supports(spec: str, robot: str) -> bool:
    """Whether the registry has ``spec`` for ``robot`` (agent files: decided when loaded)."""
    return is_agent_file(spec) or spec in baselines.available(robot, kind=None)


def make(spec: str, env: Any, overrides: dict[str, Any] | None = None) -> Any:
    """The controller named by ``spec`` for ``env``, with ``overrides`` replacing default parameters."""
    overrides = dict(overrides or {})
    if is_agent_file(spec):
        if overrides:
            raise SpecError(f"{spec!r}: gain sets do not apply to learned agents")
        load = getattr(importlib.import_module("pdqp_gym.agents"), "make_controller", None)
        if not callable(load):
            raise SpecError(f"{spec!r}: pdqp_gym.agents has no make_controller(spec, env), so agent files "
                            "cannot be evaluated with this installation")  # fmt: skip
        ctrl = load(spec, env)
        if not callable(ctrl):
            raise SpecError(f"{spec!r}: pdqp_gym.agents.make_controller returned a non-callable {ctrl!r}")
        return ctrl
    validate_name(spec)
    if overrides and baselines.lookup(spec, env.unwrapped.robot).kind == "agent":
        raise SpecError(f"{spec!r}: gain sets do not apply to learned agents")
    return baselines.make(spec, env, **overrides)


def parameters(ctrl: Any) -> dict[str, Any]:
    """The controller's ``parameters()`` if it has them (else its type name)."""
    method = getattr(ctrl, "parameters", None)
    out = dict(method()) if callable(method) else {}
    out.setdefault("class", f"{type(ctrl).__module__}.{type(ctrl).__qualname__}")
    return out

"""Controller specs: from a name in a sweep to a controller in the loop.

A *controller spec* is a string:

- a name of the controller registry, ``pdqp_gym.baselines.available(robot)`` (``pd``,
  ``mf_pdqp``, ...): built by ``pdqp_gym.baselines.make(name, env, **overrides)`` with its
  documented defaults, the gain set's overrides replacing some of them;
- a learned agent, any spec beginning with ``residual`` (for example
  ``residual_sac:path/to/model.zip``, or a shipped agent's bare name): resolved through the
  **agents hook** below. ``pdqp_gym.agents`` is imported only when such a spec is used, so a
  sweep of the QP controllers never imports torch.

The agents hook (implemented by ``pdqp_gym.agents``, issue 6)
-------------------------------------------------------------
``pdqp_gym.agents.make_controller(spec: str, env: gymnasium.Env) -> Controller-like``
    Build the agent named by ``spec`` for ``env`` (the unwrapped env's ``robot``, ``u_max``
    and reference tell it the task). Raise ``ValueError`` with a one-line reason for a spec it
    cannot resolve (missing file, wrong robot).
``pdqp_gym.agents.available_controllers(robot: str) -> list[str]`` (optional)
    Specs of the shipped agents for ``robot``; they join "every available controller" (the
    presets' default). It must not import torch: ``pdqp_gym.agents/__init__`` stays light.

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

from pdqp_gym.evaluation.errors import SpecError, unknown

from pdqp_gym import baselines

AGENT_PREFIX = "residual"
AGENT_SPEC_HELP = "residual_<algo>:PATH.zip"


def is_agent(spec: str) -> bool:
    """Whether ``spec`` names a learned agent (resolved by ``pdqp_gym.agents``)."""
    return spec.startswith(AGENT_PREFIX)


def _agents_module():
    try:
        return importlib.import_module("pdqp_gym.agents")
    except ImportError as exc:  # pragma: no cover - the package always ships agents/
        raise SpecError(f"learned agents need pdqp_gym.agents, which failed to import: {exc}") from None


def agent_file(spec: str) -> str | None:
    """The file an agent spec names (``residual_ppo:PATH`` -> ``PATH``); None for a shipped name or a QP."""
    return (spec.partition(":")[2] or None) if is_agent(spec) else None


def trusting(specs: list[str], trust: bool):
    """A context in which the agent files of ``specs`` may be unpickled (``trust``), here and in workers.

    The trust boundary is ``pdqp_gym.agents.loading``; without ``trust`` this context does nothing.
    """
    if not trust:
        return contextlib.nullcontext()
    from pdqp_gym.agents.loading import trusted

    return trusted(sorted({f for f in map(agent_file, specs) if f}))


def agent_controllers(robot: str) -> list[str]:
    """Shipped agents for ``robot`` via ``pdqp_gym.agents.available_controllers`` (none if not defined)."""
    listing = getattr(_agents_module(), "available_controllers", None)
    return sorted(listing(robot)) if callable(listing) else []


def available(robot: str, agents: bool = True) -> list[str]:
    """Every controller spec available for ``robot``: the registry's, then the shipped agents' (unless
    ``agents`` is False: an env whose ``lists_shipped_agents`` is False, because they were trained on
    another env)."""
    return baselines.available(robot) + (agent_controllers(robot) if agents else [])


def validate_name(spec: str) -> None:
    """Raise the one-line ``SpecError`` unless ``spec`` is a registry name or an agent spec."""
    if not isinstance(spec, str) or not spec:
        raise SpecError(f"a controller spec must be a non-empty string, got {spec!r}")
    if not is_agent(spec) and spec not in baselines.CONTROLLERS:
        raise unknown("controller", spec, [*baselines.available(), AGENT_SPEC_HELP])


def supports(spec: str, robot: str) -> bool:
    """Whether the registry implements ``spec`` for ``robot`` (agent specs: decided by the hook)."""
    return is_agent(spec) or robot in baselines.CONTROLLERS.get(spec, {})


def make(spec: str, env: Any, overrides: dict[str, Any] | None = None) -> Any:
    """The controller named by ``spec`` for ``env``, with ``overrides`` replacing default parameters."""
    overrides = dict(overrides or {})
    if is_agent(spec):
        if overrides:
            raise SpecError(f"{spec!r}: gain sets do not apply to learned agents")
        hook = getattr(_agents_module(), "make_controller", None)
        if not callable(hook):
            raise SpecError(
                f"{spec!r}: pdqp_gym.agents has no make_controller(spec, env) yet, so learned agents "
                "cannot be evaluated with this installation"
            )
        ctrl = hook(spec, env)
        if not callable(ctrl):
            raise SpecError(f"{spec!r}: pdqp_gym.agents.make_controller returned a non-callable {ctrl!r}")
        return ctrl
    validate_name(spec)
    return baselines.make(spec, env, **overrides)


def parameters(ctrl: Any) -> dict[str, Any]:
    """The controller's ``parameters()`` if it has them (else its type name)."""
    method = getattr(ctrl, "parameters", None)
    out = dict(method()) if callable(method) else {}
    out.setdefault("class", f"{type(ctrl).__module__}.{type(ctrl).__qualname__}")
    return out

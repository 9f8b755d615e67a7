"""Export a trained SB3 agent to the portable format (:mod:`pdqp_gym.agents.portable`).

``pdqp-train`` calls :func:`export` on every model it saves. For an existing ``.zip``:

    python -m pdqp_gym.agents.export --trust-agent-file runs/ppo/model.zip [more.zip ...]

writes ``model.policy.json`` and ``model.policy.npz`` beside each file. Exporting loads the
``.zip`` with Stable-Baselines3, which unpickles it: export only files you trust (hence the flag).

The export reads the deterministic forward pass off SB3's policy classes (``ActorCriticPolicy``
for PPO, ``SACPolicy`` and ``TD3Policy``) and refuses anything it cannot reproduce exactly
(another features extractor, a layer it does not know, a non-Box space). It then checks itself:
the portable policy must equal ``model.predict(obs, deterministic=True)`` on 1,000 observations
(zeros, the space's scale, wide random ones) to 1e-5 plus ten times the float32 rounding of each action
entry (:func:`float32_spread`, its largest over the observations: SB3 computes in float32, the portable
policy in float64), else nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from pdqp_gym.agents import metadata, portable

SELF_CHECK_ATOL = 1e-5
"""Tolerance of the export's self-check against SB3, on top of float32 rounding (:data:`SPREAD_FACTOR`)."""
SPREAD_FACTOR = 10.0
"""The self-check allows SB3's float32 pass this many times :func:`float32_spread` (twice the largest
ratio measured)."""


class ExportError(ValueError):
    """The SB3 model has a part the portable format does not reproduce."""


def _activation(module: Any) -> dict[str, Any] | None:
    from torch import nn

    table = {
        nn.Identity: ("identity", ()),
        nn.Tanh: ("tanh", ()),
        nn.ReLU: ("relu", ()),
        nn.LeakyReLU: ("leaky_relu", ("negative_slope",)),
        nn.ELU: ("elu", ("alpha",)),
        nn.Hardtanh: ("hardtanh", ("min_val", "max_val")),
        nn.Sigmoid: ("sigmoid", ()),
        nn.SiLU: ("silu", ()),
    }
    entry = table.get(type(module))
    if entry is None:
        return None
    name, params = entry
    return {"type": "activation", "name": name, **{k: float(getattr(module, k)) for k in params}}


def _flatten(modules: list[Any]) -> list[Any]:
    from torch import nn

    out: list[Any] = []
    for module in modules:
        out += _flatten(list(module)) if isinstance(module, nn.Sequential) else [module]
    return out


def _layers(modules: list[Any], arrays: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """The format's layers of ``nn.Sequential``/``nn.Linear``/activation modules, in order.

    Fills ``arrays`` with the weights."""
    from torch import nn

    out: list[dict[str, Any]] = []
    for module in _flatten(modules):
        if isinstance(module, nn.Linear):
            key = f"pi.{sum(layer['type'] == 'linear' for layer in out)}"
            arrays[f"{key}.weight"] = module.weight.detach().cpu().numpy().astype(np.float32)
            layer = {"type": "linear", "in": int(module.in_features), "out": int(module.out_features),
                     "weight": f"{key}.weight", "bias": None}  # fmt: skip
            if module.bias is not None:
                arrays[f"{key}.bias"] = module.bias.detach().cpu().numpy().astype(np.float32)
                layer["bias"] = f"{key}.bias"
            out.append(layer)
        else:
            act = _activation(module)
            if act is None:
                raise ExportError(f"cannot export layer {type(module).__name__}: the portable format knows "
                                  f"Linear and {', '.join(portable.ACTIVATIONS)}")  # fmt: skip
            out.append(act)
    return out


def _flat_features(extractor: Any) -> None:
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(extractor, FlattenExtractor):
        raise ExportError(
            f"cannot export features extractor {type(extractor).__name__} (only FlattenExtractor)"
        )


def policy_spec(model: Any, vec_normalize: Any = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(policy section, arrays)`` of an SB3 PPO, SAC or TD3 model (module docstring)."""
    from gymnasium import spaces
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.distributions import (
        DiagGaussianDistribution,
        SquashedDiagGaussianDistribution,
        StateDependentNoiseDistribution,
    )

    policy = model.policy
    obs_space, act_space = model.observation_space, model.action_space
    if not (isinstance(obs_space, spaces.Box) and len(obs_space.shape) == 1):
        raise ExportError(f"cannot export a policy on observation space {obs_space} (a 1-D Box only)")
    if not (isinstance(act_space, spaces.Box) and len(act_space.shape) == 1):
        raise ExportError(f"cannot export a policy on action space {act_space} (a 1-D Box only)")
    arrays: dict[str, np.ndarray] = {}
    if isinstance(model, PPO):
        _flat_features(policy.pi_features_extractor)
        if not isinstance(policy.action_dist, (DiagGaussianDistribution, StateDependentNoiseDistribution)):
            raise ExportError(f"cannot export PPO with {type(policy.action_dist).__name__}")
        layers = _layers([policy.mlp_extractor.policy_net, policy.action_net], arrays)
        squash = "tanh" if policy.squash_output else "none"  # gSDE's tanh bijector (DiagGaussian: never)
        algo = "ppo"
    elif isinstance(model, SAC):
        actor = policy.actor
        _flat_features(actor.features_extractor)
        if not isinstance(
            actor.action_dist, (SquashedDiagGaussianDistribution, StateDependentNoiseDistribution)
        ):
            raise ExportError(f"cannot export SAC with {type(actor.action_dist).__name__}")
        layers = _layers([actor.latent_pi, actor.mu], arrays)
        squash = "tanh"  # SquashedDiagGaussian.mode() = tanh(mean); gSDE: squash_output=True
        algo = "sac"
    elif isinstance(model, TD3):
        actor = policy.actor
        _flat_features(actor.features_extractor)
        layers = _layers([actor.mu], arrays)  # create_mlp(..., squash_output=True): a final Tanh
        squash = "none"
        algo = "td3"
    else:
        raise ExportError(f"cannot export {type(model).__name__}: PPO, SAC or TD3 only")
    normalization = None
    if vec_normalize is not None and getattr(vec_normalize, "norm_obs", False):
        rms = vec_normalize.obs_rms
        if isinstance(rms, dict):
            raise ExportError("cannot export VecNormalize of a Dict observation space")
        arrays["obs.mean"] = np.asarray(rms.mean, dtype=np.float64)
        arrays["obs.var"] = np.asarray(rms.var, dtype=np.float64)
        normalization = {"mean": "obs.mean", "var": "obs.var", "epsilon": float(vec_normalize.epsilon),
                         "clip": float(vec_normalize.clip_obs)}  # fmt: skip
    spec = {
        "algo": algo,
        "sb3_policy": f"{type(policy).__module__}.{type(policy).__qualname__}",
        "observation": {"shape": [int(obs_space.shape[0])], "normalization": normalization},
        "layers": layers,
        "squash": squash,
        "action": {
            "shape": [int(act_space.shape[0])],
            "low": [float(v) for v in act_space.low],
            "high": [float(v) for v in act_space.high],
            "postprocess": "unscale" if policy.squash_output else "clip",
        },
    }
    return spec, arrays


def float32_spread(policy: portable.PortablePolicy, obs: np.ndarray) -> np.ndarray:
    """How far float32 rounding moves each action: the portable forward pass (float64) against the same
    pass run in float32, per observation row and action entry.

    SB3's torch forward pass is a float32 pass that sums in another order, so it differs from the exact
    one by about as much: on trained SAC and PPO policies of this project the ratio was at most 5.4, on
    wide observations (N(0, 3) times the space's bound) where the pre-activations are large. A wrong weight,
    layer or activation moves the action by orders of magnitude more.
    """
    x = np.asarray(obs, dtype=np.float32)
    return np.abs(policy.forward(x, np.float32).astype(np.float64) - policy.forward(x))


def self_check(model: Any, policy: portable.PortablePolicy, vec_normalize: Any = None, n: int = 1000,
               seed: int = 0) -> float:  # fmt: skip
    """Largest |portable − SB3| over ``n`` observations; ``ExportError`` where it exceeds
    :data:`SELF_CHECK_ATOL` plus :data:`SPREAD_FACTOR` times the float32 rounding of that action entry
    (:func:`float32_spread`, its largest over the observations)."""
    space = model.observation_space
    rng = np.random.default_rng(seed)
    scale = np.where(np.isfinite(space.high), np.abs(space.high), 1.0)
    d = policy.obs_dim
    obs = np.concatenate([np.zeros((1, d)), rng.uniform(-1.0, 1.0, (n // 2, d)) * scale,
                          rng.normal(0.0, 3.0, (n - n // 2 - 1, d)) * scale]).astype(np.float32)  # fmt: skip
    model_in = vec_normalize.normalize_obs(obs) if policy._norm is not None else obs
    expected, _ = model.predict(model_in, deterministic=True)
    got, _ = policy.predict(obs)
    diff = np.abs(got.astype(np.float64) - expected)
    err = float(np.max(diff))
    # one float32 pass's rounding of one entry is a single draw (it can be ~0 where torch's is not): the
    # allowance uses each action entry's largest spread over the batch
    spread = float32_spread(policy, obs).max(axis=0, keepdims=True)
    allowed = np.broadcast_to(SELF_CHECK_ATOL + SPREAD_FACTOR * spread, diff.shape)
    if not np.all(diff <= allowed):
        i = np.unravel_index(np.argmax(diff - allowed), diff.shape)
        raise ExportError(f"the portable policy differs from SB3's predict by {diff[i]:.3g} "
                          f"(> {allowed[i]:.3g}: {SELF_CHECK_ATOL} plus {SPREAD_FACTOR:g}× its float32 "
                          "rounding)")  # fmt: skip
    return err


def export(model: Any, zip_path: str | Path, vec_normalize: Any = None) -> tuple[Path, Path]:
    """Write ``<stem>.policy.json`` / ``.npz`` of ``model``, saved (with its metadata) at ``zip_path``.

    The JSON's ``agent`` is the ``.zip``'s metadata and ``source`` its SHA-256, so a loader can tell
    whether the export belongs to the ``.zip`` beside it. Returns ``(json, npz)``.
    """
    import stable_baselines3
    import torch

    zip_path = Path(zip_path)
    spec, arrays = policy_spec(model, vec_normalize)
    check = portable.PortablePolicy(spec, arrays)
    err = self_check(model, check, vec_normalize)
    source = {"file": zip_path.name, "sha256": portable.sha256(zip_path),
              "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
              "self_check_max_abs_error": err}  # fmt: skip
    return portable.write(zip_path, spec, arrays, metadata.read(zip_path), source)


def export_file(zip_path: str | Path) -> tuple[Path, Path]:
    """Load a trusted SB3 ``.zip`` written by ``pdqp-train`` and export it (needs ``[rl]``)."""
    from pdqp_gym.agents.algorithms import algo_class

    meta = metadata.read(zip_path)
    model = algo_class(meta["algo"]).load(zip_path, device="cpu")
    return export(model, zip_path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pdqp_gym.agents.export", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("files", nargs="+", metavar="MODEL.zip", help=".zip files written by pdqp-train")
    parser.add_argument("--trust-agent-file", action="store_true", required=True,
                        help="required: exporting unpickles the .zip (only for files you trust)")  # fmt: skip
    args = parser.parse_args(argv)
    for name in args.files:
        try:
            json_path, npz_path = export_file(name)
        except (ExportError, ValueError, ImportError) as exc:
            print(f"export: error: {name}: {exc}", file=sys.stderr)
            return 2
        print(f"{name} -> {json_path.name}, {npz_path.name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

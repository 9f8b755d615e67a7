"""The portable agent format: a trained policy as plain arrays and JSON, run by numpy alone.

An SB3 ``.zip`` unpickles Python objects when it loads (docs/reliability.md, "Trust boundary of
agent files") and needs torch. The portable format needs neither. ``pdqp-train`` writes it next to
every model it saves (``model.zip`` → ``model.policy.json`` + ``model.policy.npz``); every shipped
agent ships in it; :func:`pdqp_gym.agents.make_controller` uses it whenever it exists.

- ``<stem>.policy.npz``: the weights, one float array per entry, read with
  ``np.load(..., allow_pickle=False)``;
- ``<stem>.policy.json``: the deterministic forward pass (``policy``), the SHA-256 of the weights
  file, the SHA-256 of the ``.zip`` it came from (``source``), and the residual-view metadata the
  ``.zip`` carries (``agent``, :mod:`pdqp_gym.agents.metadata`).

The forward pass (``policy``), for an observation ``o`` of shape ``observation.shape``:

1. ``normalization`` (``VecNormalize``, absent unless the run used it):
   ``o = clip((o − mean) / sqrt(var + epsilon), −clip, clip)`` in float64, then float32;
2. ``x = float32(o)``, as SB3's ``preprocess_obs`` does for a ``Box`` space;
3. ``layers``, in order: ``linear`` (``h = W h + b``, W of shape (out, in)) and ``activation``
   (``tanh``, ``relu``, ``leaky_relu``, ``elu``, ``hardtanh``, ``sigmoid``, ``silu``, ``identity``);
   computed in float64 on the float32 weights;
4. ``squash``: ``"tanh"`` for a tanh-squashed Gaussian (SAC, gSDE with ``squash_output``), else
   ``"none"``; the result is rounded to float32, the dtype SB3 returns;
5. ``postprocess``: ``"clip"`` to [low, high] (SB3's ``predict`` for an unsquashed Box policy: PPO)
   or ``"unscale"`` from [−1, 1] to [low, high] (a squashed policy: SAC, TD3), in float32 as SB3
   computes it.

What each SB3 algorithm exports to (``pdqp_gym.agents.export``): PPO, the Gaussian mean of
``mlp_extractor.policy_net`` then ``action_net``, clipped; SAC, ``actor.latent_pi`` then
``actor.mu``, tanh, unscaled; TD3, ``actor.mu`` (its last layer a tanh), unscaled.

Every file is validated before a weight is used (:class:`PortableFormatError` names what is wrong):
the format tag, the JSON types, the layer chain's shapes against the arrays, float dtypes,
finite values, the weights' hash.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pdqp_gym.agents.metadata import AgentFileError

FORMAT = "pdqp_gym.portable_policy/1"
JSON_SUFFIX = ".policy.json"
NPZ_SUFFIX = ".policy.npz"
MAX_JSON_BYTES = 1 << 22
"""A portable JSON larger than this (4 MiB) is refused before it is parsed."""


class PortableFormatError(AgentFileError):
    """A portable agent file that is missing, malformed, or inconsistent with its weights."""


def _float_array(x: np.ndarray) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


ACTIVATIONS: dict[str, tuple[tuple[str, ...], Callable[..., np.ndarray]]] = {
    # name: (its parameters, h -> activation(h)), each torch.nn's definition
    "identity": ((), lambda h: h),
    "tanh": ((), np.tanh),
    "relu": ((), lambda h: np.maximum(h, 0.0)),
    "leaky_relu": (("negative_slope",), lambda h, negative_slope: np.where(h >= 0.0, h, negative_slope * h)),
    "elu": (("alpha",), lambda h, alpha: np.where(h > 0.0, h, alpha * np.expm1(np.minimum(h, 0.0)))),
    "hardtanh": (("min_val", "max_val"), lambda h, min_val, max_val: np.clip(h, min_val, max_val)),
    "sigmoid": ((), lambda h: 0.5 * (1.0 + np.tanh(0.5 * h))),
    "silu": ((), lambda h: h * 0.5 * (1.0 + np.tanh(0.5 * h))),
}
"""Activations the format knows: name -> (parameter names, numpy function)."""

SQUASHES = ("none", "tanh")
POSTPROCESS = ("clip", "unscale")


def paths(stem_or_file: str | Path) -> tuple[Path, Path]:
    """``(json, npz)`` paths of the portable files of ``model.zip``, ``model.policy.json`` or ``model``."""
    p = Path(stem_or_file)
    name = p.name
    for suffix in (JSON_SUFFIX, NPZ_SUFFIX, ".zip"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    return p.with_name(name + JSON_SUFFIX), p.with_name(name + NPZ_SUFFIX)


def sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class PortablePolicy:
    """The deterministic policy of a portable file: ``predict(obs) -> (action, None)`` like SB3's.

    Args:
        spec: the JSON's ``policy`` section (module docstring), already validated.
        arrays: the weights by name.

    Attributes:
        obs_dim, action_dim: the input and output sizes.
        algo: the SB3 algorithm it was exported from.
    """

    def __init__(self, spec: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
        self.spec = dict(spec)
        self.algo = spec["algo"]
        self.obs_dim = int(spec["observation"]["shape"][0])
        self.action_dim = int(spec["action"]["shape"][0])
        norm = spec["observation"].get("normalization")
        self._norm = None
        if norm is not None:
            self._norm = (_float_array(arrays[norm["mean"]]), _float_array(arrays[norm["var"]]),
                          float(norm["epsilon"]), float(norm["clip"]))  # fmt: skip
        self._layers: list[tuple[str, Any]] = []
        for layer in spec["layers"]:
            if layer["type"] == "linear":  # x @ Wᵀ + b on a batch: Wᵀ stored contiguous
                w = _float_array(arrays[layer["weight"]])
                b = _float_array(arrays[layer["bias"]]) if layer.get("bias") else np.zeros(w.shape[0])
                self._layers.append(("linear", (np.ascontiguousarray(w.T), b)))
            else:
                fn = ACTIVATIONS[layer["name"]][1]
                params = {k: float(layer[k]) for k in ACTIVATIONS[layer["name"]][0]}
                self._layers.append(("activation", (fn, params)))
        self._tanh = spec["squash"] == "tanh"
        action = spec["action"]
        self._unscale = action["postprocess"] == "unscale"
        self.low = np.array(action["low"], dtype=np.float32)
        self.high = np.array(action["high"], dtype=np.float32)

    def __repr__(self) -> str:
        widths = [int(w.shape[1]) for kind, (w, *_) in self._layers if kind == "linear"]
        return f"PortablePolicy({self.algo}, {self.obs_dim} -> {' -> '.join(map(str, widths))})"

    def normalize(self, x: np.ndarray) -> np.ndarray:
        """``VecNormalize.normalize_obs`` of a batch (float32); ``x`` itself without normalisation."""
        if self._norm is None:
            return x
        mean, var, eps, clip = self._norm
        return np.clip((x - mean) / np.sqrt(var + eps), -clip, clip).astype(np.float32)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:  # fmt: skip
        """The action (float32) of ``observation`` (shape (obs_dim,) or a batch (B, obs_dim)).

        Only the deterministic action exists here; ``deterministic=False`` is a ``ValueError``.
        """
        if not deterministic:
            raise ValueError("a portable policy holds the deterministic policy only (deterministic=True)")
        obs = np.array(observation)
        if obs.shape == (self.obs_dim,):
            batched = False
        elif obs.ndim == 2 and obs.shape[1] == self.obs_dim:
            batched = True
        else:
            raise ValueError(
                f"observation of shape {obs.shape}; this policy takes ({self.obs_dim},) "
                f"or (batch, {self.obs_dim})"
            )
        action = self.forward(obs.reshape(-1, self.obs_dim))
        return (action if batched else action[0]), None

    def forward(self, x: np.ndarray, dtype: Any = np.float64) -> np.ndarray:
        """The actions (float32) of a batch ``x``, the layers computed in ``dtype``: float64 is the format's
        forward pass (:meth:`predict`); float32 shows how far float32 rounding moves it
        (``pdqp_gym.agents.export.float32_spread``)."""
        h = self.normalize(x).astype(np.float32).astype(dtype)  # preprocess_obs: obs.float()
        for kind, (a, b) in self._layers:
            if kind == "linear":
                h = np.asarray(h @ np.asarray(a, dtype) + np.asarray(b, dtype), dtype)
            else:
                h = np.asarray(a(h, **b), dtype)
        if self._tanh:
            h = np.tanh(h)
        action = h.astype(np.float32)
        if self._unscale:  # BasePolicy.unscale_action, float32 as in SB3
            return self.low + (0.5 * (action + 1.0) * (self.high - self.low))
        return np.clip(action, self.low, self.high)


# ---------------------------------------------------------------------------- reading
def read(path: str | Path) -> tuple[dict[str, Any], PortablePolicy]:
    """``(document, policy)`` of a portable agent (``model.policy.json``, its ``.npz`` or ``model.zip``).

    Reads JSON and ``.npy`` arrays only (``allow_pickle=False``), checks everything the module
    docstring lists, and raises :class:`PortableFormatError` with the reason otherwise.
    """
    json_path, _ = paths(path)
    doc = _read_json(json_path)
    _check_document(doc, json_path)
    weights = doc["weights"]
    npz_path = json_path.with_name(weights["file"])
    if not npz_path.is_file():
        raise PortableFormatError(f"{json_path}: its weights file {npz_path} is missing", json_path)
    data = npz_path.read_bytes()
    if hashlib.sha256(data).hexdigest() != weights["sha256"]:
        raise PortableFormatError(
            f"{npz_path} does not match the SHA-256 recorded in {json_path.name}: the two files were not "
            "written together (re-export the agent)",
            npz_path,
        )
    arrays = _read_arrays(data, npz_path)
    _check_policy(doc["policy"], arrays, json_path)
    return doc, PortablePolicy(doc["policy"], arrays)


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise PortableFormatError(f"portable agent file not found: {path}", path)
    if path.stat().st_size > MAX_JSON_BYTES:
        raise PortableFormatError(f"{path} is larger than {MAX_JSON_BYTES} bytes; not a portable agent", path)
    try:
        doc = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PortableFormatError(f"{path} is not valid JSON: {exc}", path) from None
    if not isinstance(doc, dict):
        raise PortableFormatError(
            f"{path}: a portable agent is a JSON object, got {type(doc).__name__}", path
        )
    return doc


def _read_arrays(data: bytes, path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        # ValueError is also what allow_pickle=False raises for an object array
        raise PortableFormatError(f"{path}: not a plain .npz of numeric arrays ({exc})", path) from None
    for key, array in arrays.items():
        if array.dtype not in (np.float32, np.float64):
            raise PortableFormatError(
                f"{path}: array {key!r} has dtype {array.dtype}; float32 or float64", path
            )
        if not np.all(np.isfinite(array)):
            raise PortableFormatError(f"{path}: array {key!r} holds non-finite values", path)
    return arrays


def _fail(path: Path, where: str, what: str) -> PortableFormatError:
    return PortableFormatError(f"{path}: {where} {what}", path)


def _get(obj: Any, key: str, kind: type | tuple[type, ...], path: Path, where: str) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise _fail(path, where, f"has no {key!r}")
    value = obj[key]
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    else:
        ok = isinstance(value, kind) and not (kind is int and isinstance(value, bool))
    if not ok:
        raise _fail(path, f"{where}.{key}", f"must be {getattr(kind, '__name__', kind)}, got {value!r:.80}")
    return value


def _shape(obj: Any, path: Path, where: str) -> int:
    shape = _get(obj, "shape", list, path, where)
    if len(shape) != 1 or not isinstance(shape[0], int) or isinstance(shape[0], bool) or shape[0] < 1:
        raise _fail(path, f"{where}.shape", f"must be [n] with n >= 1, got {shape!r}")
    return shape[0]


def _check_document(doc: dict[str, Any], path: Path) -> None:
    if doc.get("format") != FORMAT:
        raise PortableFormatError(f"{path}: format {doc.get('format')!r}, expected {FORMAT!r}", path)
    weights = _get(doc, "weights", dict, path, "the document")
    name = _get(weights, "file", str, path, "weights")
    if Path(name).name != name or not name.endswith(NPZ_SUFFIX):
        raise _fail(
            path, "weights.file", f"must be a file name ending in {NPZ_SUFFIX} beside it, got {name!r}"
        )
    digest = _get(weights, "sha256", str, path, "weights")
    if len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
        raise _fail(path, "weights.sha256", "must be 64 lowercase hex digits")
    _get(doc, "policy", dict, path, "the document")
    _get(doc, "agent", dict, path, "the document")
    _get(doc, "source", dict, path, "the document")


def _check_policy(spec: dict[str, Any], arrays: dict[str, np.ndarray], path: Path) -> None:
    """The policy section against the arrays: types, names, the chain of shapes."""
    _get(spec, "algo", str, path, "policy")
    obs = _get(spec, "observation", dict, path, "policy")
    n = _shape(obs, path, "policy.observation")
    used: set[str] = set()

    def array(key: Any, where: str, shape: tuple[int, ...]) -> None:
        if not isinstance(key, str) or key not in arrays:
            raise _fail(path, where, f"names array {key!r}, which is not in the weights file")
        if arrays[key].shape != shape:
            raise _fail(path, where, f"array {key!r} has shape {arrays[key].shape}, expected {shape}")
        used.add(key)

    norm = obs.get("normalization")
    if norm is not None:
        where = "policy.observation.normalization"
        array(_get(norm, "mean", str, path, where), f"{where}.mean", (n,))
        array(_get(norm, "var", str, path, where), f"{where}.var", (n,))
        if np.any(arrays[norm["var"]] < 0):
            raise _fail(path, f"{where}.var", "must be >= 0")
        for key in ("epsilon", "clip"):
            if not _get(norm, key, float, path, where) > 0:
                raise _fail(path, f"{where}.{key}", "must be > 0")
    layers = _get(spec, "layers", list, path, "policy")
    width = n
    linear = 0
    for i, layer in enumerate(layers):
        where = f"policy.layers[{i}]"
        kind = _get(layer, "type", str, path, where)
        if kind == "linear":
            out = _get(layer, "out", int, path, where)
            if _get(layer, "in", int, path, where) != width or out < 1:
                raise _fail(path, where, f"takes {layer['in']} inputs, the layer before gives {width}")
            array(layer.get("weight"), f"{where}.weight", (out, width))
            if layer.get("bias") is not None:
                array(layer["bias"], f"{where}.bias", (out,))
            width = out
            linear += 1
        elif kind == "activation":
            name = _get(layer, "name", str, path, where)
            if name not in ACTIVATIONS:
                raise _fail(path, f"{where}.name", f"{name!r} is not one of {', '.join(ACTIVATIONS)}")
            for key in ACTIVATIONS[name][0]:
                _get(layer, key, float, path, where)
        else:
            raise _fail(path, f"{where}.type", f"must be 'linear' or 'activation', got {kind!r}")
    if linear == 0:
        raise _fail(path, "policy.layers", "has no linear layer")
    if _get(spec, "squash", str, path, "policy") not in SQUASHES:
        raise _fail(path, "policy.squash", f"must be one of {SQUASHES}")
    action = _get(spec, "action", dict, path, "policy")
    m = _shape(action, path, "policy.action")
    if m != width:
        raise _fail(path, "policy.action.shape", f"is [{m}], the last layer gives {width}")
    if _get(action, "postprocess", str, path, "policy.action") not in POSTPROCESS:
        raise _fail(path, "policy.action.postprocess", f"must be one of {POSTPROCESS}")
    bounds = []
    for key in ("low", "high"):
        values = _get(action, key, list, path, "policy.action")
        if len(values) != m or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values
        ):
            raise _fail(path, f"policy.action.{key}", f"must be {m} finite numbers")
        bounds.append(np.array(values, dtype=np.float64))
    if not np.all(bounds[0] < bounds[1]):
        raise _fail(path, "policy.action", "needs low < high in every entry")
    extra = sorted(set(arrays) - used)
    if extra:
        raise _fail(path, "policy", f"does not use the weights file's arrays {extra}")


# ---------------------------------------------------------------------------- writing
def write(json_path: str | Path, policy: dict[str, Any], arrays: Mapping[str, np.ndarray],
          agent: dict[str, Any], source: dict[str, Any] | None = None) -> tuple[Path, Path]:  # fmt: skip
    """Write ``policy`` (the JSON section) and its ``arrays``; returns ``(json, npz)``.

    The ``.npz`` is byte-for-byte reproducible (fixed member order and dates), so re-exporting
    an unchanged agent changes no file. Both files are written to temporary names and renamed.
    Raises :class:`PortableFormatError` if the result does not read back (:func:`read`).
    """
    json_path, npz_path = paths(json_path)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for key in sorted(arrays):
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w") as f:
                np.lib.format.write_array(f, np.ascontiguousarray(arrays[key]), allow_pickle=False)
    data = buffer.getvalue()
    doc = {
        "format": FORMAT,
        "weights": {"file": npz_path.name, "sha256": hashlib.sha256(data).hexdigest()},
        "source": dict(source or {}),
        "policy": policy,
        "agent": agent,
    }
    text = json.dumps(doc, indent=1, sort_keys=True) + "\n"
    for target, content in ((npz_path, data), (json_path, text.encode())):
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_bytes(content)
        tmp.replace(target)
    read(json_path)
    return json_path, npz_path

"""Policy files: a run's final deterministic policies in one small .npz that numpy alone can run.

Project dependencies: none at load time (numpy only; copy this file alone into another project). `save`
reads ppo.Actor modules and imports torch lazily, inside the function.

What a checkpoint holds and a policy file drops: critics, optimizer states, start pools, generators. What it
keeps, per actor name (e.g. "0", "1", "global"):

    obs normalizer   z = clip((s - mean) / sqrt(var + 1e-8), -clip, clip)     (z = s if not enabled)
    MLP, folded      h_0 = z;  h_{i+1} = act_i(h_i @ W_i + b_i);  mean action = h_L @ W_L + b_L
    log_std          the Gaussian's state-independent log standard deviation (for a stochastic rollout)

Folding: an "identity" hidden activation makes two consecutive Linear layers one linear map,

    (h W_i + b_i) W_{i+1} + b_{i+1} = h (W_i W_{i+1}) + (b_i W_{i+1} + b_{i+1}),

so the paper's (tanh, identity) actor  mean(s) = W3 (W2 tanh(W1 z + b1) + b2) + b3  is stored as two layers,
(W1, b1) and (W3 W2, W3 b2 + b3): for the KUKA tasks (obs 19, act 7, hidden (256, 256)) that is
19*256 + 256 + 256*7 + 7 = 6,919 weights instead of 72,711. Any run of identity layers folds; tanh and relu
layers are kept. Products are taken in float64, then stored as float32.

Besides the actors: `combined` names policies that are the mean of some actors' mean actions (the ensemble
baseline's "ens" = mean of "0" and "1"). `combine` below is the one place that mean is written: the reader uses it,
and so does the harness for a live run's ensemble (experiments/runs.policies), so the two cannot drift apart and
the reader still needs numpy alone. `action_scale` (optional) multiplies every policy's output, and `meta` is a
JSON string (task, method, seed, iteration, fidelity, the reported policy, ...).

File layout (np.savez_compressed, no pickles; W_i is (in, out), the transpose of nn.Linear's, for the
row-vector form above):

    format_version ()  int64      kind ()  str      meta ()  str (JSON)      actors (A,) str    combined (C,) str
    action_scale ()|(act_dim,) float32 (only if given)
    actor/<name>/W<i> (in, out), actor/<name>/b<i> (out,)  float32
    actor/<name>/activations (L,) str: after each kept hidden layer
    actor/<name>/obs_mean, obs_var (obs_dim,) float64;  obs_clip () float64;  obs_norm () bool
    actor/<name>/log_std (act_dim,) float32
    combined/<name> (k,) str: the member actors

    combine(policies) -> obs -> the mean of their mean actions (float32)
    save(path, actors, combined=None, action_scale=None, meta=None) -> Path
    load(path) -> {name: MeanPolicy}   (actors and combined policies; obs (obs_dim,) or (N, obs_dim))
    load_meta(path) -> dict;  sizes(path) -> {actor name: stored numbers}
"""
from __future__ import annotations

import json
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1
"""Bumped whenever the layout changes; load() refuses any other version."""
KIND = "prcg-minimal policy file"
_ACTIVATIONS = {"tanh": np.tanh, "relu": lambda h: np.maximum(h, 0), "identity": lambda h: h}
_TORCH_NAMES = {"Tanh": "tanh", "ReLU": "relu", "Identity": "identity"}  # ppo.py's hidden activation modules


def fold(weights: list, biases: list, activations: list, dtype=np.float64) -> tuple[list, list, list]:
    """Merge every Linear - identity - Linear into one Linear, (h W1 + b1) W2 + b2 = h (W1 W2) + (b1 W2 + b2): the
    paper's (tanh, identity) actor becomes two layers. weights[i] (in, out), biases[i] (out,), activations[i] the
    one after layer i (one fewer than layers); returns the three lists folded, the products taken in `dtype`."""
    if not len(weights) == len(biases) == len(activations) + 1:
        raise ValueError(f"fold: need len(weights) == len(biases) == len(activations) + 1; got "
                         f"{len(weights)}, {len(biases)}, {len(activations)}")
    bad = [a for a in activations if a not in _ACTIVATIONS]
    if bad:
        raise ValueError(f"fold: activations must be in {sorted(_ACTIVATIONS)}; got {bad[0]!r}")
    ws, bs, acts = [np.asarray(w, dtype) for w in weights], [np.asarray(b, dtype) for b in biases], list(activations)
    i = 0
    while i < len(acts):
        if acts[i] == "identity":  # layer i absorbs layer i + 1; a run of identities keeps folding at i
            ws[i:i + 2], bs[i:i + 2] = [ws[i] @ ws[i + 1]], [bs[i] @ ws[i + 1] + bs[i + 1]]
            del acts[i]
        else:
            i += 1
    return ws, bs, acts


def combine(policies: list):
    """obs -> the mean of the policies' mean actions, float32: the ensemble baseline's one policy (PRCG Sec. 5.2
    leaves the combination open; averaging the Gaussian means uses both actors on every state). `policies` are
    callables obs -> mean action of one shape, e.g. numpy actors or MeanPolicies."""
    if not policies:
        raise ValueError("combine: policies must hold at least one policy; got none")
    return lambda obs: np.mean([f(obs) for f in policies], axis=0).astype(np.float32)


class MeanPolicy:
    """A deterministic policy from a file: obs (obs_dim,) or (N, obs_dim) -> mean action (act_dim,) or
    (N, act_dim), float32, as the actor's mean. A combined policy averages its members' outputs."""

    def __init__(self, name: str, obs_dim: int, act_dim: int, forward=None, members: tuple = (),
                 log_std: np.ndarray | None = None):
        self.name, self.obs_dim, self.act_dim = name, obs_dim, act_dim
        self.members = tuple(members)  # a combined policy's member MeanPolicies; () for an actor
        self.log_std = log_std  # an actor's Gaussian log-std (act_dim,); None for a combined policy
        self._forward = combine(self.members) if self.members else forward

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.obs_dim:
            raise ValueError(f"policy {self.name!r}: obs must have shape ({self.obs_dim},) or "
                             f"(N, {self.obs_dim}); got {obs.shape}")
        return self._forward(obs)

    def __repr__(self) -> str:
        kind = f"mean of {[m.name for m in self.members]}" if self.members else "actor"
        return f"MeanPolicy({self.name!r}, obs_dim={self.obs_dim}, act_dim={self.act_dim}, {kind})"


def _forward_fn(ws, bs, acts, mean, var, clip, enabled, scale):
    # float32 throughout, as the live actor: (obs - mean) * inv_std is its normalization
    mean32 = mean.astype(np.float32)
    inv_std = (1.0 / np.sqrt(var + 1e-8)).astype(np.float32)
    clip32 = np.float32(clip)
    layers = list(zip(ws, bs))
    fns = [_ACTIVATIONS[a] for a in acts]

    def f(obs: np.ndarray) -> np.ndarray:
        h = np.clip((obs - mean32) * inv_std, -clip32, clip32) if enabled else obs
        for (w, b), act in zip(layers[:-1], fns):
            h = act(h @ w + b)
        h = h @ layers[-1][0] + layers[-1][1]
        return h if scale is None else h * scale
    return f


# ---------------------------------------------------------------------------------------------------
# Save (reads torch modules; torch imported here only)
# ---------------------------------------------------------------------------------------------------
def _check_name(arg: str, name) -> None:
    if not isinstance(name, str) or not name or "/" in name:
        raise ValueError(f"{arg} names must be non-empty strings without '/'; got {name!r}")


def _actor_arrays(name: str, actor, torch) -> dict:
    lins = [m for m in actor.mu if isinstance(m, torch.nn.Linear)]
    acts = []
    for m in actor.mu:
        if not isinstance(m, torch.nn.Linear):
            if type(m).__name__ not in _TORCH_NAMES:
                raise ValueError(f"actors[{name!r}]: activation {type(m).__name__} is not one of "
                                 f"{sorted(_TORCH_NAMES)}")
            acts.append(_TORCH_NAMES[type(m).__name__])
    # nn.Linear keeps weight as (out, in); the file's row-vector form wants (in, out)
    ws, bs, acts = fold([m.weight.detach().cpu().numpy().T for m in lins],
                            [m.bias.detach().cpu().numpy() for m in lins], acts)
    k = f"actor/{name}/"
    out = {f"{k}W{i}": w.astype(np.float32) for i, w in enumerate(ws)}
    out.update({f"{k}b{i}": b.astype(np.float32) for i, b in enumerate(bs)})
    out.update({f"{k}activations": np.array(acts, dtype=str),
                f"{k}obs_mean": actor.norm.mean.detach().cpu().numpy().astype(np.float64),
                f"{k}obs_var": actor.norm.var.detach().cpu().numpy().astype(np.float64),
                f"{k}obs_clip": np.float64(actor.norm.clip), f"{k}obs_norm": np.bool_(actor.norm.enabled),
                f"{k}log_std": actor.log_std.detach().cpu().numpy().astype(np.float32)})
    return out


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON-serializable")


def save(path: str | Path, actors: dict, combined: dict | None = None, action_scale=None,
         meta: dict | None = None) -> Path:
    """Write the actors' folded mean-action networks, normalizers and log-stds into one .npz at `path`.

    actors: {name: ppo.Actor}. combined: {name: [actor names]}, policies that average those actors' mean
    actions. action_scale: None, or a float / (act_dim,) multiplier applied to every policy's output.
    meta: plain JSON-serializable values (task, method, seed, iteration, fidelity, reported policy, ...).
    Written to a temporary file first, then renamed: a crash never leaves a half-written policy file.
    """
    import torch

    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"path must end with .npz; got {str(path)!r}")
    if not isinstance(actors, dict) or not actors:
        raise ValueError(f"actors must be a non-empty dict {{name: ppo.Actor}}; got {actors!r}")
    arrays, dims = {}, {}
    with torch.no_grad():
        for name, actor in actors.items():
            _check_name("actors", name)
            arrays.update(_actor_arrays(name, actor, torch))
            dims[name] = (actor.mu[0].in_features, actor.log_std.shape[0])
    combined = dict(combined or {})
    for name, members in combined.items():
        _check_name("combined", name)
        if name in actors:
            raise ValueError(f"combined name {name!r} is also an actor name; names must be unique")
        members = list(members) if not isinstance(members, str) else [members]
        unknown = [m for m in members if m not in actors]
        if not members or unknown:
            raise ValueError(f"combined[{name!r}] must be a non-empty list of actor names from {list(actors)}; "
                             f"got {members!r}")
        if len({dims[m] for m in members}) > 1:
            raise ValueError(f"combined[{name!r}]: members have different (obs_dim, act_dim): "
                             f"{[dims[m] for m in members]}")
        arrays[f"combined/{name}"] = np.array(members, dtype=str)
    if action_scale is not None:
        scale = np.asarray(action_scale, np.float32)
        acts = {d[1] for d in dims.values()}
        if scale.ndim > 1 or not np.all(np.isfinite(scale)) or (scale.ndim == 1 and {scale.shape[0]} != acts):
            raise ValueError(f"action_scale must be None, a finite float or a finite (act_dim,) array with "
                             f"act_dim in {sorted(acts)}; got {action_scale!r}")
        arrays["action_scale"] = scale
    try:
        meta_json = json.dumps(meta or {}, default=_json_default, sort_keys=True)
    except (TypeError, ValueError) as err:
        raise ValueError(f"meta must hold JSON-serializable values only: {err}") from None
    arrays.update(format_version=np.int64(FORMAT_VERSION), kind=np.array(KIND), meta=np.array(meta_json),
                  actors=np.array(list(actors), dtype=str), combined=np.array(list(combined), dtype=str))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:  # a file object: numpy then keeps the name as given (no added ".npz")
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)
    return path


# ---------------------------------------------------------------------------------------------------
# Load (numpy only)
# ---------------------------------------------------------------------------------------------------
def _read(path: str | Path) -> dict:
    """All arrays of a policy file, after checking that it is one, of this FORMAT_VERSION."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no policy file {path}")
    not_ours = f"{path} is not a policy file ({{}})"
    # a truncated or damaged file fails inside zipfile or zlib, at the open or only at an array's read
    damaged = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error)
    try:
        data = np.load(path, allow_pickle=False)
    except damaged as err:  # not npy/npz at all (np.load refuses it as a pickle), or a broken zip
        raise ValueError(f"{path} is damaged or not a policy file: not a readable .npz "
                         f"({type(err).__name__}: {err})") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ValueError(not_ours.format("a single .npy array"))
    try:
        with data:
            arrays = {k: data[k] for k in data.files}
    except damaged as err:
        raise ValueError(f"{path} is damaged: an array cannot be read ({type(err).__name__}: {err}); export the "
                         "run again") from None
    if "format_version" not in arrays or str(arrays.get("kind", "")) != KIND:
        raise ValueError(not_ours.format("no format_version"))
    version = int(arrays["format_version"])
    if version != FORMAT_VERSION:
        raise ValueError(f"{path} has policy file format version {version}; this code reads version "
                         f"{FORMAT_VERSION}")
    return arrays


def load(path: str | Path) -> dict[str, MeanPolicy]:
    """{name: MeanPolicy} for every actor and combined policy in the file (actors first, file order)."""
    a = _read(path)
    try:
        return _policies(a)
    except (KeyError, IndexError, ValueError) as err:  # a file of our kind with arrays missing or misshapen
        raise ValueError(f"{path} is not a complete policy file ({type(err).__name__}: {err})") from None


def _policies(a: dict) -> dict[str, MeanPolicy]:
    scale = a.get("action_scale")
    out = {}
    for name in a["actors"].tolist():
        k = f"actor/{name}/"
        n = sum(1 for key in a if key.startswith(f"{k}W"))
        ws, bs = [a[f"{k}W{i}"] for i in range(n)], [a[f"{k}b{i}"] for i in range(n)]
        fwd = _forward_fn(ws, bs, a[f"{k}activations"].tolist(), a[f"{k}obs_mean"], a[f"{k}obs_var"],
                          float(a[f"{k}obs_clip"]), bool(a[f"{k}obs_norm"]), scale)
        out[name] = MeanPolicy(name, ws[0].shape[0], bs[-1].shape[0], forward=fwd, log_std=a[f"{k}log_std"])
    for name in a["combined"].tolist():
        members = tuple(out[m] for m in a[f"combined/{name}"].tolist())
        out[name] = MeanPolicy(name, members[0].obs_dim, members[0].act_dim, members=members)
    return out


def load_meta(path: str | Path) -> dict:
    """The `meta` dict given to save()."""
    return json.loads(str(_read(path)["meta"]))


def sizes(path: str | Path) -> dict[str, int]:
    """Stored numbers per actor (folded weights and biases, normalizer statistics, log-std)."""
    a = _read(path)
    return {name: int(sum(v.size for k, v in a.items() if k.startswith(f"actor/{name}/") and v.dtype.kind in "fb"))
            for name in a["actors"].tolist()}

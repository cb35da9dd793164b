"""Export a policy as a self-contained ONNX graph (``flexdis export``).

Reads ``policy.npz`` only (both backends write it; docs/deployment.md, "Policy file"),
so exporting needs numpy and the ``onnx`` package, no torch and no JAX. The graph is the
whole policy, for every feature design, so a controller in any language runs it with an
ONNX runtime alone:

* the paper's observation: ``obs [N, 5] float32`` -> normalisation (folded in as
  constants) -> the actor MLP -> ``Tanh`` (SAC, DDPG) or ``Clip(-1, 1)`` (PPO) ->
  ``action [N, 3]``;
* a policy with features (history, direction estimate, residual base): inputs ``obs``
  and the previous state ``state_pos [N, H, 3]``, ``state_force [N, H]``, ``state_psi [N]``,
  ``state_t [N]`` (float64; :data:`STATE`); outputs ``action`` and ``next_state_*``, fed back
  at the next call. The initial state is zeros with ``state_t = -1``: such a row starts an
  episode (its history filled with the first observation), so rows may restart independently.
  The layout is in the model's metadata (``flexdisassembly.state``, JSON).

The features are not re-written for ONNX: their own pure formulas
(:mod:`flexdisassembly.observation.features`) are traced with
:class:`~flexdisassembly.deployment.onnx_trace.OnnxNumpy`, an array module that records
``onnx.helper`` nodes, in float64 as the numpy runtime computes them; the actor runs in
float32.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.observation.features import make_features
from flexdisassembly.agents.policy_file import CLIP_OBS, NORM_EPS, check_policy, features_spec, read_policy
from flexdisassembly.agents.pretrained import resolve_run_dir
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import is_finished
from flexdisassembly.agents.run_folder import POLICY_FILE
from flexdisassembly.deployment.onnx_trace import Graph, OnnxNumpy
from flexdisassembly.extras import require
from flexdisassembly.io import atomic_write_bytes
from flexdisassembly.task import TaskConfig

OPSET = 17
IR_VERSION = 8  # onnxruntime >= 1.10 reads it
META_FEATURES = "flexdisassembly.features"
META_HORIZON = "flexdisassembly.horizon"
META_ALGO = "flexdisassembly.algo"
META_SOURCE = "flexdisassembly.source"
META_STATE = "flexdisassembly.state"
META_TASK = "flexdisassembly.task"


def policy_source(source: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any], str]:
    """``policy.npz``'s arrays, the run's task settings (those that differ from the defaults;
    none for a bare ``policy.npz``) and a name, for a run folder, ``pretrained:NAME`` or a
    ``policy.npz`` file."""
    text = str(source)
    path = resolve_run_dir(text)  # pretrained:NAME or a path
    if path.is_dir():
        if not (path / "run.yaml").is_file():
            raise FileNotFoundError(f"export: {str(path)!r} has no run.yaml (not a run folder?)")

        rc = RunConfig.load(path)
        if not is_finished(path):
            raise FileNotFoundError(f"export: {str(path)!r} is not finished (no result.json); rerun its train command")
        npz = path / POLICY_FILE
        if not npz.is_file():
            raise FileNotFoundError(f"export: {str(path)!r} has no {POLICY_FILE} (an SB3 run from before policy.npz was "
                                    "written; re-save it with flexdisassembly.agents.sb3_export)")
        arrays = read_policy(npz)
        spec = rc.hyperparameters.get("features")
        if "features" not in arrays and spec and spec.get("type", "paper") != "paper":
            arrays["features"] = np.asarray(json.dumps(spec))
        return arrays, rc.task.overrides(), path.name
    if path.suffix == ".npz":
        return read_policy(path), {}, path.name
    raise FileNotFoundError(f"export: {text!r} is neither a run folder, pretrained:NAME nor a policy.npz file")


#: The feature state a graph with features carries between calls: name -> shape after the
#: batch axis (``H``: the features' history length), all float64.
STATE = (("pos", ("H", 3), "last H positions [ex, ey, ez] relative to G (m), newest first"),
         ("force", ("H",), "last H sensed forces F (N), newest first"),
         ("psi", (), "heading of the features' local frame (rad)"),
         ("t", (), "steps since the episode start; < 0: a new episode (the initial state)"))


def state_layout(features: Any) -> list[dict[str, Any]]:
    """The state tensors of ``features``' graph: name, shape, dtype, initial value, meaning
    (also the model's ``flexdisassembly.state`` metadata, JSON). The shapes are the features'
    own (``features.initial`` on one zero observation): ``line_fit`` packs its fit's running
    sums and its probe's scalars into ``force``, with a history of 2 positions."""
    shapes = [tuple(np.shape(a))[1:] for a in features.initial(np.zeros((1, 5)))]
    layout = []
    for (name, dims, meaning), shape in zip(STATE, shapes):
        if name == "force" and shape != (features.history,):
            meaning = (f"the features' packed state: {type(features).__name__}'s running fit sums, then its scalars "
                       f"(newest reading, probe phase, fit)")
        layout.append({"input": f"state_{name}", "output": f"next_state_{name}", "shape": ["N"] + list(shape),
                       "dtype": "float64", "initial": -1.0 if name == "t" else 0.0, "meaning": meaning})
    return layout


def _actor(xp: Any, x: Any, arrays: dict[str, np.ndarray]) -> Any:
    """The deterministic actor of ``policy.npz`` on the traced input ``x`` (float32), normalisation folded in."""
    stack = actor_layers(arrays)
    if bool(arrays["normalize_observations"]):
        inv_std = 1.0 / np.sqrt(np.asarray(arrays["obs_var"], np.float64) + NORM_EPS)
        mean, scale = xp.asarray(arrays["obs_mean"], np.float32), xp.asarray(inv_std, np.float32)
        x = xp.clip((x - mean) * scale, -CLIP_OBS, CLIP_OBS)
    for i, layer in enumerate(stack):
        x = x @ xp.asarray(layer["w"], np.float32) + xp.asarray(layer["b"], np.float32)
        if i < len(stack) - 1:
            x = xp.tanh(x) if str(arrays["activation"]) == "tanh" else x.unary("Relu")
    return xp.tanh(x) if str(arrays["squash"]) == "tanh" else xp.clip(x, -1.0, 1.0)


def actor_layers(arrays: dict[str, np.ndarray]) -> list[dict[str, np.ndarray]]:
    """The actor's ``[{w, b}, ...]`` in order (the policy file's reader has checked them)."""
    layers: dict[int, dict[str, np.ndarray]] = {}
    for key, value in arrays.items():
        if key.startswith("actor/"):
            _, idx, part = key.split("/")
            layers.setdefault(int(idx), {})[part] = np.asarray(value, np.float32)
    if not layers:
        raise ValueError("policy.npz: no actor/<i>/w, actor/<i>/b arrays")
    return [layers[i] for i in sorted(layers)]


def _trace(graph: Any, arrays: dict[str, np.ndarray], features: Any) -> list[Any]:
    """Record the whole policy in ``graph``; returns the graph's outputs (action, then the next state)."""
    xp = OnnxNumpy(graph)
    obs = graph.input("obs", np.float32, (None, 5), "observation [ex, ey, ez, F, d] (m, N), float32")
    action_doc = "normalised action in [-1, 1]^3 (x max_step = displacement, m), world frame, float32"
    if features is None:
        return [graph.output(_actor(xp, obs, arrays), "action", action_doc)]
    layout = state_layout(features)
    state = [graph.input(s["input"], np.float64, tuple(None if d == "N" else d for d in s["shape"]),
                         f"{s['meaning']}; initial value {s['initial']:g}") for s in layout]
    o = obs.astype(np.float64)  # the numpy features compute in float64
    first = features.initial(o, xp)
    later = features.pushed(*state, o, xp)
    fresh = state[-1] < 0
    state = [xp.where(fresh[(slice(None),) + (None,) * (a.ndim - 1)], a, b) for a, b in zip(first, later)]
    local = _actor(xp, features.compute(*state, xp), arrays)
    pos, force, psi, t = state
    action = features.world(psi, local.astype(np.float64), xp, pos, t, force).astype(np.float32)
    outputs = [graph.output(action, "action", action_doc)]
    return outputs + [graph.output(sym, s["output"], s["meaning"]) for sym, s in zip(state, layout)]


def build_model(arrays: dict[str, np.ndarray], task: dict[str, Any] | None = None, name: str = "policy") -> Any:
    """The ONNX ``ModelProto`` of a ``policy.npz``'s arrays, features and all (checked with onnx.checker).

    ``task``: the run's task settings (kept in the metadata, ``flexdisassembly.task``, so
    ``flexdis evaluate`` scores the file on its run's task; the horizon sets a features clock)."""
    require("onnx")
    import onnx
    from onnx import helper

    check_policy(arrays)  # the one checked reader: dtype, shapes that chain, finite values, names
    spec = features_spec(arrays)
    task = dict(task or {})
    horizon = TaskConfig.from_kwargs(**task).horizon  # checked: a misspelt setting is one line
    features = make_features(spec, horizon)
    graph = Graph()
    outputs = _trace(graph, arrays, features)
    proto = helper.make_graph(graph.nodes, f"flexdisassembly_{name}", graph.inputs, outputs,
                              initializer=graph.initializers)
    model = helper.make_model(proto, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="flexdisassembly")
    model.ir_version = IR_VERSION
    meta = {META_FEATURES: "" if spec is None else json.dumps(spec, sort_keys=True), META_HORIZON: str(int(horizon)),
            META_ALGO: str(arrays["algo"]), META_SOURCE: name,
            META_STATE: json.dumps([] if features is None else state_layout(features)),
            META_TASK: json.dumps(task, sort_keys=True)}
    for key, value in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(model, full_check=True)
    return model


def export_onnx(source: str | Path, out: str | Path) -> dict[str, Any]:
    """Write ``source``'s policy (run folder, ``pretrained:NAME``, ``policy.npz``) to the
    ``.onnx`` file ``out`` (atomically); returns a summary."""
    out = Path(out)
    if out.suffix != ".onnx":
        raise ValueError(f"--out: {str(out)!r} must end in .onnx")
    arrays, task, name = policy_source(source)
    model = build_model(arrays, task, name)
    atomic_write_bytes(out, model.SerializeToString())
    spec = features_spec(arrays)
    return {"out": str(out), "inputs": [i.name for i in model.graph.input], "features": spec,
            "algo": str(arrays["algo"]), "bytes": out.stat().st_size}

"""Export a policy as a self-contained ONNX graph (``flexdis export``).

Reads ``policy.npz`` only (both backends write it; docs/deployment.md, "Policy file"),
so exporting needs numpy and the ``onnx`` package, no torch and no JAX. The graph is
built node by node with ``onnx.helper``:

``obs [N, D] float32`` -> ``(obs - mean) * (1 / sqrt(var + 1e-8))`` -> clip to [-10, 10]
-> ``MatMul + Add`` and ``Tanh``/``Relu`` per hidden layer -> output layer -> ``Tanh``
(SAC, DDPG) or ``Clip(-1, 1)`` (PPO) -> ``action [N, 3]``.

The observation normalisation is folded in as constants. ``D`` is 5 (the raw
observation ``[ex, ey, ez, F, d]``) for the paper's observation; for a policy with
features it is the feature vector's length, and the features' spec and the episode
horizon are stored in the model's metadata (``flexdisassembly.features``,
``flexdisassembly.horizon``), from which
:class:`~flexdisassembly.deployment.onnx_policy.OnnxPolicy` rebuilds the numpy runtime
that keeps the history and turns the action back to the world frame.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.agents.jax_backend.policy import CLIP_OBS, NORM_EPS, POLICY_FILE
from flexdisassembly.agents.pretrained import resolve_run_dir
from flexdisassembly.agents.run_config import RunConfig, is_finished
from flexdisassembly.deployment.npz_policy import features_spec, read_arrays
from flexdisassembly.extras import require
from flexdisassembly.io import atomic_write_bytes

OPSET = 17
IR_VERSION = 8  # onnxruntime >= 1.10 reads it
META_FEATURES = "flexdisassembly.features"
META_HORIZON = "flexdisassembly.horizon"
META_ALGO = "flexdisassembly.algo"
META_SOURCE = "flexdisassembly.source"


def policy_source(source: str | Path) -> tuple[dict[str, np.ndarray], int, str]:
    """``policy.npz``'s arrays, the episode horizon and a name for a run folder,
    ``pretrained:NAME`` or a ``policy.npz`` file."""
    text = str(source)
    horizon = 50
    path = resolve_run_dir(text)  # pretrained:NAME or a path
    if path.is_dir():
        if not (path / "run.yaml").is_file():
            raise FileNotFoundError(f"export: {str(path)!r} has no run.yaml (not a run folder?)")

        rc = RunConfig.load(path)
        if not is_finished(path):
            raise FileNotFoundError(f"export: {str(path)!r} is not finished (no result.json); rerun its train command")
        horizon = rc.task_config.horizon
        npz = path / POLICY_FILE
        if not npz.is_file():
            raise FileNotFoundError(f"export: {str(path)!r} has no {POLICY_FILE} (an SB3 run from before policy.npz was "
                                    "written; re-save it with flexdisassembly.agents.sb3_export)")
        arrays = read_arrays(npz)
        spec = rc.hyperparameters.get("features")
        if "features" not in arrays and spec and spec.get("type", "paper") != "paper":
            arrays["features"] = np.asarray(json.dumps(spec))
        return arrays, horizon, path.name
    if path.suffix == ".npz":
        return read_arrays(path), horizon, path.name
    raise FileNotFoundError(f"export: {text!r} is neither a run folder, pretrained:NAME nor a policy.npz file")


def build_model(arrays: dict[str, np.ndarray], horizon: int = 50, name: str = "policy") -> Any:
    """The ONNX ``ModelProto`` of a ``policy.npz``'s arrays (checked with onnx.checker)."""
    require("onnx")
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    layers: dict[int, dict[str, np.ndarray]] = {}
    for key, value in arrays.items():
        if key.startswith("actor/"):
            _, idx, part = key.split("/")
            layers.setdefault(int(idx), {})[part] = np.asarray(value, np.float32)
    if not layers:
        raise ValueError("policy.npz: no actor/<i>/w, actor/<i>/b arrays")
    stack = [layers[i] for i in sorted(layers)]
    in_dim = int(stack[0]["w"].shape[0])
    activation, squash = str(arrays["activation"]), str(arrays["squash"])
    if activation not in ("relu", "tanh"):
        raise ValueError(f"policy.npz: activation {activation!r}; allowed: relu, tanh")
    if squash not in ("tanh", "clip"):
        raise ValueError(f"policy.npz: squash {squash!r}; allowed: tanh, clip")

    inits, nodes = [], []

    def const(cname: str, value: np.ndarray) -> str:
        inits.append(numpy_helper.from_array(np.asarray(value, np.float32), cname))
        return cname

    x = "obs"
    if bool(arrays["normalize_observations"]):
        mean = np.asarray(arrays["obs_mean"], np.float64)
        inv_std = 1.0 / np.sqrt(np.asarray(arrays["obs_var"], np.float64) + NORM_EPS)
        nodes.append(helper.make_node("Sub", [x, const("obs_mean", mean)], ["centred"]))
        nodes.append(helper.make_node("Mul", ["centred", const("obs_inv_std", inv_std)], ["scaled"]))
        nodes.append(helper.make_node("Clip", ["scaled", const("clip_lo", np.float32(-CLIP_OBS)),
                                               const("clip_hi", np.float32(CLIP_OBS))], ["normalised"]))
        x = "normalised"
    act_op = "Relu" if activation == "relu" else "Tanh"
    for i, layer in enumerate(stack):
        nodes.append(helper.make_node("MatMul", [x, const(f"w{i}", layer["w"])], [f"mm{i}"]))
        nodes.append(helper.make_node("Add", [f"mm{i}", const(f"b{i}", layer["b"])], [f"z{i}"]))
        x = f"z{i}"
        if i < len(stack) - 1:
            nodes.append(helper.make_node(act_op, [x], [f"h{i}"]))
            x = f"h{i}"
    if squash == "tanh":
        nodes.append(helper.make_node("Tanh", [x], ["action"]))
    else:
        nodes.append(helper.make_node("Clip", [x, const("act_lo", np.float32(-1.0)), const("act_hi", np.float32(1.0))],
                                      ["action"]))
    spec = features_spec(arrays)
    what = "[ex, ey, ez, F, d] (m, N)" if spec is None else f"the {spec['type']} feature vector ({in_dim} values)"
    graph = helper.make_graph(
        nodes, f"flexdisassembly_{name}",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", in_dim])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["N", 3])],
        initializer=inits,
    )
    graph.input[0].doc_string = f"observation: {what}, float32"
    graph.output[0].doc_string = "normalised action in [-1, 1]^3 (x max_step = displacement, m)" + (
        "" if spec is None else ", in the features' local frame")
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="flexdisassembly")
    model.ir_version = IR_VERSION
    meta = {META_FEATURES: "" if spec is None else json.dumps(spec, sort_keys=True), META_HORIZON: str(int(horizon)),
            META_ALGO: str(arrays["algo"]), META_SOURCE: name}
    for key, value in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(model)
    return model


def export_onnx(source: str | Path, out: str | Path) -> dict[str, Any]:
    """Write ``source``'s policy (run folder, ``pretrained:NAME``, ``policy.npz``) to the
    ``.onnx`` file ``out`` (atomically); returns a summary."""
    out = Path(out)
    if out.suffix != ".onnx":
        raise ValueError(f"--out: {str(out)!r} must end in .onnx")
    arrays, horizon, name = policy_source(source)
    model = build_model(arrays, horizon, name)
    atomic_write_bytes(out, model.SerializeToString())
    spec = features_spec(arrays)
    return {"out": str(out), "input_dim": int(model.graph.input[0].type.tensor_type.shape.dim[1].dim_value),
            "features": spec, "algo": str(arrays["algo"]), "bytes": out.stat().st_size}

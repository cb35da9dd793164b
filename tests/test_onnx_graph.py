"""Self-contained ONNX graphs: the whole policy (features, state, residual base) in the file.

Parity: whole recorded episodes replayed in a fresh interpreter with numpy and
onnxruntime only (tests/onnx_replay.py) match ``load_policy`` on every step within 1e-5,
for the shipped policies and for a tiny policy of every feature design."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from policy_files import random_policy_arrays, recorded_observations, write_npz

from flexdisassembly.observation.features import FEATURES, make_features
from flexdisassembly.cli.main import main
from flexdisassembly.deployment import export_onnx, load_policy
from flexdisassembly.deployment.onnx_export import state_layout
from flexdisassembly.deployment.onnx_policy import OnnxPolicy

TOL = 1e-5
REPLAY = Path(__file__).with_name("onnx_replay.py")

#: A tiny policy of every feature design (the defaults of each, short histories where allowed).
DESIGNS = {
    "paper": None,
    "local_history": {"type": "local_history", "history": 3, "clock": True},
    "local_delta": {"type": "local_delta", "history": 4, "clock": False},
    "local_estimate": {"type": "local_estimate", "history": 6},
    "local_residual": {"type": "local_residual"},
}


def _replay(policy, obs):
    """Actions of ``policy`` along recorded episodes ``obs (E, T, 5)``, step by step."""
    policy.reset(obs.shape[0])
    return np.stack([policy(obs[:, t], None) for t in range(obs.shape[1])], axis=1)


def _onnxruntime_alone(model: Path, obs: np.ndarray, tmp_path: Path) -> np.ndarray:
    np.save(tmp_path / "obs.npy", obs)
    res = subprocess.run([sys.executable, str(REPLAY), str(model), str(tmp_path / "obs.npy"), str(tmp_path / "act.npy")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "FLEXDIS_IMPORTED False" in res.stdout
    return np.load(tmp_path / "act.npy")


def test_every_feature_design_is_named_here():
    assert set(DESIGNS) == set(FEATURES)


@pytest.mark.parametrize("design", sorted(DESIGNS))
def test_each_feature_design_runs_whole_episodes_in_onnxruntime_alone(tmp_path, design):
    spec = DESIGNS[design]
    dim = 5 if spec is None else make_features(spec).dim
    npz = write_npz(tmp_path / "policy.npz", random_policy_arrays(seed=11, in_dim=dim, hidden=(32, 32), algo="sac",
                                                                  features=spec))
    reference = load_policy(npz)
    obs = recorded_observations(reference, "UO", 12)  # whole episodes, the policy's own
    expected = _replay(reference, obs)
    out = tmp_path / "p.onnx"
    assert main(["export", str(npz), "--out", str(out)]) == 0
    got = _onnxruntime_alone(out, obs, tmp_path)
    assert got.shape == expected.shape == (12, obs.shape[1], 3)
    assert np.abs(got - expected).max() <= TOL
    assert np.abs(np.diff(expected, axis=1)).max() > 1e-3  # the actions change along the episode
    session = OnnxPolicy(out).session
    assert [i.name for i in session.get_inputs()] == ["obs"] + [s["input"] for s in OnnxPolicy(out).layout]
    assert session.get_inputs()[0].shape == ["N", 5]


@pytest.mark.parametrize("name, scenario", [("universal", "k=10:1500,phi=-90:90"), ("ppo_paper_OO", "OO")])
def test_shipped_policies_run_whole_episodes_in_onnxruntime_alone(tmp_path, name, scenario):
    reference = load_policy(f"pretrained:{name}")
    obs = recorded_observations(reference, scenario, 16)
    expected = _replay(reference, obs)
    out = tmp_path / f"{name}.onnx"
    info = export_onnx(f"pretrained:{name}", out)
    assert info["inputs"][0] == "obs"
    got = _onnxruntime_alone(out, obs, tmp_path)
    assert np.abs(got - expected).max() <= TOL


def test_state_layout_and_initial_value_are_in_the_metadata(tmp_path):
    spec = DESIGNS["local_residual"]
    features = make_features(spec)
    npz = write_npz(tmp_path / "policy.npz", random_policy_arrays(in_dim=features.dim, features=spec))
    export_onnx(npz, tmp_path / "p.onnx")
    policy = OnnxPolicy(tmp_path / "p.onnx")
    layout = {s["input"]: s for s in policy.layout}
    assert layout["state_pos"]["shape"] == ["N", features.history, 3]
    assert layout["state_force"]["shape"] == ["N", features.history]
    assert layout["state_t"]["initial"] == -1.0 and layout["state_psi"]["initial"] == 0.0
    assert json.loads(policy.session.get_modelmeta().custom_metadata_map["flexdisassembly.state"]) == state_layout(features)
    for i in policy.session.get_inputs()[1:]:
        assert i.type == "tensor(double)"


def test_a_row_whose_state_is_reset_starts_a_new_episode_while_the_others_go_on(tmp_path):
    spec = DESIGNS["local_estimate"]
    npz = write_npz(tmp_path / "policy.npz", random_policy_arrays(seed=3, in_dim=make_features(spec).dim, features=spec))
    export_onnx(npz, tmp_path / "p.onnx")
    obs = recorded_observations(load_policy(npz), "UO", 4)
    half = obs.shape[1] // 2
    policy = OnnxPolicy(tmp_path / "p.onnx")
    whole = _replay(policy, obs)
    policy.reset(4)
    for t in range(half):
        policy(obs[:, t])
    policy.state["state_t"][0] = -1.0  # row 0 starts again (its other state tensors are left as they are)
    spliced = obs[:, half:].copy()
    spliced[0] = obs[0, :obs.shape[1] - half]
    got = np.stack([policy(spliced[:, t]) for t in range(spliced.shape[1])], axis=1)
    np.testing.assert_allclose(got[1:], whole[1:, half:], rtol=0, atol=1e-6)
    np.testing.assert_allclose(got[0], whole[0, :obs.shape[1] - half], rtol=0, atol=1e-6)


def test_an_onnx_file_exported_before_the_state_was_in_the_graph_is_refused_by_name(tmp_path):
    import onnx
    from onnx import TensorProto, helper

    graph = helper.make_graph([helper.make_node("Identity", ["obs"], ["action"])], "old",
                              [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", 23])],
                              [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["N", 23])])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, tmp_path / "old.onnx")
    with pytest.raises(ValueError, match="export it again"):
        load_policy(tmp_path / "old.onnx")
    (tmp_path / "bad.onnx").write_text("not a model")
    with pytest.raises(ValueError, match=r"^policy: bad.onnx is not a readable ONNX model \("):
        load_policy(tmp_path / "bad.onnx")


def test_traced_arctan2_matches_numpy_in_every_quadrant_and_on_the_axes():
    """ONNX has no Atan2 and onnxruntime no float64 Atan: the composed one is as exact as numpy's."""
    import onnxruntime as ort
    from onnx import helper

    from flexdisassembly.deployment.onnx_trace import Graph, OnnxNumpy

    g = Graph()
    xp = OnnxNumpy(g)
    y, x = g.input("y", np.float64, (None,)), g.input("x", np.float64, (None,))
    model = helper.make_model(helper.make_graph(g.nodes, "atan2", g.inputs, [g.output(xp.arctan2(y, x), "angle")],
                                                initializer=g.initializers),
                              opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    rng = np.random.default_rng(0)
    ys = np.concatenate([rng.normal(0, 1, 2000), [0.0, 1.0, -1.0, 0.0, 0.0, 1e-12, -3.0], rng.normal(0, 1e-3, 50)])
    xs = np.concatenate([rng.normal(0, 1, 2000), [1.0, 0.0, 0.0, -1.0, 0.0, -1.0, 1e-12], rng.normal(0, 1e-3, 50)])
    got = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"]).run(
        None, {"y": ys, "x": xs})[0]
    assert got.dtype == np.float64
    assert np.abs(got - np.arctan2(ys, xs)).max() <= 1e-14

"""``line_fit`` exported: the tracer's ``linalg.solve`` and friends, and ``pretrained:robust`` as one graph.

The fit solves 181 small ridge-regularised normal equations per step; the tracer unrolls
them (Gaussian elimination, no pivoting), so the graph runs the features' own formulas.
Parity: whole episodes (probe out, arc, pull) replayed in onnxruntime alone match the numpy
policy within 1e-5 on every step, and ``flexdis evaluate`` scores both alike."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from flexdisassembly.cli.main import main
from flexdisassembly.deployment import load_policy
from flexdisassembly.deployment.onnx_export import policy_source
from flexdisassembly.deployment.onnx_policy import OnnxPolicy
from flexdisassembly.deployment.onnx_trace import Graph, OnnxNumpy
from flexdisassembly.evaluation import rollout
from flexdisassembly.observation.features import make_features
from flexdisassembly.observation.line_fit import SCALARS
from flexdisassembly.task import TaskConfig

TOL = 1e-5
REPLAY = Path(__file__).with_name("onnx_replay.py")


def _run(build, feeds: dict) -> list:
    """Trace ``build(xp, *inputs)`` over float64 inputs shaped as ``feeds``' (first axis the batch), run it."""
    from onnx import helper

    g = Graph()
    xp = OnnxNumpy(g)
    syms = [g.input(name, value.dtype, (None,) + value.shape[1:]) for name, value in feeds.items()]
    outs = build(xp, *syms)
    outs = outs if isinstance(outs, tuple) else (outs,)
    model = helper.make_model(helper.make_graph(g.nodes, "t", g.inputs, [g.output(o, f"out{i}") for i, o in
                                                                         enumerate(outs)], initializer=g.initializers),
                              opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    return ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"]).run(None, feeds)


@pytest.mark.parametrize("n, k", [(1, 1), (2, 1), (4, 1), (5, 2)])
def test_traced_solve_matches_numpy_on_random_spd_batches(n, k):
    rng = np.random.default_rng(n)
    m = rng.normal(size=(64, 7, n, n))
    a = m @ np.swapaxes(m, -1, -2) + np.diag(rng.uniform(1e-3, 1.0, n))  # SPD, conditioning up to ~1e4
    b = rng.normal(size=(64, 7, n, k))
    (got,) = _run(lambda xp, a, b: xp.linalg.solve(a, b), {"a": a, "b": b})
    expected = np.linalg.solve(a, b)
    assert got.shape == expected.shape and got.dtype == np.float64
    assert np.abs(got - expected).max() <= 1e-9 * max(1.0, np.abs(expected).max())
    np.testing.assert_allclose(np.einsum("...ij,...jk->...ik", a, got), b, rtol=0, atol=1e-9)


def test_traced_einsum_take_along_axis_mod_and_arcsin_match_numpy():
    rng = np.random.default_rng(1)
    u, m = rng.normal(size=(5, 9, 4)), rng.normal(size=(5, 9, 4, 4))
    idx = rng.integers(0, 9, size=(5, 1)).astype(np.int64)
    x = np.concatenate([rng.uniform(-1, 1, 41), [-1.0, 0.0, 1.0, 1e-12]]).reshape(5, 9)  # one batch axis of 5
    h = np.tile([-3.5, -2.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0, 5.5], (5, 1))
    got = _run(lambda xp, u, m, idx, x, h: (xp.einsum("...i,...ij,...j->...", u, m, u),
                                            xp.einsum("...ij,...i->...j", m, u),
                                            xp.take_along_axis(u[..., 0], idx, axis=-1), xp.arcsin(x), h % 2,
                                            ~(h == 1) & (h != 2)),
               {"u": u, "m": m, "idx": idx, "x": x, "h": h})
    np.testing.assert_allclose(got[0], np.einsum("...i,...ij,...j->...", u, m, u), rtol=1e-13)
    np.testing.assert_allclose(got[1], np.einsum("...ij,...i->...j", m, u), rtol=1e-13)
    np.testing.assert_array_equal(got[2], np.take_along_axis(u[..., 0], idx, axis=-1))
    assert np.abs(got[3] - np.arcsin(x)).max() <= 1e-14
    np.testing.assert_array_equal(got[4], h % 2)
    np.testing.assert_array_equal(got[5], ~(h == 1) & (h != 2))


def test_what_the_tracer_lacks_stays_an_attribute_error():
    xp = OnnxNumpy(Graph())
    for missing in (lambda: xp.linalg.inv, lambda: xp.arccos, lambda: xp.linalg.lstsq):
        with pytest.raises(AttributeError):
            missing()


@pytest.fixture(scope="module")
def robust_onnx(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust") / "robust.onnx"
    assert main(["export", "pretrained:robust", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("scenario, task", [("k=10:1500,phi=-90:90", {}), ("k=150,phi=75", {"force_noise_std": 2.0})])
def test_pretrained_robust_runs_whole_episodes_in_onnxruntime_alone(robust_onnx, tmp_path, scenario, task):
    reference = load_policy("pretrained:robust")
    ro = rollout(reference, scenario, 6, seed=3, config=TaskConfig(**task))
    obs = np.concatenate([ro.position, ro.sensed_force[..., None], ro.distance[..., None]], axis=-1)
    obs = obs.astype(np.float32)
    reference.reset(obs.shape[0])
    expected = np.stack([reference(obs[:, t], None) for t in range(obs.shape[1])], axis=1)
    np.save(tmp_path / "obs.npy", obs)
    res = subprocess.run([sys.executable, str(REPLAY), str(robust_onnx), str(tmp_path / "obs.npy"),
                          str(tmp_path / "act.npy")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "FLEXDIS_IMPORTED False" in res.stdout
    got = np.load(tmp_path / "act.npy")
    assert got.shape == expected.shape and np.abs(got - expected).max() <= TOL
    # the episodes went through every phase: out (r_probe 0), the arc, the pull
    policy = OnnxPolicy(robust_onnx)
    features = make_features(policy.spec, policy.horizon)
    policy.reset(obs.shape[0])
    phases = set()
    for t in range(obs.shape[1]):
        policy(obs[:, t])
        sc = policy.state["state_force"][:, features.n_sums:]
        r, pull = sc[:, SCALARS.index("r_probe")], sc[:, SCALARS.index("pull")]
        phases |= {"out" if r_ <= 0 else "pull" if p_ > 0 else "arc" for r_, p_ in zip(r, pull)}
    assert phases == {"out", "arc", "pull"}
    assert policy.layout[1]["shape"] == ["N", features.n_sums + len(SCALARS)]


def test_flexdis_evaluate_scores_robust_onnx_as_its_run_folder(robust_onnx, tmp_path, capsys):
    args = ["--test", "k=800,phi=45", "--test", "k=1500,phi=10", "--episodes", "4", "--json", str(tmp_path / "e.json")]
    assert main(["evaluate", "pretrained:robust", str(robust_onnx), *args]) == 0
    assert "robust.onnx (onnx)" in capsys.readouterr().out
    runs = json.loads((tmp_path / "e.json").read_text())["runs"]
    (folder,), (onnx,) = ([v for k, v in runs.items() if k.endswith(name)] for name in ("robust", "robust.onnx"))
    task = policy_source("pretrained:robust")[1]
    assert task["force_noise_std"] and OnnxPolicy(robust_onnx).task == json.loads(json.dumps(task))  # in the metadata
    for test in ("k=800,phi=45", "k=1500,phi=10"):
        a, b = folder[test], onnx[test]
        assert a["episodes"] == b["episodes"] == 4 and a["success_rate"] == b["success_rate"]
        for key in ("mean_reward", "mean_force", "max_peak_force", "force_ratio_ideal", "force_ratio_deg45"):
            assert b[key] == pytest.approx(a[key], rel=1e-4), key
    assert sum(folder[test]["success_rate"] for test in ("k=800,phi=45", "k=1500,phi=10")) > 0  # it extracts

"""flexdis export: ONNX graphs that reproduce the project's actions (<= 1e-5)."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from policy_files import fake_jax_run, random_policy_arrays, recorded_observations, write_npz

from flexdisassembly.observation.features import make_features
from flexdisassembly.agents.policy_file import NumpyPolicy, load_npz_policy
from flexdisassembly.cli.main import main
from flexdisassembly.deployment import load_policy
from flexdisassembly.deployment.onnx_policy import OnnxPolicy

TOL = 1e-5


def _replay(policy, obs):
    """Actions of ``policy`` along recorded episodes ``obs (E, T+1, 5)``, step by step."""
    policy.reset(obs.shape[0])
    return np.stack([policy(obs[:, t], None) for t in range(obs.shape[1])], axis=1)


def test_trained_jax_run_exports_and_onnxruntime_alone_reproduces_it(tmp_path):
    pytest.importorskip("jax")
    from flexdisassembly.agents import RunConfig, train

    run = tmp_path / "ppo"
    train(RunConfig(algo="ppo", scenario="S", steps=4_096, seed=0, backend="jax"), run, log_every=10_000)
    out = tmp_path / "ppo.onnx"
    assert main(["export", str(run), "--out", str(out)]) == 0
    reference = load_policy(run)  # the run's policy, as evaluation plays it (NumpyPolicy)
    obs = recorded_observations(reference, "O", 16)
    expected = _replay(reference, obs)
    np.save(tmp_path / "obs.npy", obs.reshape(-1, 5))
    np.save(tmp_path / "act.npy", expected.reshape(-1, 3))
    # a fresh interpreter with numpy and onnxruntime only: the file is self-contained
    code = textwrap.dedent(f"""
        import sys, numpy as np, onnxruntime as ort
        s = ort.InferenceSession({str(out)!r}, providers=["CPUExecutionProvider"])
        assert s.get_inputs()[0].name == "obs" and s.get_outputs()[0].name == "action"
        a = s.run(None, {{"obs": np.load({str(tmp_path / 'obs.npy')!r})}})[0]
        err = float(np.abs(a - np.load({str(tmp_path / 'act.npy')!r})).max())
        print("ERR", err, "FLEXDIS", any(m.startswith("flexdisassembly") for m in sys.modules))
        sys.exit(0 if err <= {TOL} and a.shape[1] == 3 and np.abs(a).max() <= 1 else 1)
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "FLEXDIS False" in res.stdout


@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("features", [None, {"type": "local_delta", "history": 4, "clock": False},
                                      {"type": "local_history", "history": 3, "clock": True}])
def test_graph_with_features_matches_the_numpy_policy_composed_by_hand(tmp_path, algo, features):
    dim = 5 if features is None else make_features(features).dim
    arrays = random_policy_arrays(seed=7, in_dim=dim, hidden=(32, 32), algo=algo, features=features)
    npz = write_npz(tmp_path / "policy.npz", arrays)
    out = tmp_path / "p.onnx"
    assert main(["export", str(npz), "--out", str(out)]) == 0
    onnx_policy = OnnxPolicy(out)
    assert onnx_policy.input_dim == 5 and onnx_policy.spec == features  # the raw observation: features in the graph
    obs = recorded_observations(load_npz_policy(npz), "UO", 12)

    class ByHand:  # the player's MLP alone + the feature classes, composed as training composes them
        def __init__(self):
            self.net, self.feat = NumpyPolicy(arrays), make_features(features)
            self.net.features = None  # the MLP alone: the features are composed here

        def reset(self, n):
            self.t = 0

        def __call__(self, o, info):
            if self.feat is None:
                return self.net(o)
            x = self.feat.reset(o) if self.t == 0 else self.feat.push(o)
            self.t += 1
            return self.feat.to_world(self.net(x))

    expected = _replay(ByHand(), obs)
    got = _replay(onnx_policy, obs)
    assert np.abs(got - expected).max() <= TOL
    assert np.abs(expected).max() > 0.1  # not a degenerate all-zero policy
    # the file's own policy (NumpyPolicy applying its features) = the composition by hand, up to float32 rounding
    np.testing.assert_allclose(_replay(load_npz_policy(npz), obs), expected, rtol=0, atol=1e-6)


def test_export_refuses_bad_input_by_name(tmp_path, capsys):
    npz = write_npz(tmp_path / "policy.npz", random_policy_arrays())
    assert main(["export", str(npz), "--out", str(tmp_path / "p.onnx.txt")]) == 2
    assert "--out" in capsys.readouterr().err
    run = fake_jax_run(tmp_path / "run", random_policy_arrays())
    (run / "policy.npz").unlink()
    assert main(["export", str(run), "--out", str(tmp_path / "p.onnx")]) == 2
    assert "policy.npz" in capsys.readouterr().err

"""SB3 runs are evaluated from policy.npz (numpy only): parity with SB3's predict, no pickle read."""

import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from flexdisassembly.agents import RunConfig, load_run_policy, train
from flexdisassembly.agents.sb3_backend import export_sb3_policy
from flexdisassembly.agents.policy_file import NumpyPolicy, PolicyFileError, load_npz_policy
from flexdisassembly.agents.sb3_export import load_normalizer

TINY = {
    "sac": {"n_envs": 2, "learning_starts": 100, "batch_size": 32},
    "ddpg": {"n_envs": 2, "learning_starts": 100, "batch_size": 32},
    "ppo": {"n_envs": 2, "n_steps": 128, "batch_size": 64},
}


def _sb3_reference(run_dir: Path, rc: RunConfig):
    from stable_baselines3 import DDPG, PPO, SAC

    from flexdisassembly.agents.sb3_backend import make_training_env

    vn = load_normalizer(run_dir / "vecnormalize.npz", make_training_env(rc).venv, training=False)
    model = {"sac": SAC, "ddpg": DDPG, "ppo": PPO}[rc.algo].load(run_dir / "model.zip", env=vn, device="cpu")
    return model, vn


def _observations(n: int = 256) -> np.ndarray:
    rng = np.random.default_rng(3)
    e = rng.uniform(-0.15, 0.15, (n, 3))
    f = rng.uniform(0, 150, (n, 1))
    return np.concatenate([e, f, np.linalg.norm(e, axis=1, keepdims=True)], axis=1).astype(np.float32)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for algo, hp in TINY.items():
        d = tmp_path_factory.mktemp(algo)
        rc = RunConfig(algo=algo, scenario="OO", steps=512, seed=1, hyperparameters=hp)
        train(rc, d, progress=False)
        out[algo] = (d, rc)
    return out


@pytest.mark.parametrize("algo", ["sac", "ddpg", "ppo"])
def test_numpy_policy_matches_sb3_predict(runs, algo):
    d, rc = runs[algo]
    assert not (d / "vecnormalize.pkl").exists()
    policy = load_run_policy(d)
    assert isinstance(policy, NumpyPolicy) and policy.squash == ("clip" if algo == "ppo" else "tanh")
    assert policy.sb3_rounding and policy.name == f"{algo}:{d.name}"
    model, vn = _sb3_reference(d, rc)
    obs = _observations()
    ref, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    got = policy(obs)
    assert np.abs(got - ref).max() <= 1e-5, np.abs(got - ref).max()
    assert np.abs(ref).max() > 0.05  # a non-trivial actor


def test_policy_with_features_matches_sb3_predict(tmp_path):
    from flexdisassembly.observation.features import make_features

    spec = {"type": "local_delta", "history": 4, "clock": False}
    rc = RunConfig(algo="ppo", scenario="OO", steps=256, seed=2, hyperparameters={**TINY["ppo"], "features": spec})
    train(rc, tmp_path, progress=False)
    policy = load_run_policy(tmp_path)
    model, vn = _sb3_reference(tmp_path, rc)
    feats = make_features(spec, rc.task.horizon)
    obs = [_observations(16) for _ in range(3)]
    policy.reset(16)
    for t, o in enumerate(obs):
        x = feats.reset(o) if t == 0 else feats.push(o)
        ref = feats.to_world(model.predict(vn.normalize_obs(x), deterministic=True)[0])
        assert np.abs(policy(o) - ref).max() <= 1e-5


@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_evaluation_imports_no_torch_and_reads_no_pickle(runs, tmp_path):
    """A crafted vecnormalize.pkl and model.zip in the folder are never opened."""
    d, _ = runs["sac"]
    marker = tmp_path / "pwned"

    class Exploit:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    (d / "vecnormalize.pkl").write_bytes(pickle.dumps(Exploit()))
    model_zip = (d / "model.zip").read_bytes()
    try:
        with zipfile.ZipFile(d / "model.zip", "a") as z:
            z.writestr("pytorch_variables.pth", pickle.dumps(Exploit()))
        code = (
            "import sys; from flexdisassembly.evaluation.runs import evaluate_run; "
            f"m = evaluate_run({str(d)!r}, 'OO', 4); "
            "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules, 'imported torch'; "
            "print(m['success_rate'])"
        )
        env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
        assert r.returncode == 0, r.stderr[-2000:]
        assert not marker.exists()
    finally:
        (d / "vecnormalize.pkl").unlink()
        (d / "model.zip").write_bytes(model_zip)


def test_export_rewrites_the_same_policy(runs, tmp_path):
    import shutil

    d, _ = runs["ddpg"]
    copy = tmp_path / "run"
    shutil.copytree(d, copy)
    (copy / "policy.npz").unlink()
    with pytest.raises(PolicyFileError, match="policy: .* does not exist"):
        load_run_policy(copy)
    export_sb3_policy(copy)
    obs = _observations(32)
    np.testing.assert_array_equal(load_run_policy(copy)(obs), load_run_policy(d)(obs))


@pytest.mark.parametrize("damage", ["truncate", "garbage", "drop_key", "object"])
def test_a_damaged_policy_file_is_one_clear_error(runs, tmp_path, damage):
    d, _ = runs["ppo"]
    data = (d / "policy.npz").read_bytes()
    path = tmp_path / "policy.npz"
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        path.write_bytes(b"not a zip")
    else:
        with np.load(d / "policy.npz") as f:
            arrays = {k: f[k] for k in f.files}
        if damage == "drop_key":
            del arrays["obs_mean"]
        else:
            arrays["actor/0/w"] = np.array([{"x": 1}], dtype=object)
        np.savez(path, **arrays)
    with pytest.raises(PolicyFileError, match=r"^policy\.npz: "):
        load_npz_policy(path)


@pytest.mark.parametrize("algo", ["sac", "ddpg", "ppo"])
def test_sb3_run_exports_to_onnx_matching_sb3_predict(runs, algo, tmp_path):
    """flexdis export on an SB3 run (policy.npz written at the end of training): the ONNX
    graph alone reproduces SB3's deterministic predict on raw observations."""
    ort = pytest.importorskip("onnxruntime")
    from flexdisassembly.cli.main import main

    d, rc = runs[algo]
    out = tmp_path / f"{algo}.onnx"
    assert main(["export", str(d), "--out", str(out)]) == 0
    model, vn = _sb3_reference(d, rc)
    obs = _observations()
    ref, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    got = sess.run(None, {sess.get_inputs()[0].name: obs})[0]
    assert got.shape == (len(obs), 3)
    assert np.abs(got - ref).max() <= 1e-5, np.abs(got - ref).max()

"""Training pipeline (SB3 backend): tiny budgets, fixed seeds, assertions that can fail."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from flexdisassembly.agents import RunConfig, load_run_policy, train  # noqa: E402
from flexdisassembly.agents.curve import Curve  # noqa: E402
from flexdisassembly.evaluation import evaluate_policy  # noqa: E402


@pytest.mark.parametrize("algo, steps", [("ppo", 6_144), ("ddpg", 4_000)])
def test_tiny_training_beats_random_policy(tmp_path, algo, steps, random_policy):
    rc = RunConfig(algo=algo, scenario="S", steps=steps, seed=0)
    result = train(rc, tmp_path / algo, progress=False)
    assert result["steps"] >= steps
    trained, _ = evaluate_policy(load_run_policy(tmp_path / algo), "S", 30)
    random, _ = evaluate_policy(random_policy, "S", 30)
    assert trained["mean_reward"] > random["mean_reward"] + 0.3, (trained["mean_reward"], random["mean_reward"])
    # the run folder holds what the contract says
    for name in ("run.yaml", "model.zip", "vecnormalize.npz", "policy.npz", "curve.csv", "result.json"):
        assert (tmp_path / algo / name).is_file(), name
    assert RunConfig.load(tmp_path / algo).same_run(rc)
    rows = Curve.load_rows(tmp_path / algo)
    assert rows and rows[-1]["step"] >= steps - 8 * 50 and all(0 <= r["success_rate"] <= 1 for r in rows)


def test_resume_continues_from_the_checkpoint(tmp_path):
    from stable_baselines3.common.callbacks import BaseCallback

    class Interrupt(BaseCallback):
        """Simulates a kill after the first checkpoint."""

        def _on_step(self):
            if self.model.num_timesteps >= 3_000:
                raise KeyboardInterrupt
            return True

    rc = RunConfig(algo="ppo", scenario="S", steps=6_144, seed=1)
    with pytest.raises(KeyboardInterrupt):
        train(rc, tmp_path, progress=False, checkpoint_every=2_048, callback=Interrupt())
    state = yaml.safe_load((tmp_path / "checkpoint" / "state.json").read_text())
    assert 2_048 <= state["num_timesteps"] < 3_000
    assert not (tmp_path / "result.json").exists()
    result = train(rc, tmp_path, progress=False, checkpoint_every=2_048)
    assert result["resumed_from"] == state["num_timesteps"]
    assert result["steps"] >= 6_144
    steps = [r["step"] for r in Curve.load_rows(tmp_path)]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)
    assert not (tmp_path / "checkpoint").exists()
    # finished: a third call does nothing
    assert train(rc, tmp_path, progress=False) == result


def test_run_folder_refuses_a_different_run(tmp_path):
    train(RunConfig(algo="ppo", scenario="S", steps=1_000, seed=0), tmp_path / "r", progress=False)
    (tmp_path / "r" / "result.json").unlink()
    with pytest.raises(ValueError, match="holds a different run"):
        train(RunConfig(algo="ppo", scenario="O", steps=1_000, seed=0), tmp_path / "r", progress=False)


def test_run_config_validation():
    with pytest.raises(ValueError, match="^algo: unknown algorithm 'td3'"):
        RunConfig(algo="td3")
    with pytest.raises(ValueError, match="^steps"):
        RunConfig(algo="ppo", steps=0)
    with pytest.raises(ValueError, match="^horizon"):
        RunConfig(algo="ppo", task={"horizon": -1})
    rc = RunConfig(algo="sac", hyperparameters={"learning_rate": 0.01})
    assert rc.hyperparameters["learning_rate"] == 0.01 and rc.hyperparameters["batch_size"] == 256  # Table 1
    assert rc.hyperparameters.learning_rate == 0.01 and rc.hyperparameters.batch_size == 256  # typed, the same
    with pytest.raises(ValueError, match="'n_epochs' is not a sac setting"):
        RunConfig(algo="sac", hyperparameters={"n_epochs": 3})


def test_shipped_configs_hold_table_1():
    from flexdisassembly.agents import default_hyperparameters

    sac, ddpg, ppo = (default_hyperparameters(a) for a in ("sac", "ddpg", "ppo"))
    assert (sac["learning_rate"], sac["buffer_size"], sac["batch_size"], sac["tau"], sac["gamma"]) == (0.003, 1_000_000, 256, 0.005, 0.99)
    assert (ddpg["learning_rate"], ddpg["buffer_size"], ddpg["batch_size"], ddpg["tau"], ddpg["gamma"]) == (0.001, 1_000_000, 256, 0.005, 0.99)
    assert (ppo["learning_rate"], ppo["batch_size"], ppo["gamma"], ppo["gae_lambda"]) == (0.003, 64, 0.99, 0.95)


def test_observation_normalisation_is_saved_and_applied(tmp_path):
    rc = RunConfig(algo="ppo", scenario="S", steps=2_048, seed=0)
    train(rc, tmp_path, progress=False)
    policy = load_run_policy(tmp_path)
    obs = np.array([[0.1, 0.0, 0.0, 20.0, 0.1]], dtype=np.float32)
    z = policy.normalize_obs(obs)
    assert np.all(np.abs(z) <= 10) and not np.allclose(z, obs)
    a = policy(obs, {})
    assert a.shape == (1, 3) and np.all(np.abs(a) <= 1.0 + 1e-6)
    # the policy sees what training saw: normalised with the saved statistics
    from stable_baselines3.common.vec_env import VecNormalize

    from flexdisassembly.agents.sb3_backend import make_training_env
    from flexdisassembly.agents.sb3_export import load_normalizer

    vn = load_normalizer(tmp_path / "vecnormalize.npz", make_training_env(rc).venv, training=False)
    assert isinstance(vn, VecNormalize) and vn.obs_rms.count > 2_000
    np.testing.assert_allclose(policy.normalize_obs(obs), vn.normalize_obs(obs), rtol=1e-6)


def test_killed_reproduce_loses_no_finished_seed(tmp_path):
    """SIGKILL a real `flexdis reproduce` between seeds; the rerun keeps the finished one."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "flexdisassembly.cli.main", "reproduce", "table2", "--algos", "ppo", "--seeds", "3",
           "--steps", "2048", "--episodes", "5", "--workers", "1", "--backend", "sb3", "--out", str(out)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    first = out / "runs" / "ppo-sb3" / "SS" / "seed_000" / "result.json"
    deadline = time.time() + 120
    while not first.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert first.exists(), "the first seed never finished"
    stamp = first.stat().st_mtime_ns
    content = first.read_text()
    unfinished = [d for d in (out / "runs" / "ppo-sb3").glob("*/seed_*") if not (d / "result.json").exists()]
    assert unfinished, "the kill came too late to test anything"
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert first.stat().st_mtime_ns == stamp and first.read_text() == content  # not retrained
    results = list((out / "runs" / "ppo-sb3").glob("*/seed_*/result.json"))
    assert len(results) == 6
    assert (out / "table2.md").is_file() and "PPO" in (out / "table2.md").read_text()


def test_sweep_scores_every_variant_with_one_yardstick(tmp_path):
    import json

    from flexdisassembly.experiments.executors import LocalExecutor
    from flexdisassembly.experiments.sweep import Sweep, Variant

    sweep = Sweep(out=tmp_path, variants=[Variant("a", task={"r_min": "zero"}), Variant("b", task={"r_min": "workspace"})],
                  algos=("ppo",), trains=("SS",), tests=("SS",), seeds=1, steps=1_024, episodes=5, backend="sb3")
    result = sweep.run(LocalExecutor(1))
    assert not result["failures"]
    assert [(c["variant"], c["seeds"]) for c in result["cells"]] == [("a", 1), ("b", 1)]
    for v in ("a", "b"):
        run = tmp_path / "runs" / "ppo-sb3" / f"{v}-SS" / "seed_000"
        assert RunConfig.load(run).task.r_min == ("zero" if v == "a" else "workspace")
        cached = [json.loads(p.read_text()) for p in (run / "eval").glob("*.json")]
        assert cached and all(c["task"]["r_min"] == "symmetric" for c in cached)  # the common yardstick

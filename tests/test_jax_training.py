"""JAX backend: vmapped training of several seeds in one program (tiny budgets)."""

import numpy as np
import pytest

pytest.importorskip("jax")

from flexdisassembly.agents import RunConfig, load_run_policy  # noqa: E402
from flexdisassembly.agents.curve import Curve  # noqa: E402
from flexdisassembly.agents.jax_backend import train_seeds  # noqa: E402
from flexdisassembly.agents.jax_backend.trainer import CHECKPOINT_FILE  # noqa: E402
from flexdisassembly.agents.run_folder import RESULT_FIELDS  # noqa: E402
from flexdisassembly.evaluation import evaluate_policy  # noqa: E402


@pytest.fixture(autouse=True, scope="module")
def compilation_cache(tmp_path_factory):
    """Share compiled programs between the tests' train_seeds calls (same shapes)."""
    import jax

    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path_factory.mktemp("jax_cache")))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    yield
    jax.config.update("jax_compilation_cache_dir", old)


def _group(algo, steps, seeds, tmp_path, **hp):
    rcs = [RunConfig(algo=algo, scenario="S", steps=steps, seed=s, backend="jax", hyperparameters=hp) for s in seeds]
    dirs = [tmp_path / algo / f"seed_{s}" for s in seeds]
    return rcs, dirs


@pytest.mark.parametrize("algo, steps", [("sac", 4_000), ("ddpg", 4_000), ("ppo", 8_192)])
def test_vmapped_training_beats_random_and_seeds_differ(tmp_path, algo, steps, random_policy):
    rcs, dirs = _group(algo, steps, [0, 1], tmp_path)
    results = train_seeds(rcs, dirs, log_every=1_000)
    assert [r["seed"] for r in results] == [0, 1]
    assert all(r["steps"] >= steps and r["seeds_in_program"] == 2 for r in results)
    assert all(list(r) == list(RESULT_FIELDS) and r["resumed_from"] is None for r in results)  # the one schema
    random, _ = evaluate_policy(random_policy, "S", 30)
    policies = []
    for d, rc in zip(dirs, rcs):
        for name in ("run.yaml", "policy.npz", "curve.csv", "result.json"):
            assert (d / name).is_file(), name
        assert not (d / CHECKPOINT_FILE).exists()
        assert RunConfig.load(d).same_run(rc)
        policy = load_run_policy(d)  # dispatches on run.yaml's backend
        trained, _ = evaluate_policy(policy, "S", 30)
        assert trained["mean_reward"] > random["mean_reward"] + 0.3, (trained["mean_reward"], random["mean_reward"])
        rows = Curve.load_rows(d)
        assert rows and rows[-1]["step"] >= steps - 2_048 and all(0 <= r["success_rate"] <= 1 for r in rows)
        policies.append(policy)
    # the seeds really are different trainings, not one seed copied
    w0, w1 = policies[0].layers[0]["w"], policies[1].layers[0]["w"]
    assert w0.shape == w1.shape and not np.allclose(w0, w1)
    c0, c1 = (Curve.load_rows(d) for d in dirs)
    assert [r["mean_reward"] for r in c0] != [r["mean_reward"] for r in c1]
    obs = np.random.default_rng(0).uniform(-0.3, 0.3, (64, 5)).astype(np.float32)
    obs[:, 3] = np.abs(obs[:, 3]) * 100
    assert np.abs(policies[0](obs) - policies[1](obs)).max() > 1e-3


def test_a_seed_trains_the_same_alone_or_with_others(tmp_path):
    """Seed 1 inside a 3-seed program = seed 1 trained alone: vmap does not mix seeds."""
    rcs, dirs = _group("ppo", 2_048, [0, 1, 2], tmp_path / "group")
    train_seeds(rcs, dirs)
    rcs1, dirs1 = _group("ppo", 2_048, [1], tmp_path / "alone")
    train_seeds(rcs1, dirs1)
    a, b = load_run_policy(dirs[1]), load_run_policy(dirs1[0])
    for la, lb in zip(a.layers, b.layers):
        np.testing.assert_allclose(la["w"], lb["w"], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(a.obs_mean, b.obs_mean, rtol=1e-5)


@pytest.mark.parametrize("per_call", [None, 1], ids=["one-call", "a-call-per-seed"])
def test_interrupted_group_resumes_from_its_checkpoint(tmp_path, monkeypatch, per_call):
    if per_call:  # the seeds run as separate calls of one program; the checkpoint holds them all
        from flexdisassembly.agents.jax_backend import trainer

        monkeypatch.setitem(trainer.SEEDS_PER_CALL, "ppo", per_call)
    rcs, dirs = _group("ppo", 6_144, [0, 1], tmp_path / "resumed")
    calls = []

    def interrupt_after_two_chunks(line):
        if " step " in line:
            calls.append(line)
            if len(calls) == 2:
                raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_seeds(rcs, dirs, log_every=2_048, checkpoint_every_s=0.0, progress=interrupt_after_two_chunks)
    assert all((d / CHECKPOINT_FILE).is_file() and not (d / "result.json").exists() for d in dirs)
    results = train_seeds(rcs, dirs, log_every=2_048)
    assert all(r["resumed_from"] == 4_096 for r in results)  # one result.json schema for both backends
    # identical to an uninterrupted run: the checkpoint holds the whole state, RNG keys included
    rcs2, dirs2 = _group("ppo", 6_144, [0, 1], tmp_path / "straight")
    train_seeds(rcs2, dirs2, log_every=2_048)
    for d, d2 in zip(dirs, dirs2):
        np.testing.assert_array_equal(load_run_policy(d).layers[0]["w"], load_run_policy(d2).layers[0]["w"])
        assert Curve.load_rows(d) == Curve.load_rows(d2)
    # finished runs are returned, not retrained
    again = train_seeds(rcs, dirs)
    assert [r["wall_s"] for r in again] == [r["wall_s"] for r in results]


def test_group_must_share_everything_but_the_seed(tmp_path):
    a = RunConfig(algo="ppo", scenario="S", steps=2_048, seed=0, backend="jax")
    b = RunConfig(algo="ppo", scenario="OO", steps=2_048, seed=1, backend="jax")
    with pytest.raises(ValueError, match="identical except"):
        train_seeds([a, b], [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(ValueError, match="backend"):
        train_seeds([RunConfig(algo="ppo", steps=2_048)], [tmp_path / "c"])
    with pytest.raises(ValueError, match="not read by the JAX backend"):
        train_seeds([RunConfig(algo="ppo", steps=2_048, backend="jax", hyperparameters={"use_sde": True})], [tmp_path / "d"])

"""Compile once: training scenarios and reward variants are data of one compiled program.

Counts the trainer's own compilations (``program_stats``) over groups that differ in
scenario and reward variant, and checks that a reused program trains exactly what a
program compiled for that group alone trains (tiny PPO: seconds).
"""

import numpy as np
import pytest

pytest.importorskip("jax")

from flexdisassembly.agents import RunConfig  # noqa: E402
from flexdisassembly.agents.jax_backend import trainer  # noqa: E402
from flexdisassembly.agents.jax_backend.trainer import clear_programs, compiler_options, program_stats  # noqa: E402
from flexdisassembly.envs.jax_env import JaxExtractionEnv  # noqa: E402
from flexdisassembly.task import TaskConfig  # noqa: E402

TINY = {"n_envs": 2, "n_steps": 16, "batch_size": 16, "n_epochs": 1, "net_arch": [8]}


@pytest.fixture(autouse=True)
def fresh_programs(tmp_path_factory):
    """No program of another test, and a persistent cache of this module's own."""
    import jax

    old = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path_factory.mktemp("jax_cache")))
    clear_programs()
    yield
    clear_programs()
    jax.config.update("jax_compilation_cache_dir", old)


def _train(tmp_path, name, scenario, reward="adaptive", seeds=(0, 1)):
    rcs = [RunConfig(algo="ppo", scenario=scenario, steps=64, seed=s, backend="jax", hyperparameters=TINY,
                     task={"reward": reward}) for s in seeds]
    dirs = [tmp_path / name / f"seed_{s}" for s in seeds]
    trainer.train_seeds(rcs, dirs, log_every=32)
    return [dict(np.load(d / "policy.npz")) for d in dirs]


def _same(a, b):
    return all(np.array_equal(a[k], b[k]) for k in a if a[k].dtype.kind == "f")


def test_scenarios_and_reward_variants_share_one_program(tmp_path):
    ss = _train(tmp_path, "ss", "SS")
    k50_fixed = _train(tmp_path, "k50f", "k=50,phi=0", "fixed")
    spread_fixed = _train(tmp_path, "spread", "k=10:200,phi=0", "fixed")
    oo = _train(tmp_path, "oo", "OO")
    oo_fixed = _train(tmp_path, "oof", "OO", "fixed")
    # fixed and ranged phi, fixed and ranged k, both reward variants: one program
    assert program_stats() == {"compiled": {"ppo": 1}, "reused": {"ppo": 4}}
    # the arguments took effect: every group trained something else
    groups = [ss, k50_fixed, spread_fixed, oo, oo_fixed]
    for i, a in enumerate(groups):
        for b in groups[i + 1:]:
            assert not _same(a[0], b[0])
    # a reused program trains bit for bit what a program compiled for the group alone trains
    clear_programs()
    alone = _train(tmp_path, "ss_alone", "SS")
    assert program_stats()["compiled"] == {"ppo": 1}
    assert all(_same(a, b) for a, b in zip(alone, ss))


def test_another_seed_count_is_another_program(tmp_path):
    _train(tmp_path, "two", "SS", seeds=(0, 1))
    _train(tmp_path, "one", "OO", seeds=(0,))
    assert program_stats() == {"compiled": {"ppo": 2}, "reused": {}}


def test_cpu_programs_are_compiled_with_cheap_llvm_options():
    import jax

    if jax.default_backend() != "cpu":
        pytest.skip("the options are for XLA:CPU")
    assert compiler_options("init") == {"xla_backend_optimization_level": 0}
    assert compiler_options("chunk") == {"xla_backend_optimization_level": 1}
    with pytest.raises(KeyError):
        compiler_options("evaluate")


def test_env_params_are_the_env_s_own_scenario_and_reward():
    import jax

    fixed = JaxExtractionEnv("k=10:200,phi=0", TaskConfig(reward="fixed", k_ref=80.0))
    adaptive = JaxExtractionEnv("OO")
    key = jax.random.PRNGKey(3)
    # the same env reset with another env's params is that env's reset (scenario and reward)
    _, theirs = adaptive.reset(key)
    _, mine = fixed.reset(key, adaptive.params)
    assert float(mine.k) == float(theirs.k) and float(mine.phi_deg) == float(theirs.phi_deg)
    assert all(float(a) == float(b) for a, b in zip(mine.coeffs, theirs.coeffs))
    _, own = fixed.reset(key)
    assert 10 <= float(own.k) <= 200 and float(own.phi_deg) == 0.0
    assert float(own.coeffs.r_max) == pytest.approx(80.0**2 / 9, rel=1e-6)  # fixed: at k_ref


def test_seed_groups_are_equal_sized_calls():
    assert trainer.seed_groups(2, 10) == (2, [[0, 1]])
    assert trainer.seed_groups(50, 10) == (10, [list(range(i, i + 10)) for i in range(0, 50, 10)])
    assert trainer.seed_groups(13, 10) == (7, [[0, 1, 2, 3, 4, 5, 6], [7, 8, 9, 10, 11, 12, 12]])
    with pytest.raises(ValueError, match="per_call"):
        trainer.seed_groups(3, 0)


def test_seeds_trained_in_groups_train_what_one_call_trains(tmp_path, monkeypatch):
    together = _train(tmp_path, "together", "OO", seeds=(0, 1, 2))
    monkeypatch.setitem(trainer.SEEDS_PER_CALL, "ppo", 2)  # two calls of 2 seeds, the last one padded
    clear_programs()
    grouped = _train(tmp_path, "grouped", "OO", seeds=(0, 1, 2))
    assert program_stats()["compiled"] == {"ppo": 1}
    assert all(_same(a, b) for a, b in zip(together, grouped))
    assert not _same(grouped[1], grouped[2])
    import json

    result = json.loads((tmp_path / "grouped" / "seed_2" / "result.json").read_text())
    assert result["seeds_in_program"] == 2

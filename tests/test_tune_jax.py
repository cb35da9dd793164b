"""JAX backend losses in TensorBoard and `flexdis tune --backend jax` (tiny budgets, fixed seeds)."""

import math

import pytest

pytest.importorskip("jax")
pytest.importorskip("tensorboardX")
event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")

from flexdisassembly.agents import RunConfig  # noqa: E402
from flexdisassembly.agents.jax_backend import train_seeds  # noqa: E402

SB3_TAGS = {
    "ppo": {"train/policy_loss", "train/value_loss", "train/entropy_loss", "train/approx_kl", "train/clip_fraction",
            "train/learning_rate"},
    "sac": {"train/actor_loss", "train/critic_loss", "train/ent_coef"},
    "ddpg": {"train/actor_loss", "train/critic_loss"},
}


def _scalars(run_dir):
    acc = event_accumulator.EventAccumulator(str(run_dir / "tb" / "run_1"))
    acc.Reload()
    return {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}


@pytest.mark.parametrize("algo, steps, hp", [
    ("ppo", 2_048, {"n_steps": 64, "learning_rate_schedule": "constant"}),
    ("sac", 400, {"learning_starts": 100, "net_arch": [16, 16]}),
    ("ddpg", 400, {"learning_starts": 100, "net_arch": [16, 16]}),
])
def test_jax_runs_log_their_losses_under_sb3_names(tmp_path, algo, steps, hp):
    rc = RunConfig(algo=algo, scenario="S", steps=steps, seed=0, backend="jax", hyperparameters=hp)
    train_seeds([rc], [tmp_path / algo], log_every=200 if algo != "ppo" else 1_024)
    scalars = _scalars(tmp_path / algo)
    assert SB3_TAGS[algo] <= set(scalars), sorted(scalars)
    for tag in SB3_TAGS[algo]:
        assert all(math.isfinite(v) for _, v in scalars[tag]), (tag, scalars[tag])
    if algo == "ppo":  # the constant rate, as logged; a clip fraction is a fraction; the value loss is an MSE
        assert all(v == pytest.approx(3e-3) for _, v in scalars["train/learning_rate"])
        assert all(0.0 <= v <= 1.0 for _, v in scalars["train/clip_fraction"])
        assert all(v > 0 for _, v in scalars["train/value_loss"])
        assert [s for s, _ in scalars["train/policy_loss"]] == [1_024, 2_048]
    else:  # no update before learning_starts: the first interval has no loss row
        first = min(s for s, _ in scalars[f"train/critic_loss"])
        assert first > 100 and all(v >= 0 for _, v in scalars["train/critic_loss"])
    if algo == "sac":
        assert all(0 < v <= 1.0 for _, v in scalars["train/ent_coef"])  # starts at 1 and is tuned down


# -- populations of trials -----------------------------------------------------------------
#: Per algorithm: a tiny run's structure, and three members' data hyperparameters (x, y, z).
_OFF = {"learning_starts": 100, "net_arch": [16, 16], "n_envs": 4, "batch_size": 32}
POP = {
    "ppo": (1_024, {"n_steps": 64, "learning_rate_schedule": "constant"},
            [{"learning_rate": 1e-3, "gamma": 0.95}, {"learning_rate": 5e-3, "clip_range": 0.3},
             {"learning_rate": 2e-4, "ent_coef": 0.01, "vf_coef": 0.2, "max_grad_norm": 0.3}]),
    "sac": (400, _OFF, [{"learning_rate": 1e-3, "gamma": 0.95}, {"learning_rate": 5e-3, "tau": 0.02},
                        {"learning_rate": 2e-4, "gamma": 0.9, "tau": 0.05}]),
    "ddpg": (400, _OFF, [{"learning_rate": 1e-3, "gamma": 0.95}, {"learning_rate": 5e-3, "action_noise_std": 0.3},
                         {"learning_rate": 2e-4, "tau": 0.05, "action_noise_std": 0.05}]),
}


def _member(algo, seed, tmp, name, which):
    steps, base, members = POP[algo]
    rc = RunConfig(algo=algo, scenario="S", steps=steps, seed=seed, backend="jax",
                   hyperparameters={**base, **members[which]})
    return rc, tmp / name


@pytest.mark.parametrize("algo", ["ppo", "sac", "ddpg"])
def test_members_are_independent_of_one_another(tmp_path, algo):
    """Member x trains the same bits whatever its neighbour's hyperparameters; the neighbours differ."""
    import numpy as np

    from flexdisassembly.agents.jax_backend.trainer import data_keys

    steps, base, members = POP[algo]
    assert all(set(m) <= set(data_keys(algo)) for m in members)  # one program: only data hyperparameters vary
    x, dx = _member(algo, 3, tmp_path, "x1", 0)
    y, dy = _member(algo, 4, tmp_path, "y", 1)
    x2, dx2 = _member(algo, 3, tmp_path, "x2", 0)
    z, dz = _member(algo, 4, tmp_path, "z", 2)
    train_seeds([x, y], [dx, dy], progress=False)
    train_seeds([x2, z], [dx2, dz], progress=False)
    px, px2 = np.load(dx / "policy.npz"), np.load(dx2 / "policy.npz")
    for k in px.files:
        assert np.array_equal(px[k], px2[k]), k
    py, pz = np.load(dy / "policy.npz"), np.load(dz / "policy.npz")
    assert not np.allclose(py["actor/0/w"], pz["actor/0/w"])  # same seed, other hyperparameters: other training


@pytest.mark.parametrize("algo", ["sac", "ddpg"])
def test_an_off_policy_member_equals_its_config_trained_alone(tmp_path, algo):
    """A member of a population of 3 (3 data configs, one program) against the same run config
    trained alone: equal to float32 rounding, not bit for bit, since XLA:CPU picks its kernels
    (and so the summation order of the matrix products) by the batch size, 3 against 1. The
    tolerance is that of seeds alone or in a group (tests/test_jax_training.py); measured when
    written: at most 9e-8 (SAC) and 2.4e-7 (DDPG) apart after 400 steps, never equal."""
    import numpy as np

    pop = [_member(algo, 10 + i, tmp_path, f"m{i}", i) for i in range(3)]
    train_seeds([rc for rc, _ in pop], [d for _, d in pop], progress=False)
    rc, _ = pop[1]
    train_seeds([rc], [tmp_path / "alone"], progress=False)
    a, b = np.load(pop[1][1] / "policy.npz"), np.load(tmp_path / "alone" / "policy.npz")
    for k in a.files:
        if a[k].dtype.kind == "f":
            np.testing.assert_allclose(a[k], b[k], rtol=1e-4, atol=1e-6, err_msg=k)


def _tune_argv(tmp_path, out, trials, population, pruner="{n_startup_trials: 0, n_warmup_evaluations: 0}",
               steps=1024, eval_every=512):
    space = tmp_path / "space.yaml"
    space.write_text("params:\n  learning_rate: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}\n"
                     "  gamma: {type: float, low: 0.9, high: 0.999}\n  clip_range: {type: float, low: 0.1, high: 0.4}\n"
                     "fixed: {n_steps: 64, learning_rate_schedule: constant}\n"
                     f"sampler: {{n_startup_trials: 5}}\npruner: {pruner}\n")
    return ["tune", "--algo", "ppo", "--scenario", "S", "--trials", str(trials), "--steps", str(steps),
            "--eval-every", str(eval_every),
            "--eval-episodes", "4", "--episodes", "6", "--space", str(space), "--population", str(population),
            "--backend", "jax", "--out", str(out)]


def test_tune_without_torch_and_a_member_equals_its_exported_config_trained_alone(tmp_path):
    """`tune --backend jax` runs with torch and SB3 blocked; the best trial, exported and
    trained alone by `flexdis train --backend jax`, gives its policy. Not bit for bit: XLA:CPU
    picks its kernels (and so the summation order of the matrix products) by the batch size,
    3 members here and 1 alone, so the weights agree to float32 rounding (as seeds alone or in a
    group: tests/test_jax_training.py), which the tolerance checks."""
    import subprocess
    import sys

    import numpy as np
    import yaml

    out, cfg = tmp_path / "study", tmp_path / "best.yaml"
    argv = _tune_argv(tmp_path, out, 3, 3) + ["--export", str(cfg)]
    code = ("import sys; sys.modules['torch'] = None; sys.modules['stable_baselines3'] = None\n"
            "from flexdisassembly.cli.main import main\nrc = main(%r)\n"
            "assert 'torch' not in [m for m in sys.modules if sys.modules[m] is not None], 'torch imported'\n"
            "sys.exit(rc)" % (argv,))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    trials = sorted((out / "trials").iterdir())
    assert len(trials) == 3 and all((d / "result.json").is_file() for d in trials)  # run folders evaluate reads
    hp = yaml.safe_load(cfg.read_text())
    header = cfg.read_text().splitlines()[1]
    best = int(header.split("trial ")[1].split()[0].rstrip(":(,"))
    from flexdisassembly.cli.main import main

    alone = tmp_path / "alone"
    seed = yaml.safe_load((trials[best] / "run.yaml").read_text())["seed"]
    assert main(["train", "--algo", "ppo", "--backend", "jax", "--config", str(cfg), "--scenario", "S", "--steps", "1024",
                 "--seed", str(seed), "--out", str(alone), "--quiet"]) == 0
    a, b = np.load(trials[best] / "policy.npz"), np.load(alone / "policy.npz")
    assert set(hp) >= {"learning_rate", "gamma", "clip_range"}
    for k in a.files:
        if a[k].dtype.kind == "f":
            np.testing.assert_allclose(a[k], b[k], rtol=1e-4, atol=1e-6, err_msg=k)


class _PruneNumbers:
    """An Optuna pruner that prunes the given trial numbers at their first report."""

    def __init__(self, numbers):
        self.numbers = set(numbers)

    def prune(self, study, trial):
        return trial.number in self.numbers


@pytest.mark.parametrize("pruned", [{1}, {0, 1}], ids=["one-member", "all-members"])
def test_a_pruned_member_is_told_at_once_and_stops_training(tmp_path, monkeypatch, pruned):
    pytest.importorskip("optuna")
    from optuna.pruners import BasePruner

    from flexdisassembly.cli.main import main
    from flexdisassembly.tuning import population
    from flexdisassembly.tuning import study as study_mod

    pruner = type("P", (_PruneNumbers, BasePruner), {})(pruned)
    monkeypatch.setattr(study_mod, "_pruner", lambda job, space: pruner)
    monkeypatch.setattr(population, "COMPACT_MIN_STEPS", 0)  # compact even this tiny run
    out = tmp_path / "s"
    assert main(_tune_argv(tmp_path, out, 2, 2)) == 0
    st = study_mod.open_study(_job(tmp_path, out))
    states = {t.number: t.state.name for t in st.get_trials(deepcopy=False)}
    assert states == {n: "PRUNED" if n in pruned else "COMPLETE" for n in (0, 1)}
    for n in (0, 1):
        d = out / "trials" / f"trial_{n:04d}"
        assert (d / "pruned.json").is_file() == (n in pruned)
        # the slot is not refilled; the survivors go on as a smaller group (compaction), a pruned member stops
        assert (d / "result.json").is_file() == (n not in pruned)
        assert not (d / "jax_checkpoint.npz").exists()  # written every chunk; of no use once pruned or finished
    assert all(t.intermediate_values == {512: t.intermediate_values[512]} for t in st.get_trials(deepcopy=False)
               if t.state.name == "PRUNED")


def _job(tmp_path, out, argv=None):
    from flexdisassembly.cli.cmd_tune import build_job
    from flexdisassembly.cli.main import build_parser

    return build_job(build_parser().parse_args(argv or _tune_argv(tmp_path, out, 2, 2)))


def test_a_space_key_the_jax_backend_cannot_vary_is_refused_by_name():
    """SAC's learning_rate_schedule: the SB3 path reads it, the JAX SAC does not."""
    from flexdisassembly.tuning.space import SearchSpace

    data = {"params": {"learning_rate_schedule": {"type": "categorical", "choices": ["constant", "linear"]}}}
    with pytest.raises(ValueError, match=r"params\.learning_rate_schedule: not a sac setting; allowed: .* \(what the jax backend reads"):
        SearchSpace.from_dict("sac", data, "s.yaml", "jax")
    try:  # the SB3 path reads the key (it may refuse the space for another reason, never for the key)
        SearchSpace.from_dict("sac", data, "s.yaml", "sb3")
    except ValueError as exc:
        assert "not a sac setting" not in str(exc)


@pytest.mark.slow  # two processes compile and train a population; a few minutes on a loaded 2-core machine
def test_kill_9_of_tune_jax_loses_and_duplicates_no_trial(tmp_path, monkeypatch):
    """kill -9 of a worker mid-population, then the same command: its two trials are failed
    (stale heartbeat) and retried, as one population again, from their checkpoints; every slot
    has exactly one result."""
    import os
    import signal
    import subprocess
    import sys
    import time

    import yaml

    pytest.importorskip("optuna")
    from flexdisassembly.cli.main import main
    from flexdisassembly.tuning import storage as st
    from flexdisassembly.tuning import study as study_mod
    from flexdisassembly.tuning.objective import RETRY_OF

    out = tmp_path / "s"
    argv = _tune_argv(tmp_path, out, 2, 2, pruner="{n_startup_trials: 1000, n_warmup_evaluations: 0}", steps=4_096,
                      eval_every=1_024)
    proc = subprocess.Popen([sys.executable, "-m", "flexdisassembly.cli.main", *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    ckpt = out / "trials" / "trial_0001" / "jax_checkpoint.npz"
    deadline = time.time() + 300
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert ckpt.exists(), "the population never checkpointed"
    monkeypatch.setattr(st, "GRACE_S", 1)
    time.sleep(2.5)  # SQLite's clock has whole seconds
    assert main(argv) == 0
    trials = study_mod.open_study(_job(tmp_path, out, argv)).get_trials(deepcopy=False)
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    slots = sorted(t.user_attrs.get(RETRY_OF, t.number) for t in complete)
    assert slots == [0, 1], [(t.number, t.state.name, t.user_attrs.get(RETRY_OF)) for t in trials]
    assert sorted(t.number for t in trials if t.state.name == "FAIL") == [0, 1]  # the killed population
    for n in (0, 1):  # the retries resumed the killed members' checkpoints
        result = yaml.safe_load((out / "trials" / f"trial_{n:04d}" / "result.json").read_text())
        assert result["resumed_from"] >= 1_024, result["resumed_from"]
    assert sorted(p.name for p in (out / "trials").iterdir()) == ["trial_0000", "trial_0001"]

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

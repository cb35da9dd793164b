"""The one table of hyperparameter keys (agents/hyperparams.py): the SB3 backend, the JAX
agents' configs, the tuning spaces and the CLI all agree with it."""

import inspect
from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from flexdisassembly.agents import hyperparams
from flexdisassembly.agents.hyperparams import ALGOS, BACKENDS
from flexdisassembly.agents.run_config import agent_config_dir, default_hyperparameters
from flexdisassembly.cli.main import build_parser
from flexdisassembly.cli.main import main as cli

ROOT = Path(__file__).resolve().parents[1]


def test_the_table_covers_the_algorithms_and_the_agent_backends():
    assert hyperparams.ALGOS is ALGOS and hyperparams.BACKENDS is BACKENDS  # one tuple each, re-used
    assert len(hyperparams.TABLE) == len(hyperparams.KEYS)  # no key twice
    for key in hyperparams.KEYS:
        assert key.algos(), key.name  # every key is accepted somewhere
        assert key.sb3 <= set(ALGOS) and key.jax <= set(ALGOS)


#: Shipped configs that use JAX-only training aids (force_shaping, force_noise_rel).
JAX_ONLY_CONFIGS = {"ppo_residual", "ppo_robust", "ppo_robust_motion", "ppo_fit_line_robust"}


def test_every_shipped_agent_config_is_accepted_by_both_backends():
    paths = sorted(agent_config_dir().glob("*.yaml"))
    assert len(paths) >= 4
    for path in paths:
        algo, hp = path.stem.split("_")[0], yaml.safe_load(path.read_text())
        if "algo" in hp:  # a whole run config (ppo_robust: its task too); RunConfig checks it
            from flexdisassembly.agents.run_config import RunConfig

            assert RunConfig.load(path).algo == algo
            hp = hp["hyperparameters"]
        if path.stem in JAX_ONLY_CONFIGS:
            hyperparams.check(algo, hp, "jax")
            with pytest.raises(ValueError, match="not read by the SB3 backend"):
                hyperparams.check(algo, hp, "sb3")
            continue
        for backend in BACKENDS:
            hyperparams.check(algo, hp, backend)


@pytest.mark.parametrize("value", [0.02, [0.0, 0.02], [0, 1]])
def test_force_noise_rel_takes_a_level_or_a_per_episode_range(value):
    hyperparams.check("ppo", {"force_noise_rel": value, "features": {"type": "local_estimate"}}, "jax")


@pytest.mark.parametrize("value", [-0.1, 1.5, [0.02, 0.0], [0, 0.1, 0.2], "x", True])
def test_force_noise_rel_refuses_a_bad_level_by_name(value):
    with pytest.raises(ValueError, match="force_noise_rel"):
        hyperparams.check("ppo", {"force_noise_rel": value, "features": {"type": "local_estimate"}}, "jax")


@pytest.mark.parametrize("algo", ALGOS)
def test_the_typed_configs_read_exactly_the_keys_the_table_gives_either_backend(algo):
    from flexdisassembly.agents.agent_config import CONFIGS

    assert {f.name for f in fields(CONFIGS[algo])} == set(hyperparams.accepted_keys(algo))


@pytest.mark.parametrize("algo", ALGOS)
def test_the_sb3_column_names_real_sb3_arguments(algo):
    """Every key the table gives SB3 is either turned into SB3 arguments by sb3_backend
    (HANDLED_KEYS, log_std_init -> policy_kwargs) or is a constructor argument of the
    same name of the SB3 algorithm (sb3_backend passes those through)."""
    pytest.importorskip("stable_baselines3")
    from flexdisassembly.agents.sb3_backend import HANDLED_KEYS, _algo_class

    params = set(inspect.signature(_algo_class(algo).__init__).parameters)
    passed = set(hyperparams.accepted_keys(algo, "sb3")) - HANDLED_KEYS - {"log_std_init"}
    assert passed and passed <= params, passed - params
    if algo == "ppo":
        assert "normalize_advantage" in passed


@pytest.mark.parametrize("algo", ALGOS)
def test_the_tuning_spaces_sample_only_keys_the_tuners_backend_accepts(algo):
    from flexdisassembly.tuning.space import TUNING_BACKEND, load_space

    space = load_space(algo)
    allowed = set(hyperparams.accepted_keys(algo, TUNING_BACKEND))
    assert {p.name for p in space.params} | set(space.fixed) <= allowed
    bad = {"params": {"force_noise_rel": {"type": "float", "low": 0.0, "high": 0.1}}}
    from flexdisassembly.tuning.space import SearchSpace

    with pytest.raises(ValueError, match=rf"params\.force_noise_rel: not a {algo} setting; allowed: "):
        SearchSpace.from_dict(algo, bad)


def test_unknown_key_errors_name_the_key_the_algorithm_the_backend_and_the_accepted_keys():
    with pytest.raises(ValueError) as e:
        hyperparams.check_keys("sac", {"force_noise_rel": 0.1, "learning_rate": 1e-3}, "sb3")
    msg = str(e.value)
    assert msg.startswith("hyperparameters: 'force_noise_rel' is not a sac setting (not read by the SB3 backend) "
                          "(the jax backend reads it: --backend jax); allowed: ")
    assert msg.endswith(", ".join(hyperparams.accepted_keys("sac", "sb3")))
    with pytest.raises(ValueError, match=r"^hyperparameters: 'n_epochs' is not a sac setting \(not read by the JAX "
                                         r"backend\) \(a ppo setting\); allowed: "):
        hyperparams.check_keys("sac", {"n_epochs": 3}, "jax")
    with pytest.raises(ValueError, match=r"^hyperparameters: 'use_sde' is not a ppo setting \(read by neither agent "
                                         r"backend\); allowed: .*force_noise_rel"):
        hyperparams.check_keys("ppo", {"use_sde": True})
    with pytest.raises(ValueError, match=r"^backend: unknown agent backend 'torch'; allowed: sb3, jax$"):
        hyperparams.accepted_keys("ppo", "torch")


@pytest.mark.parametrize("key, bad, message", [
    ("learning_rate", 0.0, "must be in (0, inf)"),
    ("gamma", 1.5, "must be in (0, 1]"),
    ("tau", 0.0, "must be in (0, 1]"),
    ("gae_lambda", -0.1, "must be in [0, 1]"),
    ("clip_range", 0, "must be in (0, inf)"),
    ("vf_coef", -1, "must be in [0, inf)"),
    ("max_grad_norm", -1, "must be in (0, inf)"),
    ("action_noise_std", -0.1, "must be in [0, inf)"),
    ("ent_coef", "fixed", "must be a number"),
    ("n_steps", 0, "must be an integer >= 1"),
    ("n_epochs", 2.5, "must be an integer >= 1"),
    ("buffer_size", True, "must be an integer >= 1"),
    ("learning_starts", -1, "must be an integer >= 0"),
    ("train_freq", [4, "hour"], "must be an integer >= 1 or [n, 'step'|'episode']"),
    ("gradient_steps", 0, "must be an integer >= 1"),
    ("net_arch", [], "must be a list of integers >= 1"),
    ("normalize_observations", 1, "must be true or false"),
    ("normalize_advantage", "no", "must be true or false"),
    ("learning_rate_schedule", "cosine", "learning_rate_schedule 'cosine' is unknown; allowed: constant, linear"),
    ("features", "local_delta", "must be a mapping"),
    ("target_entropy", "low", "must be a number"),
    ("log_std_init", float("nan"), "must be a finite number"),
    ("force_noise_rel", -0.5, "must be a number in [0, 1] or a range"),
    ("force_shaping", -1, "must be in [0, inf)"),
])
def test_values_outside_the_tables_range_are_refused_naming_the_key(key, bad, message):
    algo = hyperparams.TABLE[key].algos()[0]
    with pytest.raises(ValueError) as e:
        hyperparams.check_values(algo, {key: bad})
    assert str(e.value).startswith("hyperparameters: ") and key in str(e.value) and message in str(e.value)
    defaults = default_hyperparameters(algo)
    good = defaults[key] if key in defaults else GOOD[key]
    hyperparams.check_values(algo, {key: good})  # and a value inside passes


GOOD = {"features": None, "target_entropy": "auto", "log_std_init": -1.0, "normalize_advantage": False,
        "force_noise_rel": 0.0, "force_shaping": 0.5, "learning_rate_schedule": "linear"}


def test_docs_hold_the_table():
    text = (ROOT / "docs" / "agents.md").read_text()
    assert hyperparams.markdown_table() in text


# -- the known bug: reproduce --config and train --set used different key lists -------------------
@pytest.fixture
def config_file(tmp_path):
    def write(text: str) -> str:
        path = tmp_path / "agent.yaml"
        path.write_text(text)
        return str(path)

    return write


def test_reproduce_config_accepts_normalize_advantage_as_train_set_does(tmp_path, config_file):
    from flexdisassembly.cli.cmd_reproduce import build_protocol
    from flexdisassembly.cli.cmd_train import resolve

    rc = resolve(build_parser().parse_args(["train", "--algo", "ppo", "--backend", "jax", "--set", "normalize_advantage=false",
                                            "--out", str(tmp_path / "r")]))
    assert rc.hyperparameters["normalize_advantage"] is False
    file = config_file("normalize_advantage: false\n")
    for backend in BACKENDS:  # SB3's PPO has the same argument
        args = build_parser().parse_args(["reproduce", "table2", "--backend", backend, "--config", f"ppo={file}",
                                          "--out", str(tmp_path / "o")])
        proto = build_protocol(args)
        spec = next(s for s in proto.specs(("table2",)) if s.algo == "ppo")
        assert proto.run_config(spec, 0).hyperparameters["normalize_advantage"] is False


def test_reproduce_config_checks_the_chosen_backends_keys(tmp_path, config_file, capsys):
    from flexdisassembly.cli.cmd_reproduce import build_protocol

    file = config_file("features: {type: local_delta, history: 4}\nforce_noise_rel: 0.05\n")
    proto = build_protocol(build_parser().parse_args(["reproduce", "table2", "--backend", "jax", "--config", f"ppo={file}",
                                                      "--out", str(tmp_path / "o")]))
    assert proto.hyperparameters["ppo"]["force_noise_rel"] == 0.05
    rc = cli(["reproduce", "table2", "--backend", "sb3", "--config", f"ppo={file}", "--out", str(tmp_path / "o2")])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 2 and err.startswith("flexdis reproduce: error: --config ppo=...: hyperparameters: 'force_noise_rel' is "
                                      "not a ppo setting (not read by the SB3 backend) (the jax backend reads it: "
                                      "--backend jax); allowed: batch_size, ")
    assert not (tmp_path / "o2").exists()
    # a key neither backend reads: the same one check (RunConfig's), before any job
    rc = cli(["reproduce", "table2", "--backend", "jax", "--config", f"ppo={config_file('use_sde: true')}",
              "--out", str(tmp_path / "o3")])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 2 and err.startswith("flexdis reproduce: error: --config ppo=...: hyperparameters: 'use_sde' is not "
                                      "a ppo setting (not read by the JAX backend)")
    assert not (tmp_path / "o3").exists()


def test_train_set_refuses_a_key_of_the_other_backend_before_training(tmp_path, capsys):
    rc = cli(["train", "--algo", "sac", "--backend", "sb3", "--steps", "64", "--set", "force_noise_rel=0.1",
              "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 2 and "'force_noise_rel' is not a sac setting (not read by the SB3 backend)" in err
    assert not (tmp_path / "r").exists()

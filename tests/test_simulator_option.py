"""The two meanings of "backend" named apart: --backend is the agent backend (sb3/jax),
--sim the simulator (analytic/mujoco; --env, its old spelling, still accepted)."""

import json

import pytest

from flexdisassembly.cli.main import build_parser, main
from flexdisassembly.envs import backends, simulators


@pytest.mark.parametrize("argv", [
    ["evaluate", "RUN"],
    ["baseline", "ideal"],
    ["render", "ideal", "--out", "x.gif"],
])
def test_sim_and_its_old_spelling_env(argv):
    parser = build_parser()
    for flag in ("--sim", "--env"):
        assert parser.parse_args(argv + [flag, "analytic"]).sim == "analytic"
        assert parser.parse_args(argv + [flag, "mujoco"]).sim == "mujoco"
    with pytest.raises(SystemExit):
        parser.parse_args(argv + ["--sim", "gazebo"])


def test_train_backend_is_the_agent_backend():
    parser = build_parser()
    assert parser.parse_args(["train", "--algo", "ppo", "--backend", "jax", "--out", "x"]).backend == "jax"
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--algo", "ppo", "--backend", "mujoco", "--out", "x"])


def test_simulator_factory_and_the_old_module_name():
    assert simulators.simulator_factory("analytic") is None
    assert simulators.simulator_factory("mujoco") is simulators.make_mujoco_env
    with pytest.raises(ValueError, match=r"^--sim/--env: unknown simulator 'gazebo'; allowed: analytic, mujoco"):
        simulators.simulator_factory("gazebo")
    assert backends.env_factory is simulators.simulator_factory and backends.ENV_BACKENDS == simulators.SIMULATORS


def test_baseline_gives_the_same_result_under_either_spelling(tmp_path, capsys):
    outs = []
    for flag in ("--sim", "--env"):
        out = tmp_path / f"{flag[2:]}.json"
        assert main(["baseline", "ideal", flag, "analytic", "--scenario", "S", "--episodes", "2", "--json", str(out)]) == 0
        outs.append(json.loads(out.read_text()))
    assert outs[0] == outs[1] and outs[0]["env"] == "analytic"
    assert "on analytic" in capsys.readouterr().out

"""The two meanings of "backend" named apart: --backend is the agent backend (sb3/jax),
--sim the simulator (analytic/mujoco; --env, its old spelling, is refused with a hint)."""

import json

import pytest

from flexdisassembly.cli.main import build_parser, main
from flexdisassembly.envs import simulators


@pytest.mark.parametrize("argv", [
    ["evaluate", "RUN"],
    ["baseline", "ideal"],
    ["render", "ideal", "--out", "x.gif"],
])
def test_sim_and_its_old_spelling_env(argv, capsys):
    parser = build_parser()
    assert parser.parse_args(argv + ["--sim", "analytic"]).sim == "analytic"
    assert parser.parse_args(argv + ["--sim", "mujoco"]).sim == "mujoco"
    with pytest.raises(SystemExit):
        parser.parse_args(argv + ["--sim", "gazebo"])
    capsys.readouterr()
    for old in (["--env", "mujoco"], ["--env"]):
        with pytest.raises(SystemExit) as exc:
            parser.parse_args(argv + old)
        assert exc.value.code == 2
        assert capsys.readouterr().err.strip().splitlines()[-1].endswith("error: --env was renamed --sim")


def test_train_backend_is_the_agent_backend():
    parser = build_parser()
    assert parser.parse_args(["train", "--algo", "ppo", "--backend", "jax", "--out", "x"]).backend == "jax"
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--algo", "ppo", "--backend", "mujoco", "--out", "x"])


def test_simulator_factory():
    assert simulators.simulator_factory("analytic") is None
    assert simulators.simulator_factory("mujoco") is simulators.make_mujoco_env
    with pytest.raises(ValueError, match=r"^--sim: unknown simulator 'gazebo'; allowed: analytic, mujoco"):
        simulators.simulator_factory("gazebo")


def test_baseline_runs_on_the_sim_it_is_given(tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert main(["baseline", "ideal", "--sim", "analytic", "--scenario", "S", "--episodes", "2", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["env"] == "analytic"
    assert "on analytic" in capsys.readouterr().out

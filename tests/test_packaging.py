"""Package data, missing optional pieces (one line, before work starts), file modes."""

from __future__ import annotations

import importlib.util
import os
import stat
import tomllib
from pathlib import Path

import pytest

import flexdisassembly
from flexdisassembly import extras
from flexdisassembly.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(flexdisassembly.__file__).resolve().parent


# -- package data ---------------------------------------------------------------------------
def test_shipped_configs_live_inside_the_package():
    from flexdisassembly.agents.run_config import agent_config_dir, default_hyperparameters
    from flexdisassembly.planning.door_files import door_config_dir, load_door
    from flexdisassembly.tuning.space import tuning_config_dir

    for d, names in ((agent_config_dir(), {"ppo", "sac", "ddpg", "ppo_tuned"}), (tuning_config_dir(), {"ppo", "sac", "ddpg"}),
                     (door_config_dir(), {"refrigerator", "small"})):
        assert d.resolve().is_relative_to(PACKAGE / "data"), d
        assert names <= {p.stem for p in d.glob("*.yaml")}
    assert default_hyperparameters("ppo")["n_envs"] >= 1
    assert load_door("small").name
    left = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "configs").rglob("*") if p.is_file())
    assert not left, f"{left}: shipped configs are package data now; move them under src/flexdisassembly/data/"


def test_pyproject_ships_the_data_and_pins_only_in_constraints():
    py = tomllib.loads((ROOT / "pyproject.toml").read_text())
    data = py["tool"]["setuptools"]["package-data"]["flexdisassembly"]
    for ext in ("yaml", "npz", "json", "md"):
        assert f"data/**/*.{ext}" in data
    deps = py["project"]["dependencies"] + [d for ds in py["project"]["optional-dependencies"].values() for d in ds]
    assert not [d for d in deps if "==" in d], "exact pins belong in constraints.txt"
    assert "gymnasium>=1.1" in py["project"]["dependencies"]
    main_extra = py["project"]["optional-dependencies"]["jax"]
    assert not [d for d in main_extra if d.startswith("torch")]


def test_config_by_shipped_name_or_file(tmp_path):
    from flexdisassembly.agents.run_config import agent_config_path

    assert agent_config_path("ppo_tuned").name == "ppo_tuned.yaml"
    f = tmp_path / "mine.yaml"
    f.write_text("learning_rate: 0.001\n")
    assert agent_config_path(str(f)) == f
    with pytest.raises(FileNotFoundError, match="neither a file nor a shipped agent config.*ppo_tuned"):
        agent_config_path("nope")


# -- missing optional pieces ------------------------------------------------------------------
def _hide(monkeypatch, *modules: str) -> None:
    """Make ``modules`` look uninstalled to find_spec (what the checks use)."""
    real = importlib.util.find_spec

    def fake(name, *args, **kwargs):
        return None if name.split(".")[0] in modules else real(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", fake)


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_require_names_the_extra(monkeypatch):
    _hide(monkeypatch, "stable_baselines3", "torch")
    with pytest.raises(extras.MissingPiece) as exc:
        extras.require_backend("sb3")
    msg = str(exc.value)
    assert "stable-baselines3, torch" in msg and "flexdisassembly[rl]" in msg and "download.pytorch.org/whl/cpu" in msg
    assert "\n" not in msg


def test_train_without_sb3_is_one_line_before_any_work(monkeypatch, capsys, tmp_path):
    _hide(monkeypatch, "stable_baselines3", "torch")
    rc = main(["train", "--algo", "ppo", "--backend", "sb3", "--steps", "100", "--out", str(tmp_path / "r")])
    assert rc == 2
    assert "flexdisassembly[rl]" in _one_error_line(capsys)
    assert not (tmp_path / "r").exists()


def test_train_without_jax_names_the_jax_extra(monkeypatch, capsys, tmp_path):
    _hide(monkeypatch, "jax", "jaxlib", "optax")
    assert main(["train", "--algo", "sac", "--backend", "jax", "--out", str(tmp_path / "r")]) == 2
    assert "flexdisassembly[jax]" in _one_error_line(capsys)


def test_reproduce_checks_its_backend_before_launching_jobs(monkeypatch, capsys, tmp_path):
    from flexdisassembly.experiments import protocol

    _hide(monkeypatch, "stable_baselines3", "torch")
    monkeypatch.setattr(protocol.Protocol, "run", lambda *a, **k: pytest.fail("jobs launched"))
    assert main(["reproduce", "table2", "--quick", "--backend", "sb3", "--out", str(tmp_path / "q")]) == 2
    assert "flexdisassembly[rl]" in _one_error_line(capsys)


def test_reproduce_without_any_backend_names_the_jax_extra(monkeypatch, capsys, tmp_path):
    _hide(monkeypatch, "stable_baselines3", "torch", "jax", "jaxlib", "optax")
    assert main(["reproduce", "all", "--quick", "--out", str(tmp_path / "q")]) == 2
    line = _one_error_line(capsys)
    assert "flexdisassembly[jax]" in line and "flexdisassembly[rl]" in line
    assert not (tmp_path / "q").exists()


def test_tune_names_the_tune_extra(monkeypatch, capsys, tmp_path):
    _hide(monkeypatch, "optuna")
    assert main(["tune", "--algo", "ppo", "--scenario", "OO", "--trials", "1", "--out", str(tmp_path / "t")]) == 2
    assert "flexdisassembly[tune]" in _one_error_line(capsys)


def test_render_checks_opengl_before_loading_anything(monkeypatch, capsys, tmp_path):
    pytest.importorskip("mujoco")
    pytest.importorskip("imageio")
    from flexdisassembly.cli import cmd_render
    from flexdisassembly.robot import render

    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setattr(render, "gl_backend_available",
                        lambda: (False, "MUJOCO_GL=osmesa: AttributeError: 'NoneType' object has no attribute 'glGetError'\nmore"))
    monkeypatch.setattr(cmd_render, "load_policy", lambda *a: pytest.fail("policy loaded before the GL check"))
    assert main(["render", "ideal", "--out", str(tmp_path / "v.gif")]) == 2
    line = _one_error_line(capsys)
    assert "libosmesa6" in line and "OpenGL" in line


def test_disassemble_without_mujoco_is_one_line(monkeypatch, capsys):
    _hide(monkeypatch, "mujoco")
    assert main(["disassemble", "--door", "small", "--local-planner", "force_feedback"]) == 2
    assert "flexdisassembly[mujoco]" in _one_error_line(capsys)


def test_an_unchecked_missing_module_is_still_one_line(monkeypatch, capsys):
    from flexdisassembly.cli import cmd_scenarios

    def boom(args):
        raise ModuleNotFoundError("No module named 'optax'", name="optax")

    monkeypatch.setattr(cmd_scenarios, "run", boom)  # register() reads it when main builds the parser
    assert main(["scenarios"]) == 2
    assert "optax is not installed: pip install 'flexdisassembly[jax]'" in _one_error_line(capsys)


# -- file modes -------------------------------------------------------------------------------
@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_results_follow_the_umask(tmp_path, mask, mode):
    from flexdisassembly.figures.style import save_figure, setup_matplotlib
    from flexdisassembly.io import atomic_write_json, current_umask

    old = os.umask(mask)
    try:
        assert current_umask() == mask
        p = atomic_write_json(tmp_path / "r.json", {"a": 1})
        plt = setup_matplotlib()
        fig = plt.figure(figsize=(1, 1))
        f = save_figure(fig, tmp_path / "f.png")
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == mode
    assert stat.S_IMODE(f.stat().st_mode) == mode
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")], "temporary file left behind"

"""The first hour of a new user: every command of the README's Use section, as written,
with budgets shortened only by flags the README itself names (``--steps``, ``--seeds``,
``--sb3-seeds``, ``--episodes``), each run once in a fresh folder; each must exit 0. Also the
README's "From Python" lines, and the defaults a user meets on the way (``train``'s
backend). A few minutes at most on 2 cores, most of it JAX compiling."""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")

#: Per command, the budget flags set to small values (all of them named in the README).
SHORTER = {
    "train": {"--steps": "2048"},
    "evaluate": {"--episodes": "5"},
    "baseline": {"--episodes": "10"},
    "reproduce": {"--seeds": "1", "--steps": "2048", "--episodes": "2", "--algos": "ppo"},
    "bench": {"--seeds": "1", "--sb3-seeds": "1", "--steps": "2048", "--episodes": "5"},
    "ros2": {"--episodes": "2"},
    "simgap": {"--episodes": "2"},
}
#: What each command needs beyond the core install (the README names the extra).
NEEDS = {"export": ("onnx",), "ros2": ("rclpy",), "bench": ("jax", "stable_baselines3"), "reproduce": ("jax",),
         "train": ("jax",)}


def use_section_commands() -> list[str]:
    section = README.split("\n## Use\n", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    return [ln.split("  #")[0].strip() for ln in block.splitlines() if ln.strip().startswith("flexdis ")]


def shortened(line: str) -> list[str]:
    argv = shlex.split(line, comments=True)
    for flag, value in SHORTER.get(argv[1], {}).items():
        assert re.search(rf"(?<![\w-]){re.escape(flag)}\b", README), f"{flag} is not named in the README"
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    return argv


def test_the_shortened_commands_change_only_budgets():
    line = "flexdis train --algo sac --scenario OO --steps 300000 --out runs/x"
    assert shortened(line) == ["flexdis", "train", "--algo", "sac", "--scenario", "OO", "--steps", "2048", "--out", "runs/x"]
    assert len(use_section_commands()) >= 10


def test_train_defaults_to_the_fastest_installed_backend_and_says_so():
    from flexdisassembly.agents import fastest_backend
    from flexdisassembly.cli.cmd_train import resolve
    from flexdisassembly.cli.main import build_parser

    parser = build_parser()
    rc = resolve(parser.parse_args(["train", "--algo", "ppo", "--out", "x"]))
    assert rc.backend == fastest_backend()
    train_help = next(a for a in parser._subparsers._group_actions[0].choices["train"]._actions if "--backend" in a.option_strings)
    assert "fastest installed" in train_help.help and "jax if JAX is installed" in train_help.help
    assert resolve(parser.parse_args(["train", "--algo", "ppo", "--backend", "sb3", "--out", "x"])).backend == "sb3"


def test_from_python_as_written():
    block = README.split("From Python:", 1)[1]
    code = re.search(r"```python\n(.*?)```", block, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - the README's own lines
    env, vec = scope["env"], scope["vec"]
    obs, _ = env.reset(seed=0)
    assert obs in env.observation_space and vec.num_envs == 1024
    assert env.observation_space == vec.single_observation_space  # one space per env id


def chains(commands: list[list[str]]) -> list[list[list[str]]]:
    """The commands in dependency chains, each in README order: a command joins the chain of the
    earlier command whose ``--out`` it reads (``evaluate runs/x`` after ``train --out runs/x``);
    the others start chains of their own. Chains share no folder, so they may run side by side."""
    out_of: dict[str, int] = {}
    result: list[list[list[str]]] = []
    for argv in commands:
        reads = [out_of[a] for a in argv[2:] if a in out_of]
        if reads:
            result[reads[0]].append(argv)
            index = reads[0]
        else:
            result.append([argv])
            index = len(result) - 1
        if "--out" in argv:
            out_of[argv[argv.index("--out") + 1]] = index
    return result


def test_dependent_commands_share_a_chain():
    cmds = [["flexdis", "train", "--out", "runs/a"], ["flexdis", "scenarios"],
            ["flexdis", "evaluate", "runs/a", "--json", "e.json"], ["flexdis", "export", "runs/a", "--out", "p.onnx"]]
    assert chains(cmds) == [[cmds[0], cmds[2], cmds[3]], [cmds[1]]]


@pytest.mark.slow
def test_every_use_command_runs_as_written(tmp_path):
    missing = sorted({m for mods in NEEDS.values() for m in mods if importlib.util.find_spec(m) is None})
    if missing:
        pytest.skip(f"the first hour needs every extra the README's Use section names; missing: {missing}")
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), FLEXDIS_QUIET="1")

    def run_chain(chain: list[list[str]]) -> list[tuple[list[str], float, subprocess.CompletedProcess]]:
        done = []
        for argv in chain:
            t0 = time.perf_counter()
            out = subprocess.run([sys.executable, "-m", "flexdisassembly.cli.main", *argv[1:]], cwd=tmp_path, env=env,
                                 capture_output=True, text=True, timeout=400)
            done.append((argv, time.perf_counter() - t0, out))
            if out.returncode != 0:
                break
        return done

    # Two chains at a time: the suite runs on 2 cores, and most of a command is one core compiling.
    with ThreadPoolExecutor(max_workers=2) as pool:
        ran = [r for chain in pool.map(run_chain, chains([shortened(line) for line in use_section_commands()]))
               for r in chain]
    print("\n".join(f"{s:5.1f} s  {' '.join(argv)}" for argv, s, _ in ran))
    for argv, _, out in ran:
        assert out.returncode == 0, f"{' '.join(argv)} exited {out.returncode}:\n{out.stdout[-1500:]}\n{out.stderr[-1500:]}"
    assert len(ran) == len(use_section_commands())
    assert (tmp_path / "eval.json").is_file() and (tmp_path / "policy.onnx").is_file()
    assert any((tmp_path / "figures").glob("*.png"))
    assert (tmp_path / "runs" / "paper" / "report.md").is_file() or any((tmp_path / "runs" / "paper").iterdir())

"""The one checked loader of data files (issue 21): caps on size, YAML aliases and nesting
before anything reads the value, one-line errors, used by every loader; and property-based
tests that random YAML/TOML files, run folders and policy files give a valid result or
one line, within a time bound, never a traceback or a hang."""

from __future__ import annotations

import json
import re
import string
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexdisassembly import scenarios, validation
from flexdisassembly.cli.main import main as cli

#: A billion laughs under an accepted key, ~440 bytes (the issue's bomb).
BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{n}: &{n} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n" for p, n in zip("abcdefgh", "bcdefghi"))
DEEP = "k: " + "[" * 5000 + "]" * 5000 + "\nphi: 0\n"


def bomb_under(key: str) -> str:
    return BOMB + f"{key}: *i\n"


def loaders(tmp_path: Path):
    """(what, call) for every loader of the boundary, each reading the file given."""
    from flexdisassembly.agents.run_config import RunConfig
    from flexdisassembly.cli.options import agent_config_arg
    from flexdisassembly.planning.door_files import load_door
    from flexdisassembly.tuning.space import load_space

    def door(path):
        return load_door(str(path))

    return [
        ("scenario", lambda p: scenarios.parse(str(p))),
        ("--config", lambda p: agent_config_arg(f"ppo={p}")),
        ("run config", lambda p: RunConfig.load(p)),
        ("door", door),
        ("--space", lambda p: load_space("ppo", p)),
    ]


def one_line_error(call, path: Path) -> str:
    import argparse

    with pytest.raises((ValueError, argparse.ArgumentTypeError, FileNotFoundError)) as err:
        call(path)
    text = str(err.value)
    assert "\n" not in text and len(text) < 500, text[:600]
    return text


@pytest.mark.parametrize("kind", ["bomb", "deep", "huge"])
def test_every_loader_refuses_bombs_deep_nesting_and_huge_files_in_one_line(tmp_path, kind):
    for what, call in loaders(tmp_path):
        path = tmp_path / f"{what.strip('-').replace(' ', '_')}.yaml"
        key = {"scenario": "k", "--config": "net_arch", "run config": "hyperparameters", "door": "process",
               "--space": "params"}[what]
        text = {"bomb": bomb_under(key), "deep": DEEP.replace("k:", f"{key}:"),
                "huge": f"{key}: [" + "1, " * 400_000 + "1]\n"}[kind]
        path.write_text(text)
        started = time.perf_counter()
        line = one_line_error(call, path)
        assert time.perf_counter() - started < 10, what
        expected = {"bomb": "YAML aliases", "deep": "nests deeper than", "huge": "larger than"}[kind]
        assert expected in line, (what, line)


def test_a_bomb_on_the_command_line_is_one_line_and_quick(tmp_path, capsys):
    (tmp_path / "s.yaml").write_text(bomb_under("k"))
    started = time.perf_counter()
    with pytest.raises(SystemExit):
        cli(["baseline", "ideal", "--scenario", str(tmp_path / "s.yaml"), "--episodes", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert time.perf_counter() - started < 10 and len(err[-1]) < 400 and "YAML aliases" in err[-1]
    assert "Traceback" not in "\n".join(err)


def test_a_bad_toml_scenario_names_the_problem(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("k = [1, 2\n")
    with pytest.raises(scenarios.ScenarioError, match=r"^scenario: '.*s\.toml' is not valid TOML \("):
        scenarios.parse(str(path))
    path.write_text("k = " + "[" * 3000 + "]" * 3000 + "\n")
    with pytest.raises(scenarios.ScenarioError, match="nests deeper than"):
        scenarios.parse(str(path))


@pytest.mark.parametrize("text, expected", [
    ("garbage{", "is not valid JSON"), ("null", "must hold a JSON object, got NoneType"),
    ("[1, 2]", "must hold a JSON object, got list"), ('{"steps": "many"}', "steps must be a number or null"),
    ('{"algo": 3}', "algo must be text or null"), ("[" * 100_000 + "]" * 100_000, "nests deeper than"),
])
def test_a_bad_result_json_is_refused_by_name(tmp_path, capsys, text, expected):
    from flexdisassembly.agents import load_run_policy
    from trust_runs import fake_run

    run = fake_run(tmp_path / "run", weights="random")
    (run / "result.json").write_text(text)
    with pytest.raises(ValueError, match=expected):
        load_run_policy(run)
    assert cli(["evaluate", str(run), "--episodes", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "result.json" in err[0] and expected.split(" (")[0] in err[0]


def test_valid_files_still_load_with_aliases_under_the_cap(tmp_path):
    path = tmp_path / "cfg.yaml"
    path.write_text("base: &b [64, 64]\nnet_arch: *b\n")
    assert validation.load_yaml(path, "x") == {"base": [64, 64], "net_arch": [64, 64]}
    assert validation.parse_toml("k = 450\nphi = -20\n", "scenario") == {"k": 450, "phi": -20}
    assert validation.load_data(path, "x")["net_arch"] == [64, 64]


# -- property-based: random files give a result or one line, quickly ------------------------------------
TIME_BOUND_S = 5.0
_text = st.text(alphabet=string.printable + "äé→", max_size=300)
_yamlish = st.lists(st.sampled_from(["k: ", "phi: ", "name: ", "&a ", "*a", "[", "]", "{", "}", ", ", "\n", "- ", "  ",
                                     "450", "-20", "200:700", "1e400", ".inf", ".nan", "!!binary x", "!!python/object:os.system",
                                     "'", '"', "#", "~", "null", "2001-13-45", "?", ":", "|", ">", "%YAML 1.1\n", "---\n"]),
                    max_size=40).map("".join)


#: An error line names what is wrong first (``scenario: ...``, ``run config: ...``,
#: ``hyperparameters: ...``): a library's own message (``operands could not be broadcast``,
#: ``__init__() missing 1 required positional argument``) does not.
NAMED = re.compile(r"^[^():\n]{1,300}: ")


def _bounded(call) -> None:
    """``call()`` returns or raises one line naming the field (the errors the CLI prints
    as one line), within the time bound."""
    import argparse

    started = time.perf_counter()
    try:
        call()
    except (ValueError, TypeError, FileNotFoundError, argparse.ArgumentTypeError) as exc:
        text = str(exc)
        assert "\n" not in text and len(text) < 600 and NAMED.match(text), text[:700]
    assert time.perf_counter() - started < TIME_BOUND_S


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.one_of(_text, _yamlish), suffix=st.sampled_from([".yaml", ".toml"]))
def test_random_scenario_files_give_a_scenario_or_one_line(tmp_path, text, suffix):
    path = tmp_path / f"s{suffix}"
    path.write_text(text)
    _bounded(lambda: scenarios.parse(str(path)))


@settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.one_of(_text, _yamlish), which=st.integers(0, 4))
def test_random_config_files_give_a_value_or_one_line(tmp_path, text, which):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    what, call = loaders(tmp_path)[which]
    _bounded(lambda: call(path))


_run_yaml = st.fixed_dictionaries({}, optional={
    "algo": st.sampled_from(["ppo", "sac", "x", 3]), "scenario": st.sampled_from(["SS", "k=450,phi=-20", "", "k=1e9,phi=0", 5]),
    "steps": st.one_of(st.integers(-5, 10**30), st.floats(), st.text(max_size=5)),
    "seed": st.one_of(st.integers(-5, 10**30), st.none()), "backend": st.sampled_from(["jax", "sb3", "tf"]),
    "hyperparameters": st.one_of(st.dictionaries(st.sampled_from(["gamma", "net_arch", "nope"]),
                                                 st.one_of(st.floats(), st.integers(), st.lists(st.integers(), max_size=3)),
                                                 max_size=2), st.integers()),
    "task": st.one_of(st.dictionaries(st.sampled_from(["horizon", "reward", "bad"]), st.one_of(st.integers(), st.text(max_size=4)),
                                      max_size=2), st.none())})


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(run=_run_yaml, result=st.one_of(st.none(), st.lists(st.integers(), max_size=2),
                                       st.dictionaries(st.sampled_from(["steps", "algo", "seed"]),
                                                       st.one_of(st.integers(), st.text(max_size=3), st.none()), max_size=3)),
       damage=st.sampled_from(["none", "truncate", "nan", "sigmoid", "shape", "drop"]))
def test_random_run_folders_give_a_policy_or_one_line(tmp_path, run, result, damage):
    import yaml

    from flexdisassembly.agents import load_run_policy
    from trust_runs import fake_run

    folder = fake_run(tmp_path / "run", weights="random")
    (folder / "run.yaml").write_text(yaml.safe_dump({**yaml.safe_load((folder / "run.yaml").read_text()), **run}))
    (folder / "result.json").write_text(json.dumps(result))
    with np.load(folder / "policy.npz") as f:
        arrays = {k: f[k] for k in f.files}
    if damage == "nan":
        arrays["obs_var"] = np.full(5, np.nan)
    elif damage == "sigmoid":
        arrays["activation"] = np.asarray("sigmoid")
    elif damage == "shape":
        arrays["actor/1/w"] = np.zeros((2, 3))
    elif damage == "drop":
        del arrays["squash"]
    np.savez(folder / "policy.npz", **arrays)
    if damage == "truncate":
        data = (folder / "policy.npz").read_bytes()
        (folder / "policy.npz").write_bytes(data[: len(data) // 3])
    _bounded(lambda: load_run_policy(folder)(np.zeros((1, 5), np.float32)))


@settings(max_examples=80, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(blob=st.binary(max_size=400), prefix=st.sampled_from([b"", b"PK\x03\x04", b"\x93NUMPY"]))
def test_random_policy_bytes_give_one_line(tmp_path, blob, prefix):
    from flexdisassembly.agents.policy_file import PolicyFileError, read_policy

    path = tmp_path / "policy.npz"
    path.write_bytes(prefix + blob)
    with pytest.raises(PolicyFileError) as err:
        read_policy(path)
    assert "\n" not in str(err.value)


def test_a_long_value_is_shown_briefly_in_the_error(tmp_path):
    """No repr() of an unbounded value in an error line (a file's value can be long)."""
    import argparse

    from flexdisassembly.cli.main import build_parser
    from flexdisassembly.cli.cmd_reproduce import build_protocol
    from flexdisassembly.planning.door_files import load_door

    (tmp_path / "s.yaml").write_text("k: [" + "1, " * 5_000 + "1]\nphi: 0\n")
    (tmp_path / "c.yaml").write_text("net_arch: [" + "0, " * 5_000 + "0]\n")
    (tmp_path / "d.yaml").write_text("process: {force_limit: [" + "1, " * 5_000 + "1]}\n")
    def reproduce_config(p: str) -> None:  # --config's keys are checked once, by build_protocol
        build_protocol(build_parser().parse_args(["reproduce", "table2", "--backend", "jax", "--config", f"ppo={p}",
                                                  "--out", str(tmp_path / "o")]))

    for call, path in ((scenarios.parse, "s.yaml"), (reproduce_config, "c.yaml"), (load_door, "d.yaml")):
        with pytest.raises((ValueError, argparse.ArgumentTypeError)) as err:
            call(str(tmp_path / path))
        assert len(str(err.value)) < 300 and "..." in str(err.value), str(err.value)[:400]


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(run_text=st.one_of(_yamlish, st.sampled_from(["", "algo: ppo\nbackend: jax\n", "- 1\n", "algo: ppo\nsteps: -1\n"])),
       result_text=st.sampled_from(["", "null", "[]", "{}", '{"steps": 1}', "{", '{"seed": true}']),
       policy=st.sampled_from(["good", "missing", "garbage", "nan"]))
def test_evaluate_on_random_run_folders_is_a_table_or_one_line(tmp_path, run_text, result_text, policy):
    """End to end: `flexdis evaluate` of a random folder exits 0 or 2 with one stderr line."""
    import contextlib
    import io
    import shutil

    from trust_runs import fake_run

    folder = tmp_path / "run"
    shutil.rmtree(folder, ignore_errors=True)
    fake_run(folder, weights="random")
    if run_text != "algo: ppo\nbackend: jax\n":
        (folder / "run.yaml").write_text(run_text)
    (folder / "result.json").write_text(result_text)
    if policy == "missing":
        (folder / "policy.npz").unlink()
    elif policy == "garbage":
        (folder / "policy.npz").write_bytes(b"PK\x03\x04garbage")
    elif policy == "nan":
        with np.load(folder / "policy.npz") as f:
            arrays = {k: f[k] for k in f.files}
        arrays["actor/0/b"] = np.full_like(arrays["actor/0/b"], np.nan)
        np.savez(folder / "policy.npz", **arrays)
    out, err = io.StringIO(), io.StringIO()
    started = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli(["evaluate", str(folder), "--episodes", "1"])
        except SystemExit as exc:
            rc = exc.code
    lines = err.getvalue().strip().splitlines()
    assert time.perf_counter() - started < TIME_BOUND_S * 2
    assert "Traceback" not in err.getvalue()
    assert (rc == 0 and not lines) or (rc == 2 and len(lines) == 1), (rc, lines)

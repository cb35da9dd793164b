"""A scenario is parsed once and carried as one canonical text (issue 13, part 2)."""

import json

import pytest
import yaml

from flexdisassembly import scenarios
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.cli import cmd_train
from flexdisassembly.cli.main import build_parser, main
from flexdisassembly.scenarios import Range, Scenario

CASES = [
    "S", "SS", "O", "UO", "OU", "uu", "k=450,phi=-20", "k=200:700,phi=-30:30", " k = 1e3 , phi = 60 ",
    "k=U,phi=O", "phi=-90:90,k=10:20", "k=200,phi=0", "k=123.4567:123.4568,phi=-0.1:0.3", "k=1e-3,phi=-0",
]


@pytest.mark.parametrize("text", CASES)
def test_canonical_text_round_trips(text):
    s = scenarios.parse(text)
    c = s.canonical()
    assert scenarios.parse(c) == s
    assert scenarios.parse(c).canonical() == c  # a fixed point: one text per scenario
    assert "=" in c or c in {a + b for a in "SOU" for b in "SOU"}


def test_equal_scenarios_have_one_text_and_the_name_is_only_a_label():
    assert scenarios.parse("S") == scenarios.parse("k=200,phi=0") == scenarios.parse("k=S,phi=S")
    assert {scenarios.canonical(t) for t in ("S", "ss", "k=200,phi=0", "k=S,phi=S")} == {"SS"}
    assert scenarios.canonical("k=U,phi=O") == "UO"
    assert scenarios.parse("k=450,phi=-20") != scenarios.parse("k=450,phi=-21")
    # one text for files and keys, one for people; no other text form
    assert scenarios.parse("k=200,phi=0").canonical() == "SS"
    assert scenarios.parse("k=200,phi=0").describe() == "k=200,phi=0: k 200 N/m, phi 0 deg"
    assert not hasattr(scenarios.Scenario, "text")


def test_canonical_keeps_every_digit():
    # "%g" alone would print both as 123.457 and merge two scenarios into one text
    a, b = Scenario(Range(123.4567, 123.4567), Range(0, 0)), Scenario(Range(123.4568, 123.4568), Range(0, 0))
    assert a.canonical() != b.canonical()
    assert scenarios.parse(a.canonical()) == a and scenarios.parse(b.canonical()) == b


@pytest.mark.parametrize("stem", ["wide", "wide2", "SS", "oo"])
def test_a_scenario_file_resolves_by_its_values_not_its_name(tmp_path, stem):
    """Bug: a file named wide.yaml failed with "unknown preset 'wide'" (its stem, all
    letters, was taken for preset letters) while wide2.yaml trained."""
    f = tmp_path / f"{stem}.yaml"
    f.write_text("k: [200, 700]\nphi: [-30, 30]\n")
    args = build_parser().parse_args(["train", "--algo", "ppo", "--scenario", str(f), "--out", str(tmp_path / "run")])
    assert isinstance(args.scenario, Scenario) and args.scenario.name == stem
    rc = cmd_train.resolve(args)
    assert rc.scenario.canonical() == "OO"  # the values are preset O's: the canonical text, whatever the file's name
    assert rc.scenario is args.scenario  # the parsed object travels on, not parsed again
    assert rc.to_dict()["scenario"] == "OO"
    f.write_text("k: [250, 700]\nphi: [-30, 30]\n")  # not a preset: the values text
    rc = cmd_train.resolve(build_parser().parse_args(["train", "--algo", "ppo", "--scenario", str(f), "--out", "x"]))
    assert rc.to_dict()["scenario"] == "k=250:700,phi=-30:30"
    assert RunConfig(**rc.to_dict()) == rc


def test_run_yaml_stores_the_canonical_text_and_reads_back(tmp_path):
    for given in ("S", "k=200,phi=0", scenarios.parse("k=200,phi=0")):
        rc = RunConfig(algo="ppo", scenario=given, steps=10)
        rc.save(tmp_path)
        assert yaml.safe_load((tmp_path / "run.yaml").read_text())["scenario"] == "SS"
        again = RunConfig.load(tmp_path)
        assert again == rc and again.same_run(rc) and again.scenario == scenarios.parse("S")
    # an old run.yaml that spelled a preset out is still the same run
    (tmp_path / "run.yaml").write_text(yaml.safe_dump({**rc.to_dict(), "scenario": "k=200,phi=0"}))
    assert RunConfig.load(tmp_path).same_run(rc)


def test_a_replaced_scenario_is_parsed_afresh():
    import dataclasses

    rc = RunConfig(algo="ppo", scenario="SS", steps=10)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rc.scenario = "UO"  # a run config is parsed once: it does not change after
    assert dataclasses.replace(rc, scenario="UO").scenario == scenarios.parse("UO")


def test_train_a_file_named_wide_yaml_end_to_end(tmp_path, capsys):
    """`flexdis train --scenario wide.yaml` trains (a tiny SB3 run) and the run folder
    names the scenario by its canonical text; the same command again finds it finished."""
    pytest.importorskip("stable_baselines3")
    f = tmp_path / "wide.yaml"
    f.write_text("k: [300, 900]\nphi: [-45, 45]\n")
    argv = ["train", "--algo", "ppo", "--scenario", str(f), "--steps", "64", "--out", str(tmp_path / "run"),
            "--set", "n_envs=1", "--set", "n_steps=64", "--set", "batch_size=32", "--set", "n_epochs=1", "--quiet"]
    assert main(argv) == 0
    out = capsys.readouterr()
    assert "unknown preset" not in out.err
    assert "on k=300:900,phi=-45:45 for 64 steps" in out.out
    assert yaml.safe_load((tmp_path / "run" / "run.yaml").read_text())["scenario"] == "k=300:900,phi=-45:45"
    assert json.loads((tmp_path / "run" / "result.json").read_text())["steps"] >= 64
    assert main(argv) == 0  # same run: the guard accepts it, nothing is retrained

"""The admitted directions (|phi| <= 90 deg) and the named scenario sets."""

import pytest

from flexdisassembly import scenarios
from flexdisassembly.cli.main import build_parser, main
from flexdisassembly.scenarios import SCENARIO_SETS, ScenarioError

HELDOUT = ("k=10,phi=0", "k=50,phi=-60", "k=150,phi=75", "k=300,phi=-90", "k=600,phi=90",
           "k=800,phi=45", "k=1200,phi=-45", "k=1500,phi=-85", "k=1500,phi=10")


@pytest.mark.parametrize("text", ["k=200,phi=90", "k=200,phi=-90", "k=10:1500,phi=-90:90", "k=5,phi=89.9"])
def test_phi_edges_are_admitted(text):
    s = scenarios.parse(text)
    assert -90 <= s.phi_deg.lo <= s.phi_deg.hi <= 90


@pytest.mark.parametrize(
    "spec, shown",
    [
        ("k=200,phi=170", "170 is out of range"),
        ("k=200,phi=-90.5", "-90.5 is out of range"),
        ("k=200,phi=-100:30", "-100 (the lo end of range -100:30) is out of range"),
        ("k=200,phi=0:120", "120 (the hi end of range 0:120) is out of range"),
        ({"k": 200, "phi": [-30, 95]}, "95 (the hi end of range -30:95) is out of range"),
    ],
)
def test_phi_outside_admitted_range_is_refused(spec, shown):
    with pytest.raises(ScenarioError) as info:
        scenarios.parse(spec)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("phi: " + shown)
    assert msg.endswith("allowed: phi in [-90, 90] (deg, the half-space in front of the door)")


def test_sets_are_the_contract():
    assert SCENARIO_SETS["table2"] == ("SS", "OO", "UO", "OU", "UU")
    assert SCENARIO_SETS["heldout"] == HELDOUT
    held = scenarios.expand("heldout")
    assert [s.canonical() for s in held] == list(HELDOUT)
    assert all(s.k.fixed and s.phi_deg.fixed for s in held)
    # outside the OO training range, each one
    oo = scenarios.preset("OO")
    assert not any(bool(oo.k.contains(s.k.lo)) and bool(oo.phi_deg.contains(s.phi_deg.lo)) for s in held)
    assert [s.name for s in scenarios.expand(" Table2 ")] == ["SS", "OO", "UO", "OU", "UU"]
    assert [s.name for s in scenarios.expand("OU")] == ["OU"]
    with pytest.raises(ScenarioError, match="unknown preset 'heldot'"):
        scenarios.expand("heldot")
    with pytest.raises(ScenarioError, match=r"^scenario: 'heldout' is a scenario set \(9 scenarios\); allowed here: one"):
        scenarios.parse("heldout")  # where one scenario is expected (train --scenario)


def test_cli_expands_set_names():
    p = build_parser()
    a = p.parse_args(["evaluate", "some_run", "--test", "heldout", "--test", "SS"])
    assert [s.canonical() for s in a.test[:-1]] == list(HELDOUT) and a.test[-1].name == "SS"
    b = p.parse_args(["baseline", "force_feedback", "--scenario", "table2"])
    assert [s.name for s in b.scenario] == ["SS", "OO", "UO", "OU", "UU"]
    assert p.parse_args(["evaluate", "some_run"]).test is None


def test_cli_rejects_bad_direction(capsys):
    with pytest.raises(SystemExit):
        main(["baseline", "force_feedback", "--scenario", "k=10,phi=170"])
    assert "phi: 170 is out of range; allowed: phi in [-90, 90]" in capsys.readouterr().err


def test_baseline_runs_a_set_and_scenarios_lists_sets(tmp_path, capsys):
    out = tmp_path / "ff.json"
    assert main(["baseline", "force_feedback", "--scenario", "heldout", "--episodes", "4", "--json", str(out)]) == 0
    import json

    res = json.loads(out.read_text())["scenarios"]
    assert list(res) == list(HELDOUT)
    assert all(m["success_rate"] == 1.0 for m in res.values())  # force_feedback on the edges too
    capsys.readouterr()
    assert main(["scenarios"]) == 0
    text = capsys.readouterr().out
    assert "heldout" in text and "table2" in text and "k=300,phi=-90" in text

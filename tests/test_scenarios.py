import numpy as np
import pytest

from flexdisassembly import scenarios
from flexdisassembly.scenarios import Range, Scenario, ScenarioError


@pytest.mark.parametrize(
    "text, k, phi",
    [
        ("S", (200, 200), (0, 0)),
        ("SS", (200, 200), (0, 0)),
        ("O", (200, 700), (-30, 30)),
        ("U", (1000, 1000), (60, 60)),
        ("UO", (1000, 1000), (-30, 30)),
        ("OU", (200, 700), (60, 60)),
        ("uu", (1000, 1000), (60, 60)),
        ("k=450,phi=-20", (450, 450), (-20, -20)),
        ("k=200:700,phi=-30:30", (200, 700), (-30, 30)),
        (" k = 1e3 , phi = 60 ", (1000, 1000), (60, 60)),
        ("k=U,phi=O", (1000, 1000), (-30, 30)),
        ("phi=-90:90,k=10:20", (10, 20), (-90, 90)),
    ],
)
def test_parse_text_forms(text, k, phi):
    s = scenarios.parse(text)
    assert (s.k.lo, s.k.hi) == k
    assert (s.phi_deg.lo, s.phi_deg.hi) == phi


def test_canonical_text_round_trips():
    for s in scenarios.presets() + [scenarios.parse("k=12.5:99,phi=-3:4.25")]:
        again = scenarios.parse(s.canonical())
        assert (again.k, again.phi_deg) == (s.k, s.phi_deg)


@pytest.mark.parametrize(
    "text, field, allowed",
    [
        ("k=0,phi=0", "k", "k in (0, 1500] (N/m)"),
        ("k=-5,phi=0", "k", "k in (0, 1500] (N/m)"),
        ("k=1e300,phi=0", "k", "k in (0, 1500] (N/m)"),
        ("k=-5", "k", "k in (0, 1500] (N/m)"),
        ("k=700:200,phi=0", "k", "lo <= hi"),
        ("k=200,phi=200", "phi", "[-90, 90]"),
        ("k=200,phi=10:-10", "phi", "lo <= hi"),
        ("X", "scenario", "S, O, U"),
        ("SOU", "scenario", "S, O, U"),
        ("k=200,phy=0", "scenario", "allowed keys: k, phi"),
        ("k=200", "scenario", "missing key 'phi'"),
        ("k=abc,phi=0", "k", "a number, lo:hi"),
        ("k=200,k=300,phi=0", "scenario", "twice"),
        ("k=nan,phi=0", "k", "a number"),
    ],
)
def test_invalid_input_names_field_value_and_allowed(text, field, allowed):
    with pytest.raises(ScenarioError) as info:
        scenarios.parse(text)
    msg = str(info.value)
    assert msg.startswith(field + ":")
    assert allowed in msg


def test_files_yaml_and_toml(tmp_path):
    (tmp_path / "seal.yaml").write_text("k: [300, 400]\nphi: -10\nname: corner\n")
    (tmp_path / "cable.toml").write_text('k = "U"\nphi = "-30:30"\n')
    (tmp_path / "typo.yaml").write_text("k: 300\nphi: 0\nkk: 1\n")
    s = scenarios.parse(str(tmp_path / "seal.yaml"))
    assert (s.k.lo, s.k.hi, s.phi_deg.lo, s.name) == (300, 400, -10, "corner")
    t = scenarios.parse(str(tmp_path / "cable.toml"))
    assert (t.k.lo, t.phi_deg.lo, t.phi_deg.hi, t.name) == (1000, -30, 30, "cable")
    with pytest.raises(ScenarioError, match="unknown key 'kk'"):
        scenarios.parse(str(tmp_path / "typo.yaml"))
    with pytest.raises(ScenarioError, match="does not exist"):
        scenarios.parse(str(tmp_path / "missing.yaml"))


def test_sampling_stays_in_range():
    s = scenarios.parse("OO")
    u = np.random.default_rng(0).random((2, 100_000))
    k, phi = s.sample(u[0], u[1])
    assert k.min() >= 200 and k.max() <= 700
    assert phi.min() >= -30 and phi.max() <= 30
    assert k.std() > 100  # actually spread over the range


def test_scenario_object_validates():
    with pytest.raises(ScenarioError, match="^k:"):
        Scenario(Range(0, 1), Range(0, 0))
    assert Scenario(Range(5, 5), Range(1, 2)).name == "k=5,phi=1:2"

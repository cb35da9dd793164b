"""Property-based tests of the CLI boundary (issue 21): random values of every numeric
option, random scenario texts and random small runs get a one-line error naming the
field, or a valid run, within a time bound; never a traceback, a hang or a silently
accepted value outside the documented range."""

from __future__ import annotations

import contextlib
import io
import math
import os

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from flexdisassembly import scenarios  # noqa: E402
from flexdisassembly.cli.options import task_settings  # noqa: E402
from flexdisassembly.cli.main import build_parser, main  # noqa: E402
from flexdisassembly.task import TaskConfig  # noqa: E402
from flexdisassembly.validation import EPISODES_MAX, HORIZON_MAX, SEED_MAX, SEEDS_MAX, STEPS_MAX  # noqa: E402

INT_MAX = 2**31 - 1
#: (argv before the option, option, lowest, highest): the documented range of each.
INT_OPTIONS = [
    (["baseline", "ideal"], "--episodes", 1, EPISODES_MAX), (["baseline", "ideal"], "--seed", 0, SEED_MAX),
    (["baseline", "ideal"], "--horizon", 1, HORIZON_MAX), (["evaluate", "RUN"], "--episodes", 1, EPISODES_MAX),
    (["evaluate", "RUN"], "--seed", 0, SEED_MAX), (["train", "--out", "r"], "--steps", 1, STEPS_MAX),
    (["train", "--out", "r"], "--seed", 0, SEED_MAX), (["train", "--out", "r"], "--checkpoint-every", 1, STEPS_MAX),
    (["render", "ideal", "--out", "a.gif"], "--width", 16, 4096), (["render", "ideal", "--out", "a.gif"], "--height", 16, 4096),
    (["render", "ideal", "--out", "a.gif"], "--substeps", 1, 10), (["render", "ideal", "--out", "a.gif"], "--seed", 0, SEED_MAX),
    (["reproduce", "table2", "--out", "r"], "--seeds", 1, SEEDS_MAX), (["reproduce", "table2", "--out", "r"], "--steps", 1, STEPS_MAX),
    (["reproduce", "table2", "--out", "r"], "--episodes", 1, EPISODES_MAX),
    (["tune", "--algo", "ppo", "--scenario", "SS", "--trials", "1"], "--steps", 1, STEPS_MAX),
    (["tune", "--algo", "ppo", "--scenario", "SS", "--steps", "64"], "--trials", 1, INT_MAX),
    (["bench", "training", "--algo", "ppo"], "--seeds", 1, SEEDS_MAX), (["bench", "training", "--algo", "ppo"], "--steps", 1, STEPS_MAX),
    (["bench", "training", "--algo", "ppo"], "--episodes", 1, EPISODES_MAX),
    (["disassemble", "--local-planner", "ideal"], "--width", 16, 4096),
]
NUMBER_TEXT = st.one_of(
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["", " ", "abc", "0x10", "1_000", "1e3", "--", "nan", "-inf", "٣"]),
)


def parse(argv: list[str]):
    """``(namespace, "")`` or ``(None, the error lines)``: argparse's verdict."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            return build_parser().parse_args(argv), ""
        except SystemExit as exc:
            assert exc.code == 2
    return None, err.getvalue()


def assert_one_line_naming(text: str, option: str) -> None:
    lines = [line for line in text.strip().splitlines() if "error:" in line]
    assert len(lines) == 1 and "Traceback" not in text, text
    assert option in lines[0], text


@settings(max_examples=30, deadline=2000)
@given(case=st.sampled_from(INT_OPTIONS), value=NUMBER_TEXT)
def test_integer_options_are_in_range_or_one_line(case, value):
    before, option, lo, hi = case
    args, err = parse([*before, option, value])
    if args is None:
        assert_one_line_naming(err, option)
    else:
        parsed = getattr(args, option.lstrip("-").replace("-", "_"))
        assert isinstance(parsed, int) and lo <= parsed <= hi, (value, parsed)


@settings(max_examples=60, deadline=2000)
@given(option=st.sampled_from(["--force-noise", "--force-limit", "--horizon"]), value=NUMBER_TEXT)
def test_task_options_build_a_valid_task_or_one_line(option, value):
    args, err = parse(["baseline", "ideal", option, value])
    if args is None:
        return assert_one_line_naming(err, option)
    try:
        cfg = TaskConfig(**task_settings(args))
    except ValueError as exc:  # refused by the task, naming the setting
        assert str(exc).split(":")[0] in ("force_noise_std", "force_limit", "horizon") and "\n" not in str(exc)
        return
    for v in (cfg.force_noise_std, cfg.force_limit or 1.0):
        assert math.isfinite(v) and v >= 0
    assert 1 <= cfg.horizon <= HORIZON_MAX


SCENARIO_TEXT = st.text(alphabet="kphi=:,.-+0123456789eEnfaSOU ", max_size=24)


@settings(max_examples=200, deadline=500)
@given(text=SCENARIO_TEXT)
def test_scenario_texts_parse_into_the_admitted_ranges_or_name_the_field(text):
    try:
        s = scenarios.parse(text)
    except scenarios.ScenarioError as exc:
        msg = str(exc)
        assert msg.split(":")[0] in ("k", "phi", "scenario") and "\n" not in msg, msg
        return
    assert 0 < s.k.lo <= s.k.hi <= scenarios.K_MAX
    assert -scenarios.PHI_LIMIT_DEG <= s.phi_deg.lo <= s.phi_deg.hi <= scenarios.PHI_LIMIT_DEG


@settings(max_examples=12, deadline=20000, suppress_health_check=[HealthCheck.too_slow])
@given(episodes=st.one_of(st.integers(1, 3).map(str), NUMBER_TEXT), horizon=st.one_of(st.integers(1, 60).map(str), NUMBER_TEXT),
       seed=st.one_of(st.integers(0, SEED_MAX).map(str), NUMBER_TEXT),
       limit=st.one_of(st.floats(1.0, 2000.0).map(repr), NUMBER_TEXT))
def test_small_baseline_runs_finish_or_refuse_in_one_line(episodes, horizon, seed, limit, tmp_path_factory):
    args, _ = parse(["baseline", "ideal", "--episodes", episodes])
    if args is not None and args.episodes > 3:
        return  # a valid but long evaluation: the option test above covers its range
    argv = ["baseline", "ideal", "--scenario", "OO", "--episodes", episodes, "--horizon", horizon, "--seed", seed,
            "--force-limit", limit]
    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("run"))
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(argv)
            except SystemExit as exc:
                rc = exc.code
    finally:
        os.chdir(cwd)
    assert "Traceback" not in err.getvalue()
    if rc == 0:
        assert "success_rate" in out.getvalue()
    else:
        lines = err.getvalue().strip().splitlines()  # argparse's usage lines may come first
        assert rc == 2 and "error:" in lines[-1] and sum("error:" in line for line in lines) == 1, err.getvalue()

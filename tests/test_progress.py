"""Progress output: status lines in a log, a bar on a terminal, silence with --quiet;
both training backends report, JAX runs write TensorBoard scalars."""

from __future__ import annotations

import io
import re

import pytest

from flexdisassembly import progress
from flexdisassembly.progress import Progress

LINE = re.compile(r"^train ppo OO: [\d,]+/[\d,]+ steps \(\d+%\), [\d,.]+ steps/s(, training success [\d.]+)?, (ETA|took) \S+$")


def test_status_lines_in_a_log(monkeypatch):
    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    out = io.StringIO()
    p = Progress("fit", 1000, stream=out, every_s=0.0)
    p.update(250, training_success=0.5)
    p.update(1000, training_success=0.75)
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 2  # no duplicate final line
    assert lines[0].startswith("fit: 250/1,000 steps (25%), ") and "training success 0.50" in lines[0] and "ETA" in lines[0]
    assert "steps/s" in lines[0]
    assert "took" in lines[1]


def test_lines_are_periodic(monkeypatch):
    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    out = io.StringIO()
    p = Progress("fit", 100, stream=out, every_s=3600.0)
    for i in range(1, 100):
        p.update(i)
    assert out.getvalue() == ""  # not a line per update
    p.update(100)
    p.close()
    assert out.getvalue().count("\n") == 1


def test_quiet_silences_and_is_inherited(monkeypatch):
    progress.set_quiet(True)
    try:
        import os

        assert os.environ[progress.QUIET_ENV] == "1"  # worker processes inherit it
        out = io.StringIO()
        with Progress("fit", 10, stream=out, every_s=0.0) as p:
            p.update(10)
        progress.say("hello", stream=out)
        assert out.getvalue() == ""
    finally:
        progress.set_quiet(False)


def test_a_bar_on_a_terminal(monkeypatch):
    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    out = io.StringIO()
    with Progress("fit", 10, stream=out, tty=True) as p:
        p.update(5, training_success=0.2)
        p.update(10)
    text = out.getvalue()
    assert "fit" in text and "10/10" in text and "━" in text  # rich's bar, not status lines
    assert "steps (" not in text and "training success 0.20" in text


def test_bad_interval_is_one_clear_error(monkeypatch):
    monkeypatch.setenv(progress.EVERY_ENV, "soon")
    with pytest.raises(ValueError, match="FLEXDIS_PROGRESS_EVERY: 'soon' is not a number"):
        Progress("fit", 1, stream=io.StringIO())


def test_sb3_training_reports_in_a_log(monkeypatch, capsys, tmp_path):
    pytest.importorskip("stable_baselines3")
    from flexdisassembly.cli.main import main

    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    monkeypatch.setenv(progress.EVERY_ENV, "0")
    assert main(["train", "--algo", "ppo", "--scenario", "OO", "--steps", "2048", "--set", "n_steps=64",
                 "--out", str(tmp_path / "r")]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("train ppo OO:")]
    assert len(lines) >= 2 and all(LINE.match(ln) for ln in lines), lines[:3]
    assert lines[-1].startswith("train ppo OO: 2,048/2,048 steps (100%)") and "training success" in lines[-1]
    # --quiet: nothing but the command's first and last line
    assert main(["train", "--algo", "ppo", "--scenario", "OO", "--steps", "2048", "--set", "n_steps=64",
                 "--out", str(tmp_path / "q"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and len(captured.out.strip().splitlines()) == 2


def test_jax_training_reports_and_writes_tensorboard(monkeypatch, capsys, tmp_path):
    pytest.importorskip("jax")
    pytest.importorskip("tensorboardX")
    event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    from flexdisassembly.cli.main import main

    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    monkeypatch.setenv(progress.EVERY_ENV, "0")
    out = tmp_path / "r"
    assert main(["train", "--algo", "ppo", "--backend", "jax", "--scenario", "OO", "--steps", "4096",
                 "--out", str(out)]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("train ppo OO:")]
    assert len(lines) >= 2 and all(LINE.match(ln) for ln in lines), lines
    acc = event_accumulator.EventAccumulator(str(out / "tb" / "run_1"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"rollout/ep_rew_mean", "rollout/success_rate", "time/fps"} <= tags
    sr = [e.value for e in acc.Scalars("rollout/success_rate")]
    assert all(0.0 <= v <= 1.0 for v in sr) and acc.Scalars("time/fps")[-1].step == 4096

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
    assert "steps (" not in text and "success 0.20" in text


def test_bad_interval_is_one_clear_error(monkeypatch):
    monkeypatch.setenv(progress.EVERY_ENV, "soon")
    with pytest.raises(ValueError, match="FLEXDIS_PROGRESS_EVERY: 'soon' is not a number"):
        Progress("fit", 1, stream=io.StringIO())


def test_sb3_training_reports_in_a_log(monkeypatch, capsys, tmp_path):
    pytest.importorskip("stable_baselines3")
    from flexdisassembly.cli.main import main

    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    monkeypatch.setenv(progress.EVERY_ENV, "0")
    assert main(["train", "--algo", "ppo", "--backend", "sb3", "--scenario", "OO", "--steps", "2048", "--set", "n_steps=64",
                 "--out", str(tmp_path / "r")]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("train ppo OO:")]
    assert len(lines) >= 2 and all(LINE.match(ln) for ln in lines), lines[:3]
    assert lines[-1].startswith("train ppo OO: 2,048/2,048 steps (100%)") and "training success" in lines[-1]
    # --quiet: nothing but the command's first and last line
    assert main(["train", "--algo", "ppo", "--backend", "sb3", "--scenario", "OO", "--steps", "2048", "--set", "n_steps=64",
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
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("train ppo OO:")]
    # the compile phase is announced (with the last compile's time once there is one), then status lines
    assert err[0].startswith("train ppo OO: compiling the training program for 1 seed, "), err
    assert err[1].startswith("train ppo OO: compiled in "), err
    lines = err[2:]
    assert len(lines) >= 2 and all(LINE.match(ln) for ln in lines), lines
    acc = event_accumulator.EventAccumulator(str(out / "tb" / "run_1"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"rollout/ep_rew_mean", "rollout/success_rate", "time/fps"} <= tags
    sr = [e.value for e in acc.Scalars("rollout/success_rate")]
    assert all(0.0 <= v <= 1.0 for v in sr) and acc.Scalars("time/fps")[-1].step == 4096


WORKER = """
import sys, time
from flexdisassembly.progress import Progress
p = Progress("train w" + sys.argv[1], 10**6, stream=sys.stdout, tty=False, every_s=1.0)
t0 = time.time()
while time.time() - t0 < 3.2:
    p.advance(1000)
    time.sleep(0.01)
"""


def test_one_status_line_per_interval_whatever_the_number_of_processes(tmp_path, monkeypatch):
    import os
    import subprocess
    import sys

    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    monkeypatch.delenv(progress.SLOTS_ENV, raising=False)
    monkeypatch.delenv(progress.NESTED_ENV, raising=False)

    def lines(shared: bool) -> int:
        env = dict(os.environ, **({progress.SLOTS_ENV: str(tmp_path / "slots")} if shared else {}))
        (tmp_path / "slots").mkdir(exist_ok=True)
        procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(i)], stdout=subprocess.PIPE, text=True, env=env)
                 for i in range(4)]
        return sum(len(p.communicate(timeout=60)[0].splitlines()) for p in procs)

    alone, shared = lines(False), lines(True)
    assert alone >= 8  # four workers, each a line a second
    assert 2 <= shared <= 5  # about one a second for all four (3.2 s, the slots are wall-clock seconds)


def test_several_seeds_count_per_seed_and_label_the_aggregate_rate(monkeypatch):
    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    out = io.StringIO()
    p = Progress("train ppo OO (5 seeds)", 1000, unit="steps per seed", rate_scale=5,
                 rate_label="env steps/s (aggregate, 5 seeds)", stream=out, every_s=0.0)
    p.update(500)
    p.close()
    first = out.getvalue().splitlines()[0]
    assert first.startswith("train ppo OO (5 seeds): 500/1,000 steps per seed (50%), ")
    assert "env steps/s (aggregate, 5 seeds)" in first


def test_nested_reporters_draw_no_bar_and_print_no_final_line(monkeypatch):
    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    out, term = io.StringIO(), io.StringIO()
    with progress.nested():
        with Progress("job", 10, stream=out, every_s=3600.0) as p:
            p.update(10)
        with Progress("job", 10, stream=term, tty=True) as p:
            p.update(10)
    assert out.getvalue() == "" and term.getvalue() == ""
    assert not progress.is_nested()


def test_compile_estimate_is_the_last_compile_time(tmp_path, monkeypatch):
    from flexdisassembly.agents.jax_backend import compile_cache

    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jax" / "cpu-x"))
    assert compile_cache.last_compile_s("ppo-2seeds-8iters") is None
    compile_cache.record_compile_s("ppo-2seeds-8iters", 6.81)
    assert compile_cache.last_compile_s("ppo-2seeds-8iters") == 6.81


def test_disassemble_reports_each_point_with_rate_and_time_left(monkeypatch, capsys, tmp_path):
    pytest.importorskip("mujoco")
    from flexdisassembly.cli.main import main

    monkeypatch.delenv(progress.QUIET_ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    assert main(["disassemble", "--door", "small", "--local-planner", "ideal"]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("small door, analytic seal, ideal: ")]
    assert len(lines) >= 2, lines  # one per grasp point
    point = re.compile(r"^small door, analytic seal, ideal: \d+/\d+ points \(\d+%\), ([\d.,]+ points/s|[\d,]+ s each), "
                       r"last point \d+ \w+.*, (ETA|took) \S+$")
    assert all(point.match(ln) for ln in lines), lines
    assert "ETA" in lines[0] and "took" in lines[-1]

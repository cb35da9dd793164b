"""Every long command once on a pseudo-terminal (80 columns): it exits 0 and draws its
progress bar, the bar fits, and its last frame is a finished count (``n/n``). A
progress-bar bug (a bar drawn only on a terminal, as ``disassemble --shield``'s was, or
another writer's line on the bar's) fails here, where tests that capture the output
cannot see it. Tiny budgets: each command runs a few seconds of work."""

from __future__ import annotations

import fcntl
import importlib.util
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
import time

import pytest

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b\][^\x07]*\x07")
COLUMNS = 80
TABLE = re.compile("[┏┳┓┡╇┩└┴┘│┃╺━╸]{3,}[┳╇┴┃│]")  # a results table's rules, not a bar


def run_on_a_terminal(args: list[str], cwd, timeout: float = 240.0) -> tuple[int, str]:
    """``flexdis ARGS`` with stdin, stdout and stderr on a fresh pty of 80x24; returns the
    exit status and everything written, escape sequences removed."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, COLUMNS, 0, 0))
    # A user's shell, not this process's environment (JAX, once imported by an earlier test, sets
    # TF_CPP_MIN_LOG_LEVEL=1 here; compile_cache raises an inherited 1 to 3, tested in test_compile_cache).
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES", "FLEXDIS_QUIET", "TF_CPP_MIN_LOG_LEVEL",
                                                            "FLEXDIS_PROGRESS_SLOTS", "FLEXDIS_PROGRESS_NESTED")}
    env.update(TERM="xterm-256color", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.Popen([sys.executable, "-m", "flexdisassembly.cli.main", *args], stdin=slave, stdout=slave,
                            stderr=slave, cwd=cwd, env=env, close_fds=True)
    os.close(slave)
    chunks, deadline = [], time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 1.0)
            if ready:
                try:
                    data = os.read(master, 65536)
                except OSError:  # EIO: every writer closed the terminal
                    break
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
        else:
            proc.kill()
            pytest.fail(f"flexdis {' '.join(args)} ran past {timeout:.0f} s on a terminal")
        rc = proc.wait(30)
    finally:
        os.close(master)
    return rc, ANSI.sub("", b"".join(chunks).decode("utf-8", "replace"))


COUNT = re.compile(r"━ (\d+(?:\.\d+)?k?)/(\d+(?:\.\d+)?k?)\b")


def bar_frames(text: str) -> list[str]:
    """Every frame of a progress bar drawn (each ``\r``-separated piece of a line with the bar)."""
    return [f for line in text.replace("\r\n", "\n").split("\n") for f in line.split("\r")
            if "━" in f and not TABLE.search(f)]


def assert_a_bar_that_fits(text: str, count: str) -> None:
    frames = bar_frames(text)
    assert frames, f"no progress bar drawn:\n{text[-2000:]}"
    assert all(len(f.rstrip()) <= COLUMNS for f in frames), max(frames, key=len)
    assert any(count in f for f in frames), (count, frames[-3:])  # the count is whole, not cut
    last = COUNT.search(frames[-1])  # a sane last line: the bar's own count, finished
    assert last and last.group(1) == last.group(2), f"last progress frame not a finished n/n: {frames[-1]!r}"


def _needs(*modules: str) -> None:
    """Skip without ``modules``, found without importing them (an import of JAX here would change
    this process's environment, ``TF_CPP_MIN_LOG_LEVEL``, which the commands would see)."""
    for m in modules:
        if importlib.util.find_spec(m) is None:
            pytest.skip(f"{m} is not installed")


def test_train_on_a_terminal(tmp_path):
    _needs("jax")
    rc, text = run_on_a_terminal(["train", "--algo", "ppo", "--scenario", "SS", "--steps", "2048", "--seed", "0",
                                  "--out", str(tmp_path / "r")], tmp_path)
    assert rc == 0, text[-2000:]
    assert_a_bar_that_fits(text, "2k/2k")


def test_train_on_the_sb3_backend_on_a_terminal(tmp_path):
    _needs("stable_baselines3")
    rc, text = run_on_a_terminal(["train", "--algo", "sac", "--backend", "sb3", "--scenario", "SS", "--steps", "300",
                                  "--seed", "0", "--out", str(tmp_path / "r")], tmp_path)
    assert rc == 0, text[-2000:]
    assert_a_bar_that_fits(text, "/")


def test_reproduce_on_a_terminal(tmp_path):
    _needs("jax")
    rc, text = run_on_a_terminal(["reproduce", "table2", "--algos", "ppo", "--seeds", "1", "--steps", "2048",
                                  "--episodes", "2", "--workers", "1", "--out", str(tmp_path / "p")], tmp_path)
    assert rc == 0, text[-2000:]
    assert_a_bar_that_fits(text, "/")


@pytest.mark.parametrize("shield", [None, "600"])
def test_disassemble_on_a_terminal(tmp_path, shield):
    _needs("mujoco")
    args = ["disassemble", "--door", "small", "--local-planner", "force_feedback"]
    rc, text = run_on_a_terminal(args + (["--shield", shield] if shield else []), tmp_path)
    assert "error: TaskConfig(" not in text
    assert rc == 0, text[-2000:]
    assert_a_bar_that_fits(text, "/")


def test_render_on_a_terminal(tmp_path):
    _needs("mujoco", "imageio")
    rc, text = run_on_a_terminal(["render", "ideal", "--scenario", "U", "--width", "64", "--height", "48",
                                  "--horizon", "10", "--out", str(tmp_path / "e.gif")], tmp_path)
    if rc != 0 and "OpenGL" in text:
        pytest.skip("no offscreen OpenGL here")
    assert rc == 0, text[-2000:]
    assert_a_bar_that_fits(text, "/")


def test_tune_on_a_terminal(tmp_path):
    _needs("optuna", "stable_baselines3")
    rc, text = run_on_a_terminal(["tune", "--algo", "ppo", "--scenario", "SS", "--trials", "1", "--steps", "256",
                                  "--eval-episodes", "2", "--episodes", "2", "--out", str(tmp_path / "t")], tmp_path)
    assert rc == 0, text[-2000:]
    assert_a_bar_that_fits(text, "1/1")

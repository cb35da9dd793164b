"""JAX's persistent compilation cache: where it lives, and that a second process reuses it."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from flexdisassembly.agents.jax_backend import compile_cache


def test_cache_dir_rules(monkeypatch, tmp_path):
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)
    monkeypatch.setenv("FLEXDIS_CACHE_DIR", str(tmp_path / "c"))
    d = compile_cache.cache_dir()
    assert d.parent == tmp_path / "c" / "jax" and d.name == f"cpu-{compile_cache.cpu_signature()}"
    monkeypatch.delenv("FLEXDIS_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compile_cache.cache_dir().parent == tmp_path / "xdg" / "flexdisassembly" / "jax"
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "explicit"))
    assert compile_cache.cache_dir() == tmp_path / "explicit"


def test_cpu_signature_is_stable_and_short():
    a, b = compile_cache.cpu_signature(), compile_cache.cpu_signature()
    assert a == b and len(a) == 12 and int(a, 16) >= 0


@pytest.mark.parametrize("text", ["0", "-5", "lots"])
def test_bad_max_bytes_names_the_variable(monkeypatch, text):
    monkeypatch.setenv("FLEXDIS_JAX_CACHE_MAX_BYTES", text)
    with pytest.raises(ValueError, match="FLEXDIS_JAX_CACHE_MAX_BYTES: must be a whole number of bytes >= 1"):
        compile_cache.max_bytes()


def test_switched_off_by_env(monkeypatch):
    monkeypatch.setenv("FLEXDIS_JAX_CACHE", "0")
    assert not compile_cache.enabled_by_env()


@pytest.mark.parametrize("inherited, seen", [(None, "3"), ("1", "3"), ("0", "0"), ("2", "2")])
def test_xla_log_level_of_a_child_of_a_jax_process(inherited, seen):
    """A child of a process that imported JAX inherits JAX's ``TF_CPP_MIN_LOG_LEVEL=1`` and would
    write XLA's harmless cache-loader lines across its progress bars: 1 is raised to 3 like an
    unset value, while a level a user chose (0, 2) is kept."""
    env = {k: v for k, v in os.environ.items() if k not in ("TF_CPP_MIN_LOG_LEVEL", "FLEXDIS_JAX_CACHE")}
    if inherited is not None:
        env["TF_CPP_MIN_LOG_LEVEL"] = inherited
    code = "import os, flexdisassembly.agents.jax_backend.compile_cache; print(os.environ['TF_CPP_MIN_LOG_LEVEL'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == seen


_TRAIN = textwrap.dedent(
    """
    import json, sys
    import jax.monitoring
    hits = []
    jax.monitoring.register_event_listener(
        lambda event, **kw: hits.append(event) if event == "/jax/compilation_cache/cache_hits" else None)
    from flexdisassembly.agents import RunConfig
    from flexdisassembly.agents.jax_backend import train_seeds
    rc = RunConfig(algo="ppo", scenario="S", steps=2048, seed=0, backend="jax")
    r = train_seeds([rc], [sys.argv[1]])[0]
    print(json.dumps({"compile_s": r["compile_s"], "hits": len(hits)}))
    """
)


@pytest.mark.slow
def test_second_process_loads_the_compiled_program(tmp_path):
    pytest.importorskip("jax")
    env = dict(os.environ, FLEXDIS_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    runs = []
    for run in ("a", "b"):
        out = subprocess.run([sys.executable, "-c", _TRAIN, str(tmp_path / run)], env=env, check=True,
                             capture_output=True, text=True, timeout=300)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
        assert "cpu_aot_loader" not in out.stderr  # the harmless loader warning is kept quiet
    entries = list((tmp_path / "cache" / "jax").glob("cpu-*/*-cache"))
    assert entries, "nothing was written to the compilation cache"
    cold, warm = runs
    # the first process compiled, the second loaded the training chunk (at least) from disk
    assert cold["hits"] == 0 and warm["hits"] >= 1, (cold, warm)
    # what is left of a warm compile is tracing and lowering (the cheap init program may compile again)
    assert warm["compile_s"] < 0.8 * cold["compile_s"], (cold, warm)

"""JAX's persistent compilation cache, switched on for every JAX training.

Why: a short run spends most of its time in XLA's compiler (measured per algorithm in
docs/benchmarks.md, "Compilation cache"), and a second run of the same program compiles
it again.
JAX can keep compiled executables on disk and load them instead; this module turns
that on with defaults that suit this project:

* the folder is ``$JAX_COMPILATION_CACHE_DIR`` if set (JAX's own variable), else
  ``$FLEXDIS_CACHE_DIR/jax`` or ``~/.cache/flexdisassembly/jax`` (``$XDG_CACHE_HOME``
  honoured), with one sub-folder per CPU feature set: an XLA:CPU executable is compiled
  for the host's instruction set, so a home directory shared by different machines
  must not hand one machine's code to another;
* several processes at once (``reproduce --workers 2``, a tune study) are safe: a size
  bound switches on JAX's file-locked LRU store (reads and writes under one lock,
  oldest entries evicted past ``FLEXDIS_JAX_CACHE_MAX_BYTES``, default 4 GiB);
* ``FLEXDIS_JAX_CACHE=0`` switches it off.

A hit changes nothing but time: the executable is the one XLA would have built.
"""

from __future__ import annotations

import hashlib
import os
import platform
from pathlib import Path

from flexdisassembly.io import atomic_write_json, read_json

DEFAULT_MAX_BYTES = 4 * 1024**3
#: Programs that compile faster than this are not worth a disk entry.
MIN_COMPILE_S = 1.0

_enabled_dir: Path | None = None

# Loading a cached XLA:CPU executable logs two lines per program at ERROR level about the
# LLVM tuning features "+prefer-no-gather/scatter", which the loader's CPUID check does not
# know (harmless: same machine, see cpu_signature). They go through XLA's C++ logger, read
# once when jaxlib loads, so this module is imported before jax wherever training starts.
# Set TF_CPP_MIN_LOG_LEVEL yourself to 0 or 2 to see XLA's C++ log again. A value of 1 is
# what ``import jax`` itself sets when the variable is unset, so a child of any process that
# imported JAX first inherits 1 (and would print those lines across progress bars): 1 is
# therefore raised to 3 like an unset value.


def enabled_by_env() -> bool:
    return os.environ.get("FLEXDIS_JAX_CACHE", "1").strip().lower() not in ("0", "false", "no", "off")


#: ``TF_CPP_MIN_LOG_LEVEL`` values replaced by 3: unset, or JAX's own default (see above).
JAX_DEFAULT_LOG_LEVELS = (None, "", "1")

if enabled_by_env() and os.environ.get("TF_CPP_MIN_LOG_LEVEL") in JAX_DEFAULT_LOG_LEVELS:
    os.environ["TF_CPP_MIN_LOG_LEVEL"] = "3"


def cpu_signature() -> str:
    """A short hash of the machine type and its CPU feature flags (``/proc/cpuinfo``)."""
    flags = ""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith(("flags", "Features")):
                    flags = " ".join(sorted(line.split(":", 1)[1].split()))
                    break
    except OSError:
        pass
    text = f"{platform.machine()}|{platform.processor()}|{flags}"
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def cache_dir() -> Path:
    """Where compiled programs are kept (see the module docstring for the rules)."""
    explicit = os.environ.get("JAX_COMPILATION_CACHE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    root = os.environ.get("FLEXDIS_CACHE_DIR")
    if root:
        base = Path(root).expanduser()
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "flexdisassembly"
    return base / "jax" / f"cpu-{cpu_signature()}"


def max_bytes() -> int:
    text = os.environ.get("FLEXDIS_JAX_CACHE_MAX_BYTES", "")
    if not text:
        return DEFAULT_MAX_BYTES
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"FLEXDIS_JAX_CACHE_MAX_BYTES: must be a whole number of bytes >= 1, got {text!r}") from None
    if value < 1:
        raise ValueError(f"FLEXDIS_JAX_CACHE_MAX_BYTES: must be a whole number of bytes >= 1, got {text!r}")
    return value




def enable_compilation_cache() -> Path | None:
    """Switch the persistent cache on for this process (idempotent); returns its folder,
    or None where it is switched off or its folder cannot be created (then JAX simply
    compiles, as without a cache). A cache folder already configured in ``jax.config``
    (by the caller, or JAX's own ``JAX_COMPILATION_CACHE_DIR``) is left as it is."""
    global _enabled_dir
    if _enabled_dir is not None:
        return _enabled_dir
    if not enabled_by_env():
        return None
    import jax

    configured = jax.config.jax_compilation_cache_dir
    if configured:
        _enabled_dir = Path(configured)
        return _enabled_dir
    limit = max_bytes()
    path = cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    try:  # the size bound needs filelock (in the jax extra); without it, no cache is safer
        import filelock  # noqa: F401
    except ImportError:
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_S)
    jax.config.update("jax_compilation_cache_max_size", limit)
    _enabled_dir = path
    return path


def _times_file() -> Path:
    return cache_dir().parent / "compile_times.json"


def last_compile_s(key: str) -> float | None:
    """How long the program ``key`` took to build last time on this machine (seconds), so
    the compile phase can be announced with an estimate; None before the first time."""
    try:
        value = read_json(_times_file()).get(key)
    except (OSError, ValueError, AttributeError):
        return None
    return float(value) if isinstance(value, (int, float)) and value >= 0 else None


def record_compile_s(key: str, seconds: float) -> None:
    """Keep ``seconds`` as the estimate for ``key`` (best effort: a lost update only costs
    the next run its estimate)."""
    path = _times_file()
    try:
        times = read_json(path) if path.exists() else {}
        times = times if isinstance(times, dict) else {}
        times[key] = round(float(seconds), 2)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, times)
    except (OSError, ValueError):
        pass

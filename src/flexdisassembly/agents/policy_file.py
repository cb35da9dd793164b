"""The one checked reader of ``policy.npz``, whatever wrote it (JAX run, SB3 run, a
shipped folder, a plain file): every caller that plays, evaluates or exports a policy
reads it through :func:`read_policy`.

A policy file is data from anywhere, so it is checked before anything uses it: no
pickle (``allow_pickle=False``), a size cap before decompressing, the known string
entries (``algo``, ``activation``, ``squash``: an unknown one is refused, never played
as tanh), numeric float arrays, layer shapes that chain from the observation (or
feature vector) to 3 actions, finite weights and statistics (``obs_var >= 0``), and a
features spec that parses. Each failure is one :class:`PolicyFileError` line naming
the file and the entry.
"""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from flexdisassembly.observation.features import make_features
from flexdisassembly.agents.hyperparams import ALGOS

#: The arrays every ``policy.npz`` holds (either backend).
POLICY_KEYS = ("algo", "activation", "squash", "normalize_observations", "obs_mean", "obs_var", "actor/0/w", "actor/0/b")
ACTIVATIONS = ("relu", "tanh")
SQUASHES = ("tanh", "clip")
#: Caps: the largest file and the most bytes its arrays may decompress to (the shipped
#: policies are under 1 MB), the most layers.
MAX_FILE_BYTES = 256 * 1024 * 1024
MAX_ARRAY_BYTES = 1024 * 1024 * 1024
MAX_LAYERS = 64
_ACTOR_KEY = re.compile(r"actor/(\d{1,3})/(w|b)")


class PolicyFileError(ValueError):
    """A policy or normaliser file that is missing, truncated or malformed."""


def _check_size(path: Path) -> None:
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise PolicyFileError(f"{path.name}: {str(path)!r} is {size:,} bytes; allowed: at most {MAX_FILE_BYTES:,}")
    with zipfile.ZipFile(path) as z:
        inflated = sum(i.file_size for i in z.infolist())
    if inflated > MAX_ARRAY_BYTES:
        raise PolicyFileError(f"{path.name}: {str(path)!r} inflates to {inflated:,} bytes; allowed: at most {MAX_ARRAY_BYTES:,}")


def read_npz(path: str | Path, required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The arrays of an npz file, refused with one line if absent, too large, truncated or incomplete."""
    path = Path(path)
    if not path.is_file():
        raise PolicyFileError(f"{path.name}: {str(path)!r} does not exist (is the run finished?)")
    try:
        _check_size(path)
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except PolicyFileError:
        raise
    except Exception as exc:  # noqa: BLE001  zipfile.BadZipFile, ValueError (pickled object), OSError, EOFError
        text = str(exc).splitlines()[0][:160] if str(exc) else ""
        raise PolicyFileError(f"{path.name}: {str(path)!r} is not a readable npz file ({type(exc).__name__}: {text})") from None
    missing = [k for k in required if k not in arrays]
    if missing:
        raise PolicyFileError(f"{path.name}: {str(path)!r} lacks {', '.join(missing)}")
    return arrays


def _text(arrays: dict[str, np.ndarray], key: str, allowed: tuple[str, ...] | None, name: str) -> str:
    a = arrays[key]
    if a.ndim != 0 or a.dtype.kind != "U":
        raise PolicyFileError(f"{name}: {key!r} must be one text value, got an array of dtype {a.dtype} and shape {a.shape}")
    value = str(a)
    if allowed is not None and value not in allowed:
        raise PolicyFileError(f"{name}: {key} {value[:40]!r} unknown; allowed: {', '.join(allowed)}")
    return value


def _floats(arrays: dict[str, np.ndarray], key: str, shape: tuple[int, ...] | None, name: str, ndim: int) -> np.ndarray:
    a = arrays[key]
    if a.dtype.kind not in "fiu" or a.ndim != ndim or (shape is not None and a.shape != shape):
        want = f"shape {shape}" if shape is not None else f"{ndim} dimensions"
        raise PolicyFileError(f"{name}: {key!r} must be real numbers of {want}, got dtype {a.dtype}, shape {a.shape}")
    if not np.isfinite(a).all():
        raise PolicyFileError(f"{name}: {key!r} holds NaN or infinite values; allowed: finite numbers")
    return a


def features_spec(arrays: dict[str, np.ndarray], name: str = "policy.npz") -> dict[str, Any] | None:
    """The ``features`` spec of a ``policy.npz`` (None: the paper's observation)."""
    text = _text(arrays, "features", None, name) if "features" in arrays else ""
    if not text:
        return None
    try:
        spec = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PolicyFileError(f"{name}: 'features' is not JSON ({exc}): {text[:80]!r}") from None
    if not isinstance(spec, dict):
        raise PolicyFileError(f"{name}: 'features' must be a JSON object, got {text[:80]!r}")
    return None if spec.get("type", "paper") == "paper" else spec


def _input_dim(spec: dict[str, Any] | None, name: str) -> int:
    try:
        features = make_features(spec)
    except (KeyError, ValueError, TypeError) as exc:
        raise PolicyFileError(f"{name}: malformed actor or features ({str(exc)[:200]})") from None
    return 5 if features is None else int(features.dim)


def _actor_layers(arrays: dict[str, np.ndarray], width: int, name: str) -> None:
    found = {}
    for key in arrays:
        if key.startswith("actor/"):
            m = _ACTOR_KEY.fullmatch(key)
            if m is None:
                raise PolicyFileError(f"{name}: entry {key[:60]!r} is not actor/<i>/w or actor/<i>/b")
            found.setdefault(int(m.group(1)), set()).add(m.group(2))
    n = len(found)
    if sorted(found) != list(range(n)) or any(parts != {"w", "b"} for parts in found.values()) or n > MAX_LAYERS:
        raise PolicyFileError(f"{name}: actor layers must be actor/0 .. actor/<n-1>, each with w and b "
                              f"(at most {MAX_LAYERS}); got {sorted(found)[:8]}")
    for i in range(n):
        w = _floats(arrays, f"actor/{i}/w", None, name, 2)
        if w.shape[0] != width:
            raise PolicyFileError(f"{name}: actor layer shapes do not chain (actor/{i}/w is {w.shape} after width "
                                  f"{width}); expected actor/{i}/w of shape ({width}, n)")
        width = w.shape[1]
        _floats(arrays, f"actor/{i}/b", (width,), name, 1)
    if width != 3:
        raise PolicyFileError(f"{name}: the actor must end with 3 actions, ends with {width}")


def check_policy(arrays: dict[str, np.ndarray], name: str = "policy.npz") -> dict[str, np.ndarray]:
    """``arrays`` if they are a playable policy (see the module docstring), else one
    :class:`PolicyFileError` line naming ``name`` and the entry."""
    missing = [k for k in POLICY_KEYS if k not in arrays]
    if missing:
        raise PolicyFileError(f"{name}: lacks {', '.join(missing)}")
    _text(arrays, "algo", ALGOS, name)
    _text(arrays, "activation", ACTIVATIONS, name)
    _text(arrays, "squash", SQUASHES, name)
    norm = arrays["normalize_observations"]
    if norm.ndim != 0 or norm.dtype.kind not in "biu" or int(norm) not in (0, 1):
        raise PolicyFileError(f"{name}: 'normalize_observations' must be true or false, got {norm.dtype} {norm.shape}")
    dim = _input_dim(features_spec(arrays, name), name)
    _floats(arrays, "obs_mean", (dim,), name, 1)
    var = _floats(arrays, "obs_var", (dim,), name, 1)
    if (var < 0).any():
        raise PolicyFileError(f"{name}: 'obs_var' has negative values; allowed: >= 0")
    _actor_layers(arrays, dim, name)
    return arrays


def read_policy(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a ``policy.npz``, read without pickle and checked (:func:`check_policy`)."""
    path = Path(path)
    return check_policy(read_npz(path, POLICY_KEYS), path.name)

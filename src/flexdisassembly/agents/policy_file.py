"""The policy-file format, ``policy.npz``, in one place: its entries, the one checked
reader and the one numpy player, whatever wrote the file (JAX run, SB3 run, a shipped
folder, a plain file). Both agent backends and deployment sit above this module: every
caller that plays, evaluates or exports a policy reads it through :func:`read_policy`
and plays it with :class:`NumpyPolicy` (no JAX, no torch).

The file holds the deterministic actor as an MLP (``actor/<i>/w`` for ``x @ w``,
``actor/<i>/b``), its hidden ``activation`` (relu or tanh), how its output becomes an
action (``squash``: ``tanh`` for SAC's Gaussian mean and DDPG's actor, ``clip`` to
[-1, 1] for PPO's mean, as SB3's ``predict(deterministic=True)``), the observation
statistics (``obs_mean``, ``obs_var``) normalised with as in training, and ``features``
(JSON, "" or absent for the paper observation): the agent-side features of
:mod:`flexdisassembly.observation.features` the actor was trained on (the statistics are
then the feature vector's; the action is turned back to the world frame by them).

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

#: Observation normalisation as SB3's ``VecNormalize``: ``clip((obs - mean) / sqrt(var + eps), -10, 10)``,
#: on the numpy side so that playing a policy needs no JAX (the JAX backend imports them).
CLIP_OBS = 10.0
NORM_EPS = 1e-8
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
    _checked_spec(arrays, name)
    return arrays


def _checked_spec(arrays: dict[str, np.ndarray], name: str) -> dict[str, Any] | None:
    """:func:`check_policy`'s checks; returns the features spec they parsed (None: the paper's)."""
    missing = [k for k in POLICY_KEYS if k not in arrays]
    if missing:
        raise PolicyFileError(f"{name}: lacks {', '.join(missing)}")
    _text(arrays, "algo", ALGOS, name)
    _text(arrays, "activation", ACTIVATIONS, name)
    _text(arrays, "squash", SQUASHES, name)
    norm = arrays["normalize_observations"]
    if norm.ndim != 0 or norm.dtype.kind not in "biu" or int(norm) not in (0, 1):
        raise PolicyFileError(f"{name}: 'normalize_observations' must be true or false, got {norm.dtype} {norm.shape}")
    spec = features_spec(arrays, name)
    dim = _input_dim(spec, name)
    _floats(arrays, "obs_mean", (dim,), name, 1)
    var = _floats(arrays, "obs_var", (dim,), name, 1)
    if (var < 0).any():
        raise PolicyFileError(f"{name}: 'obs_var' has negative values; allowed: >= 0")
    _actor_layers(arrays, dim, name)
    return spec


def read_policy(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a ``policy.npz``, read without pickle and checked (:func:`check_policy`)."""
    path = Path(path)
    return check_policy(read_npz(path, POLICY_KEYS), path.name)


class NumpyPolicy:
    """``reset(n)`` / ``__call__(obs (n, 5), info) -> actions (n, 3)``, deterministic, numpy
    only: the actor of a ``policy.npz`` behind its features (if any).

    Args:
        arrays: the file's arrays; checked here (:func:`check_policy`), as a file would be.
        horizon: episode length, for features with a clock (50, the paper's).
        sb3_rounding: round the network input as SB3's torch policy does (float32
            observations, float32 after normalising), so the actions match
            ``model.predict(deterministic=True)`` to 1e-5; off: float64 throughout, as
            the JAX backend plays it.
        name: shown in tables and logs (None: the caller names it, e.g. by its run folder).
    """

    def __init__(self, arrays: dict[str, np.ndarray], horizon: int = 50, *, sb3_rounding: bool = False,
                 name: str | None = None):
        self.features_spec = _checked_spec(arrays, name or "policy.npz")  # parsed once, by the checked reader
        self.algo = str(arrays["algo"])
        self.activation = str(arrays["activation"])
        self.squash = str(arrays["squash"])
        self.normalize = bool(arrays["normalize_observations"])
        self.layers = [{"w": np.asarray(arrays[f"actor/{i}/w"], np.float64), "b": np.asarray(arrays[f"actor/{i}/b"], np.float64)}
                       for i in range(sum(1 for k in arrays if k.startswith("actor/")) // 2)]
        self.obs_mean = np.asarray(arrays["obs_mean"], np.float64)
        self.obs_var = np.asarray(arrays["obs_var"], np.float64)
        self.features = make_features(self.features_spec, horizon)
        self.sb3_rounding = bool(sb3_rounding)
        self.name = name
        self._fresh = True

    @property
    def input_dim(self) -> int:
        """The network's input width: 5 (the paper's observation) or the feature vector's."""
        return int(self.layers[0]["w"].shape[0])

    def reset(self, n: int) -> None:
        del n
        self._fresh = True

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        if not self.normalize:
            return obs
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + NORM_EPS), -CLIP_OBS, CLIP_OBS)

    def network_input(self, x: np.ndarray) -> np.ndarray:
        """The normalised network input (float64; rounded through float32 with ``sb3_rounding``)."""
        if not self.sb3_rounding:
            return self.normalize_obs(np.asarray(x, np.float64))
        x = self.normalize_obs(np.asarray(x, np.float32).astype(np.float64))
        return x.astype(np.float32).astype(np.float64)

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        x = np.asarray(obs, np.float64)
        if self.features is not None:
            x = self.features.reset(x) if self._fresh else self.features.push(x)
            self._fresh = False
        x = self.network_input(x)
        for layer in self.layers[:-1]:
            x = x @ layer["w"] + layer["b"]
            x = np.maximum(x, 0.0) if self.activation == "relu" else np.tanh(x)
        x = x @ self.layers[-1]["w"] + self.layers[-1]["b"]
        a = np.tanh(x) if self.squash == "tanh" else np.clip(x, -1.0, 1.0)
        if self.features is not None:
            return self.features.to_world(a)
        return a.astype(np.float32)


def load_npz_policy(path: str | Path, horizon: int = 50, *, sb3_rounding: bool = False,
                    name: str | None = None) -> NumpyPolicy:
    """The :class:`NumpyPolicy` of a ``policy.npz`` file (either backend), read by
    :func:`read_policy` (no pickle, checked); ``name`` defaults to the file's name ("": unnamed)."""
    path = Path(path)
    arrays = read_policy(path)
    try:
        return NumpyPolicy(arrays, horizon, sb3_rounding=sb3_rounding, name=path.name if name is None else name)
    except (KeyError, ValueError, TypeError) as exc:  # incl. a features spec make_features refuses
        if isinstance(exc, PolicyFileError):
            raise
        raise PolicyFileError(f"{path.name}: malformed actor or features ({exc})") from None

"""The agent-config vocabulary: ONE table of hyperparameter keys.

Every key an agent config (``flexdisassembly/data/agents/<algo>.yaml``, ``train --set``,
``train --config``, ``reproduce --config ALGO=FILE``, a tuning space) may hold is a row
of :data:`KEYS`: which algorithms accept it on which agent backend (``sb3``: Stable-
Baselines3, ``jax``: :mod:`flexdisassembly.agents.jax_backend`), its type, its allowed
range and what it does. The SB3 backend, the JAX agents' configs, the tuner's search
spaces and the CLI all ask this table, so a key cannot be accepted by one and refused
by another without the table saying so.

* :func:`accepted_keys` -- the keys of one algorithm on one backend (or on any);
* :func:`check_keys` -- refuse an unknown key, naming it, the algorithm, the backend
  and the accepted keys;
* :func:`check_values` -- the value ranges (one line naming the key and the range).

The Markdown table in docs/agents.md is rebuilt by
``python -c "from flexdisassembly.agents.hyperparams import markdown_table; print(markdown_table(), end='')"``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexdisassembly.observation.relative_noise import noise_range
from flexdisassembly.validation import brief

#: The algorithms and the agent backends ("agent backend": what trains the policy;
#: not the physics backend, analytic or MuJoCo, of the env).
ALGOS = ("sac", "ddpg", "ppo")
BACKENDS = ("sb3", "jax")
SCHEDULES = ("constant", "linear")

_ALL = frozenset(ALGOS)
_OFF = frozenset({"sac", "ddpg"})
_PPO = frozenset({"ppo"})
_SAC = frozenset({"sac"})
_DDPG = frozenset({"ddpg"})
_NONE: frozenset[str] = frozenset()
_INF = math.inf

#: Size caps, checked before anything is built or opened: parallel envs per seed (SB3
#: opens a monitor file per env), hidden layers and their width, replay transitions,
#: minibatch, PPO rollout length and epochs.
N_ENVS_MAX = 256
LAYERS_MAX = 8
WIDTH_MAX = 4096
BUFFER_MAX = 10_000_000
BATCH_MAX = 65_536
N_STEPS_MAX = 100_000
N_EPOCHS_MAX = 1_000


# -- value checks (one line naming the key and the allowed range) ---------------------------
def _number(key: str, v: Any) -> float:
    if isinstance(v, bool):
        raise ValueError(f"hyperparameters: {key} must be a number, got {v!r}")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"hyperparameters: {key} must be a number, got {v!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"hyperparameters: {key} must be a finite number, got {v!r}")
    return x


def _int(key: str, v: Any, lo: int, hi: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise ValueError(f"hyperparameters: {key} must be an integer >= {lo}, got {v!r}")
    if hi is not None and v > hi:
        raise ValueError(f"hyperparameters: {key} must be an integer in [{lo}, {hi:,}], got {v!r}")
    return int(v)


def _interval(lo: float, hi: float, lo_open: bool, text: str) -> Callable[[str, Any, str], None]:
    def check(key: str, v: Any, algo: str) -> None:
        x = _number(key, v)
        if (x <= lo if lo_open else x < lo) or x > hi:
            raise ValueError(f"hyperparameters: {key} must be in {text}, got {v!r}")

    return check


def _integer(lo: int, hi: int | None = None) -> Callable[[str, Any, str], None]:
    def check(key: str, v: Any, algo: str) -> None:
        _int(key, v, lo, hi)

    return check


def _noise_level(key: str, v: Any, algo: str) -> None:
    try:
        noise_range(v)
    except ValueError as exc:
        raise ValueError(f"hyperparameters: {exc}") from None


def _batch_size(key: str, v: Any, algo: str) -> None:
    # SB3's PPO normalises advantages per minibatch: it needs at least 2 samples
    _int(key, v, 2 if algo == "ppo" else 1, BATCH_MAX)


def _ent_coef(key: str, v: Any, algo: str) -> None:
    if not (isinstance(v, str) and v.startswith("auto")):
        _interval(0.0, _INF, False, "[0, inf) or 'auto'")(key, v, algo)


def _train_freq(key: str, v: Any, algo: str) -> None:
    if isinstance(v, (list, tuple)):
        if len(v) != 2 or v[1] not in ("step", "episode"):
            raise ValueError(f"hyperparameters: train_freq must be an integer >= 1 or [n, 'step'|'episode'], got {v!r}")
        _int(key, v[0], 1)
    else:
        _int(key, v, 1)


def _gradient_steps(key: str, v: Any, algo: str) -> None:
    if v != -1:
        _int(key, v, 1)


def _net_arch(key: str, v: Any, algo: str) -> None:
    if not isinstance(v, (list, tuple)) or not v or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in v):
        raise ValueError(f"hyperparameters: net_arch must be a list of integers >= 1, got {brief(v)}")
    if len(v) > LAYERS_MAX or max(v) > WIDTH_MAX:
        raise ValueError(f"hyperparameters: net_arch must have at most {LAYERS_MAX} layers of at most {WIDTH_MAX:,} "
                         f"units, got {brief(v)}")


def _boolean(key: str, v: Any, algo: str) -> None:
    if not isinstance(v, bool):
        raise ValueError(f"hyperparameters: {key} must be true or false, got {v!r}")


def _schedule(key: str, v: Any, algo: str) -> None:
    if v not in SCHEDULES:
        raise ValueError(f"hyperparameters: learning_rate_schedule {v!r} is unknown; allowed: {', '.join(SCHEDULES)}")


def _features(key: str, v: Any, algo: str) -> None:
    if v is not None and not isinstance(v, dict):
        raise ValueError(f"hyperparameters: features must be a mapping like {{type: local_delta, history: 8}}, got {brief(v)}")


def _target_entropy(key: str, v: Any, algo: str) -> None:
    if v != "auto":
        _number(key, v)


def _any_number(key: str, v: Any, algo: str) -> None:
    _number(key, v)


@dataclass(frozen=True)
class HyperparameterKey:
    """One row of the table: a key, who accepts it, its type and range."""

    name: str
    sb3: frozenset[str]
    """Algorithms the SB3 backend accepts the key for."""
    jax: frozenset[str]
    """Algorithms the JAX backend accepts the key for."""
    type: str
    allowed: str
    """The allowed values, as the error messages say them."""
    doc: str
    check: Callable[[str, Any, str], None] | None = None
    """``check(key, value, algo)`` raises ValueError naming the key and the range."""

    def backends(self, algo: str) -> tuple[str, ...]:
        """The agent backends that accept this key for ``algo``."""
        return tuple(b for b in BACKENDS if algo in getattr(self, b))

    def algos(self) -> tuple[str, ...]:
        return tuple(a for a in ALGOS if a in self.sb3 | self.jax)


def _key(name, sb3, jax, kind, allowed, doc, check=None) -> HyperparameterKey:
    return HyperparameterKey(name, frozenset(sb3), frozenset(jax), kind, allowed, doc, check)


#: The table. Order: shared keys, then off-policy, SAC, DDPG, PPO, then JAX-only training aids.
KEYS: tuple[HyperparameterKey, ...] = (
    _key("learning_rate", _ALL, _ALL, "float", "(0, inf)", "Adam step size (the start of the schedule)",
         _interval(0.0, _INF, True, "(0, inf)")),
    _key("learning_rate_schedule", _ALL, _PPO, "str", "constant, linear",
         "constant, or SB3's linear decay to 0 over the run (JAX: PPO only)", _schedule),
    _key("gamma", _ALL, _ALL, "float", "(0, 1]", "discount factor", _interval(0.0, 1.0, True, "(0, 1]")),
    _key("batch_size", _ALL, _ALL, "int", "1 to 65,536 (PPO: >= 2)", "off-policy: samples per gradient step; PPO: minibatch size",
         _batch_size),
    _key("n_envs", _ALL, _ALL, "int", "1 to 256", "parallel training envs per seed", _integer(1, N_ENVS_MAX)),
    _key("net_arch", _ALL, _ALL, "list[int]", "1 to 8 layers, each 1 to 4,096", "hidden layer widths of every network",
         _net_arch),
    _key("normalize_observations", _ALL, _ALL, "bool", "true, false",
         "running observation normalisation (SB3's VecNormalize, rewards untouched)", _boolean),
    _key("features", _ALL, _ALL, "mapping or null", "a features spec (observation/features.py)",
         "agent-side observation features (null: the paper's 5-D observation)", _features),
    # off-policy
    _key("buffer_size", _OFF, _OFF, "int", "1 to 10,000,000", "replay buffer size (transitions)",
         _integer(1, BUFFER_MAX)),
    _key("tau", _OFF, _OFF, "float", "(0, 1]", "Polyak coefficient of the target networks",
         _interval(0.0, 1.0, True, "(0, 1]")),
    _key("learning_starts", _OFF, _OFF, "int", ">= 0", "env steps of uniform random actions before training",
         _integer(0)),
    _key("train_freq", _OFF, _OFF, "int or [n, step|episode]", ">= 1 (JAX: 1)",
         "vector steps between update blocks (JAX supports 1 only)", _train_freq),
    _key("gradient_steps", _OFF, _OFF, "int", ">= 1 or -1 (JAX: >= 1)",
         "gradient steps per update block (-1: as many as env steps, SB3 only)", _gradient_steps),
    # SAC
    _key("ent_coef", _SAC | _PPO, _SAC | _PPO, "float or str", "[0, inf), 'auto' or 'auto_<init>' (SAC)",
         "SAC: entropy coefficient (auto: tuned, starting at 1 or <init>); PPO: entropy bonus", _ent_coef),
    _key("target_entropy", _SAC, _SAC, "float or 'auto'", "'auto' (-dim(A)) or a number",
         "SAC's entropy target when ent_coef is auto", _target_entropy),
    # DDPG
    _key("action_noise_std", _DDPG, _DDPG, "float", "[0, inf)", "sigma of DDPG's Gaussian exploration noise",
         _interval(0.0, _INF, False, "[0, inf)")),
    # PPO
    _key("n_steps", _PPO, _PPO, "int", "1 to 100,000 (n_steps * n_envs >= 2)", "rollout length per env",
         _integer(1, N_STEPS_MAX)),
    _key("n_epochs", _PPO, _PPO, "int", "1 to 1,000", "passes over each rollout", _integer(1, N_EPOCHS_MAX)),
    _key("gae_lambda", _PPO, _PPO, "float", "[0, 1]", "GAE lambda", _interval(0.0, 1.0, False, "[0, 1]")),
    _key("clip_range", _PPO, _PPO, "float", "(0, inf)", "PPO's surrogate clipping", _interval(0.0, _INF, True, "(0, inf)")),
    _key("vf_coef", _PPO, _PPO, "float", "[0, inf)", "value-loss weight", _interval(0.0, _INF, False, "[0, inf)")),
    _key("max_grad_norm", _PPO, _PPO, "float", "(0, inf)", "global gradient-norm clip",
         _interval(0.0, _INF, True, "(0, inf)")),
    _key("log_std_init", _PPO, _PPO, "float", "any number", "initial log std of the Gaussian policy", _any_number),
    _key("normalize_advantage", _PPO, _PPO, "bool", "true, false", "normalise advantages per minibatch", _boolean),
    # JAX-only training aids (they act on the agent-side features)
    _key("force_noise_rel", _NONE, _ALL, "float or [lo, hi]", "[0, 1], or 0 <= lo <= hi <= 1 (needs features)",
         "relative noise on the force reading the agent sees in training (a range: drawn per episode)",
         _noise_level),
    _key("force_shaping", _NONE, _ALL, "float", ">= 0 (needs features)",
         "reward penalty on force above the ideal path, in training", _interval(0.0, _INF, False, "[0, inf)")),
)  # fmt: skip

TABLE: dict[str, HyperparameterKey] = {k.name: k for k in KEYS}


def _check_algo(algo: str) -> None:
    if algo not in ALGOS:
        raise ValueError(f"algo: unknown algorithm {algo!r}; allowed: {', '.join(ALGOS)}")


def _check_backend(backend: str | None) -> None:
    if backend is not None and backend not in BACKENDS:
        raise ValueError(f"backend: unknown agent backend {backend!r}; allowed: {', '.join(BACKENDS)}")


def accepted_keys(algo: str, backend: str | None = None) -> tuple[str, ...]:
    """The keys ``algo`` accepts on ``backend`` (None: on either backend), sorted."""
    _check_algo(algo)
    _check_backend(backend)
    backends = BACKENDS if backend is None else (backend,)
    return tuple(sorted(k.name for k in KEYS if any(algo in getattr(k, b) for b in backends)))


def check_keys(algo: str, hp: dict[str, Any], backend: str | None = None) -> None:
    """Refuse the first key of ``hp`` that ``algo`` does not accept on ``backend``
    (None: on either), naming the key, the algorithm, the backend and the accepted keys."""
    allowed = accepted_keys(algo, backend)
    for key in hp:
        if key in allowed:
            continue
        where = f"not read by the {backend.upper()} backend" if backend else "read by neither agent backend"
        row = TABLE.get(key)
        hint = ""
        if row is not None and backend is not None and row.backends(algo):
            hint = f" (the {' and '.join(row.backends(algo))} backend reads it: --backend {row.backends(algo)[0]})"
        elif row is not None and not row.backends(algo):
            hint = f" (a {', '.join(row.algos())} setting)"
        raise ValueError(f"hyperparameters: {key!r} is not a {algo} setting ({where}){hint}; allowed: {', '.join(allowed)}")


def check_values(algo: str, hp: dict[str, Any]) -> None:
    """The value range of every known key in ``hp`` (unknown keys are left to :func:`check_keys`)."""
    for key, value in hp.items():
        row = TABLE.get(key)
        if row is not None and row.check is not None:
            row.check(key, value, algo)
    if algo == "ppo" and "n_steps" in hp and hp.get("n_steps", 1) * hp.get("n_envs", 1) < 2:
        raise ValueError("hyperparameters: n_steps * n_envs must be >= 2 for PPO")


def check(algo: str, hp: dict[str, Any], backend: str | None = None) -> None:
    """:func:`check_keys` then :func:`check_values`."""
    check_keys(algo, hp, backend)
    check_values(algo, hp)


def markdown_table() -> str:
    """The table as Markdown (docs/agents.md, "Hyperparameter keys")."""

    def algos(s: frozenset[str]) -> str:
        return ", ".join(a for a in ALGOS if a in s) or "-"

    lines = ["| key | SB3 backend | JAX backend | type | allowed | meaning |", "|---|---|---|---|---|---|"]
    for k in KEYS:
        lines.append(f"| `{k.name}` | {algos(k.sb3)} | {algos(k.jax)} | {k.type} | {k.allowed} | {k.doc} |")
    return "\n".join(lines) + "\n"

"""Typed agent configs: what an agent of either backend reads from an agent config.

An agent config is a mapping (``flexdisassembly/data/agents/<algo>.yaml`` plus ``--set``
overrides, merged by :class:`~flexdisassembly.agents.run_config.RunConfig`).
:meth:`AgentConfig.parse` turns it, once, into a frozen dataclass of its algorithm
(:class:`PPOConfig`, :class:`SACConfig`, :class:`DDPGConfig`): unknown keys are refused
by the one table (:mod:`flexdisassembly.agents.hyperparams`, naming the key, the
algorithm, the backend and the accepted keys), every value is checked against that
table's range, and the backend's own constraints (the JAX one: ``train_freq`` 1,
``gradient_steps`` >= 1) are added. Both backends read the fields: the JAX agents as
``self.config.*``, the SB3 backend to build SB3's arguments. The numeric fields are plain
Python numbers (``float``, ``int``), so they can become data of a compiled program.

The config is also a read-only mapping of the keys as written (what ``run.yaml`` stores),
so the run folder writes back exactly what was read.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping
from dataclasses import MISSING, dataclass, fields
from typing import Any, ClassVar

from flexdisassembly.agents import hyperparams
from flexdisassembly.observation.features import make_features
from flexdisassembly.observation.relative_noise import noise_range


def _backend_error(backend: str, key: str, allowed: str, value: Any) -> ValueError:
    return ValueError(f"hyperparameters: {key} must be {allowed} on the {backend.upper()} backend, got {value!r}")


@dataclass(frozen=True, kw_only=True, eq=False)
class AgentConfig(Mapping):
    """Keys every agent reads."""

    algo: ClassVar[str] = ""

    learning_rate: float
    """Adam step size, (0, inf) (the start of the schedule)."""
    gamma: float
    """Discount factor, (0, 1]."""
    batch_size: int
    """Off-policy: transitions per gradient step, >= 1; PPO: minibatch size, >= 2."""
    n_envs: int
    """Parallel envs per seed, >= 1."""
    net_arch: tuple[int, ...]
    """Hidden layer widths of every network, each >= 1."""
    learning_rate_schedule: str = "constant"
    """``constant``, or ``linear``: SB3's decay to 0 over the run (JAX: PPO only)."""
    normalize_observations: bool = True
    """Running observation normalisation (SB3's ``VecNormalize``; rewards untouched)."""
    features: dict[str, Any] | None = None
    """Agent-side observation features (:mod:`flexdisassembly.observation.features`); None: the paper's observation."""
    force_noise_rel: float | tuple[float, float] | list[float] = 0.0
    """Training-time relative noise on the force the agent sees (JAX): a level in [0, 1], or a
    range ``[lo, hi]`` from which each episode draws its level (needs ``features``;
    :func:`flexdisassembly.agents.jax_backend.feature_env.wrap_env`)."""
    force_shaping: float = 0.0
    """Training-time penalty on force above the ideal path, >= 0 (JAX; needs ``features``)."""

    def __post_init__(self) -> None:
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        if "_written" not in self.__dict__:  # built directly; parse() has checked the mapping as written
            hyperparams.check_values(self.algo, values)
        if make_features(self.features) is None:  # a bad features spec is refused by name here
            for key, value in (("force_noise_rel", noise_range(self.force_noise_rel)[1]),
                               ("force_shaping", self.force_shaping)):
                if value:
                    raise ValueError(f"{key}: needs agent-side features (features: {{type: local_delta, ...}})")
        if "_written" not in self.__dict__:  # built directly: every field counts as written
            object.__setattr__(self, "_written", {k: copy.deepcopy(v) for k, v in values.items()})

    def check_backend(self, backend: str) -> None:
        """Constraints of ``backend`` beyond the table's ranges (subclasses add)."""

    def __eq__(self, other: object) -> bool:
        """Another config: the same class and field values; a plain mapping: the keys as written."""
        if isinstance(other, AgentConfig):
            return type(self) is type(other) and all(getattr(self, f.name) == getattr(other, f.name) for f in fields(self))
        if isinstance(other, Mapping):
            return self._written == dict(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]  # features is a mapping

    # -- the mapping as written ---------------------------------------------------------
    def __getitem__(self, key: str) -> Any:
        return self._written[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._written)

    def __len__(self) -> int:
        return len(self._written)

    def to_mapping(self) -> dict[str, Any]:
        """The keys as written (a copy): what ``run.yaml`` stores."""
        return copy.deepcopy(self._written)

    @classmethod
    def parse(cls, hp: Mapping[str, Any], backend: str = "jax") -> "AgentConfig":
        """The config of an agent-config mapping on ``backend``: unknown keys refused, values
        checked, types converted (an AgentConfig of this class is returned as it is)."""
        if isinstance(hp, cls):
            hp.check_backend(backend)
            return hp
        hyperparams.check_keys(cls.algo, hp, backend)
        names = {f.name: f for f in fields(cls)}
        missing = [n for n, f in names.items() if f.default is MISSING and f.default_factory is MISSING and n not in hp]
        if missing:
            raise ValueError(f"hyperparameters: {missing[0]!r} is missing; the {backend.upper()} {cls.algo} agent needs "
                             f"{', '.join(missing)}")
        hyperparams.check_values(cls.algo, hp)
        config = cls.__new__(cls)
        object.__setattr__(config, "_written", copy.deepcopy(dict(hp)))
        config.__init__(**{n: _convert(names[n].type, hp[n]) for n in names if n in hp})
        config.check_backend(backend)
        return config

    @classmethod
    def from_hyperparameters(cls, hp: Mapping[str, Any]) -> "AgentConfig":
        """:meth:`parse` on the JAX backend (what its agents are built from)."""
        return cls.parse(hp, "jax")


def _convert(annotation: str, value: Any) -> Any:
    """``value`` as the field's type (the conversions the agents made of the raw mapping)."""
    if annotation == "float":
        return float(value)
    if annotation == "int":
        return int(value)
    if annotation == "bool":
        return bool(value)
    if annotation == "tuple[int, ...]":
        return tuple(int(x) for x in value)
    return copy.deepcopy(value)


@dataclass(frozen=True, kw_only=True, eq=False)
class PPOConfig(AgentConfig):
    """PPO's settings (SB3 2.x PPO semantics)."""

    algo: ClassVar[str] = "ppo"

    n_steps: int
    """Rollout length per env, >= 1 (``n_steps * n_envs >= 2``)."""
    n_epochs: int
    """Passes over each rollout, >= 1."""
    gae_lambda: float
    """GAE lambda, [0, 1]."""
    clip_range: float
    """Clipping of the surrogate's probability ratio, (0, inf)."""
    ent_coef: float
    """Entropy bonus weight, [0, inf)."""
    vf_coef: float
    """Value-loss weight, [0, inf)."""
    max_grad_norm: float
    """Global gradient-norm clip, (0, inf)."""
    normalize_advantage: bool = True
    """Normalise the advantages per minibatch (SB3's default)."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian policy (SB3's ``policy_kwargs``)."""


@dataclass(frozen=True, kw_only=True, eq=False)
class OffPolicyConfig(AgentConfig):
    """Settings of the off-policy loop shared by SAC and DDPG."""

    buffer_size: int
    """Replay buffer size in transitions, >= 1 (JAX stores ``min(buffer_size // n_envs, iterations)`` positions)."""
    tau: float
    """Polyak coefficient of the target networks, (0, 1]."""
    learning_starts: int = 0
    """Env steps of uniform random actions before training starts, >= 0."""
    train_freq: int | tuple[int, str] | list[Any] = 1
    """Vector steps between update blocks (SB3: also ``[n, step|episode]``; JAX: 1)."""
    gradient_steps: int = 1
    """Gradient steps per update block, >= 1 (SB3: also -1)."""

    def check_backend(self, backend: str) -> None:
        if backend != "jax":
            return
        if isinstance(self.train_freq, (list, tuple)) or self.train_freq != 1:
            raise _backend_error(backend, "train_freq", "1 (one update block per vector step)", self.train_freq)
        if self.gradient_steps < 1:
            raise _backend_error(backend, "gradient_steps", "an integer >= 1", self.gradient_steps)


@dataclass(frozen=True, kw_only=True, eq=False)
class SACConfig(OffPolicyConfig):
    """SAC's settings (SB3 2.x SAC semantics)."""

    algo: ClassVar[str] = "sac"

    ent_coef: str | float = "auto"
    """``auto`` (tuned, starting at 1), ``auto_<init>`` (tuned, starting at <init> > 0) or a fixed number >= 0."""
    target_entropy: str | float = "auto"
    """Entropy target of the tuned coefficient: ``auto`` (``-dim(A)``) or a number."""

    def check_backend(self, backend: str) -> None:
        super().check_backend(backend)
        self.entropy_coefficient()

    def entropy_coefficient(self) -> tuple[bool, float]:
        """``(tuned, initial value)`` of the entropy coefficient."""
        ent = self.ent_coef
        if not isinstance(ent, str):
            return False, float(ent)
        if ent == "auto":
            return True, 1.0
        head, _, init = ent.partition("_")
        try:
            value = float(init)
        except ValueError:
            value = float("nan")
        if head != "auto" or not value > 0:
            raise ValueError(f"hyperparameters: ent_coef {ent!r} is not understood; allowed: auto, auto_<init> (init > 0), "
                             "a number >= 0")
        return True, value


@dataclass(frozen=True, kw_only=True, eq=False)
class DDPGConfig(OffPolicyConfig):
    """DDPG's settings (SB3 2.x DDPG semantics)."""

    algo: ClassVar[str] = "ddpg"

    action_noise_std: float = 0.1
    """Sigma of the Gaussian exploration noise (actions in [-1, 1]), [0, inf)."""


CONFIGS: dict[str, type[AgentConfig]] = {"ppo": PPOConfig, "sac": SACConfig, "ddpg": DDPGConfig}


def parse(algo: str, hp: Mapping[str, Any], backend: str) -> AgentConfig:
    """The typed config of ``algo`` (see :meth:`AgentConfig.parse`)."""
    if algo not in CONFIGS:
        raise ValueError(f"algo: unknown algorithm {algo!r}; allowed: {', '.join(CONFIGS)}")
    return CONFIGS[algo].parse(hp, backend)

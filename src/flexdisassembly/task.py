"""The extraction MDP without an environment around it: settings and pure transitions.

:class:`TaskConfig` holds every setting of docs/task.md with its default; the functions
below are the MDP's dynamics (move, clip to the workspace, judge success), written on
Cartesian components so Python floats, numpy arrays and JAX arrays all run them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from flexdisassembly._array import namespace
from flexdisassembly.physics.force import DEFAULT_CONSTRAINT_FORCE
from flexdisassembly.physics.perturbations import LAW_FIELDS, LEVEL_FIELDS, Levels, element_force
from flexdisassembly.rewards import (
    DEFAULT_BETA,
    DEFAULT_K_REF,
    DEFAULT_WORKSPACE_RADIUS,
    EXTRACTION_DISTANCE,
    R_MIN_STRATEGIES,
    REWARD_MODES,
    RewardSpec,
)
from flexdisassembly.validation import HORIZON_MAX, check_count

OBSERVATION_NAMES = ("ex", "ey", "ez", "force", "distance")


@dataclass(frozen=True)
class TaskConfig:
    """Settings of the extraction task (docs/task.md), every one with the paper's default.

    Args:
        horizon: steps per episode; the episode is truncated there (at most ``HORIZON_MAX``, 10,000).
        max_step: largest displacement per axis per step (m); actions in [-1, 1] scale to it.
        workspace_radius: the end effector is kept within this distance of G (m).
        start_offset: reset puts the end effector at G plus U[-offset, offset] per axis (m).
        constraint_force: the constraint constant ``a`` of the gripper reaction (N).
        force_noise_std: Gaussian noise on the sensed force (N); 0 disables it.
        force_bias_std, force_drift_std, force_lag, force_delay, force_quantum: the sensor's
            per-episode bias (std, N), random-walk drift (N per step), first-order lag
            coefficient in [0, 1), delay (whole steps) and quantum (N);
            :mod:`flexdisassembly.physics.perturbations`.
        friction_force, stiffness_hardening, hysteresis: the force law's Coulomb friction
            (N), stiffness change ``k (1 + h d / d_s)`` and unloading loss in [0, 1).
        tracking_gain: the executed move is this times the commanded one.
        force_motion_gain: the sensor reads this times the length of the step's move on
            top of the force (N per m; the robot's is about -40, docs/robot.md).
            Every perturbation (``force_noise_std`` too) is a level or a range ``[lo, hi]``
            from which each episode draws its level uniformly (for robust training).
        extraction_distance: ``d_s``, where extraction happens (m).
        success_distance_tol: success needs ``|d - d_s| <=`` this at the end (m).
        success_angle_deg: success needs ``theta <=`` this at the end (deg).
        terminate_on_success: end the episode as soon as the success condition holds.
        force_limit: end the episode (damage, no success) when ``F_ee`` exceeds it (N); None: off.
        reward: ``"adaptive"`` or ``"fixed"``.
        r_min: ``R_min`` strategy of the normalisation, one of ``R_MIN_STRATEGIES``.
        beta: force weight of the reward.
        k_ref: reference element of the fixed reward (N/m).
    """

    horizon: int = 50
    max_step: float = 0.05
    workspace_radius: float = DEFAULT_WORKSPACE_RADIUS
    start_offset: float = 0.005
    constraint_force: float = DEFAULT_CONSTRAINT_FORCE
    force_noise_std: float | tuple[float, float] = 0.0
    extraction_distance: float = EXTRACTION_DISTANCE
    success_distance_tol: float = 0.10
    success_angle_deg: float = 15.0
    terminate_on_success: bool = False
    force_limit: float | None = None
    reward: str = "adaptive"
    r_min: str = "symmetric"
    beta: float = DEFAULT_BETA
    k_ref: float = DEFAULT_K_REF
    force_bias_std: float | tuple[float, float] = 0.0
    force_drift_std: float | tuple[float, float] = 0.0
    force_lag: float | tuple[float, float] = 0.0
    force_delay: int | tuple[int, int] = 0
    force_quantum: float | tuple[float, float] = 0.0
    friction_force: float | tuple[float, float] = 0.0
    stiffness_hardening: float | tuple[float, float] = 0.0
    hysteresis: float | tuple[float, float] = 0.0
    tracking_gain: float | tuple[float, float] = 1.0
    force_motion_gain: float | tuple[float, float] = 0.0

    def __post_init__(self) -> None:
        check_count("horizon", self.horizon, 1, HORIZON_MAX)
        for name in LEVEL_FIELDS:
            object.__setattr__(self, name, _check_level(name, getattr(self, name), self._bounds(name)))
        _check_positive("max_step", self.max_step)
        _check_positive("workspace_radius", self.workspace_radius)
        _check_nonnegative("start_offset", self.start_offset)
        _check_nonnegative("constraint_force", self.constraint_force)
        _check_positive("extraction_distance", self.extraction_distance)
        _check_positive("success_distance_tol", self.success_distance_tol)
        if not (isinstance(self.success_angle_deg, (int, float)) and 0 < self.success_angle_deg <= 180):
            raise ValueError(f"success_angle_deg: must be in (0, 180] deg, got {self.success_angle_deg!r}")
        if self.force_limit is not None:
            _check_positive("force_limit", self.force_limit)
        if self.reward not in REWARD_MODES:
            raise ValueError(f"reward: unknown mode {self.reward!r}; allowed: {', '.join(REWARD_MODES)}")
        if self.r_min not in R_MIN_STRATEGIES:
            raise ValueError(f"r_min: unknown strategy {self.r_min!r}; allowed: {', '.join(R_MIN_STRATEGIES)}")
        _check_positive("beta", self.beta)
        _check_positive("k_ref", self.k_ref)
        if self.start_offset * math.sqrt(3) > self.workspace_radius:
            raise ValueError(
                f"start_offset: {self.start_offset!r} m puts the start outside the workspace; "
                f"allowed: <= workspace_radius / sqrt(3) = {self.workspace_radius / math.sqrt(3):.4g} m"
            )

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> "TaskConfig":
        """Like the constructor, with a clear error for a misspelt setting."""
        known = {f.name for f in fields(cls)}
        for key in kwargs:
            if key not in known:
                raise TypeError(f"{key}: not a task setting; allowed: {', '.join(sorted(known))}")
        return cls(**kwargs)

    def _bounds(self, name: str) -> tuple[float, bool, float, bool]:
        """``(lo, lo_open, hi, hi_open)`` of a perturbation setting."""
        if name == "force_delay":
            return 0, False, self.horizon, False
        if name == "stiffness_hardening":  # k_eff > 0 everywhere in the workspace
            return -self.extraction_distance / self.workspace_radius, True, 10.0, False
        if name in ("force_lag", "hysteresis"):
            return 0.0, False, 1.0, True
        if name == "tracking_gain":
            return 0.0, True, 2.0, False
        if name == "force_motion_gain":
            return -1000.0, False, 1000.0, False
        return 0.0, False, math.inf, True

    def level_range(self, name: str) -> tuple[float, float]:
        """``(lo, hi)`` of a perturbation setting (``(v, v)`` for a fixed level ``v``)."""
        value = getattr(self, name)
        return tuple(value) if isinstance(value, tuple) else (value, value)

    @property
    def perturbed(self) -> bool:
        """True where a setting beyond the plain fixed ``force_noise_std`` is on: the envs
        then run :mod:`flexdisassembly.physics.perturbations` (else the paper's path, unchanged)."""
        return isinstance(self.force_noise_std, tuple) or any(
            getattr(self, n) != _DEFAULTS[n] for n in LEVEL_FIELDS if n != "force_noise_std")

    @property
    def law_perturbed(self) -> bool:
        """True where the force law or the actuator differs from the paper's."""
        return any(getattr(self, n) != _DEFAULTS[n] for n in LAW_FIELDS + ("tracking_gain",))

    @property
    def noise_max(self) -> float:
        """The largest white-noise level an episode can draw (N)."""
        return self.level_range("force_noise_std")[1]

    @property
    def cos_success_angle(self) -> float:
        return math.cos(math.radians(self.success_angle_deg))

    def reward_spec(self) -> RewardSpec:
        return RewardSpec(
            mode=self.reward,
            r_min=self.r_min,
            beta=self.beta,
            k_ref=self.k_ref,
            extraction_distance=self.extraction_distance,
            constraint_force=self.constraint_force,
            workspace_radius=self.workspace_radius,
        )

    def to_dict(self) -> dict[str, Any]:
        """Every setting, ranges as lists; a perturbation only where it is set (so the
        config, run folders and evaluation cache keys of an unperturbed task stay as they were)."""
        out = asdict(self)
        for name in LEVEL_FIELDS:
            if name != "force_noise_std" and out[name] == _DEFAULTS[name]:
                del out[name]
            elif isinstance(out[name], tuple):
                out[name] = list(out[name])
        return out

    def overrides(self) -> dict[str, Any]:
        """The settings that differ from the defaults (ranges as lists), in field order: what
        a run folder's ``run.yaml`` stores, and ``from_kwargs(**c.overrides()) == c``."""
        return {name: value for name, value in self.to_dict().items() if _plain(value) != _plain(_DEFAULTS[name])}


_DEFAULTS = {f.name: f.default for f in fields(TaskConfig)}


def _plain(value: Any) -> Any:
    """A setting as compared for :meth:`TaskConfig.overrides` (a range as a list)."""
    return list(value) if isinstance(value, tuple) else value


def _check_level(name: str, value: Any, bounds: tuple[float, bool, float, bool]) -> Any:
    """A perturbation setting: a number, or ``[lo, hi]`` with ``lo <= hi``, inside ``bounds``;
    returned as the number or the tuple ``(lo, hi)``."""
    lo, lo_open, hi, hi_open = bounds
    integer = name == "force_delay"
    allowed = f"{'(' if lo_open else '['}{lo:.4g}, {hi:.4g}{')' if hi_open else ']'}"
    kind = "an integer" if integer else "a number"
    error = ValueError(f"{name}: must be {kind} in {allowed} or a range [lo, hi] with lo <= hi inside it, got {value!r}")

    def ok(v: Any) -> bool:
        if isinstance(v, bool) or not isinstance(v, int if integer else (int, float)) or not math.isfinite(v):
            return False
        return (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)

    if isinstance(value, (list, tuple)):
        if len(value) != 2 or not all(ok(v) for v in value) or value[0] > value[1]:
            raise error
        return (int(value[0]), int(value[1])) if integer else (float(value[0]), float(value[1]))
    if not ok(value):
        raise error
    return value


def _check_positive(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value > 0 and math.isfinite(value)):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")


def _check_nonnegative(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value >= 0 and math.isfinite(value)):
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")


def move(ex: Any, ey: Any, ez: Any, ax: Any, ay: Any, az: Any, max_step: float, radius: float) -> tuple[Any, Any, Any]:
    """Apply a normalised action: clip to [-1, 1], scale to ``max_step`` per axis, and
    project back onto the workspace ball of ``radius`` around G.

    A non-finite component counts as 0 (no move on that axis): the numpy envs refuse
    such actions before (:func:`flexdisassembly.validation.finite_actions`); inside a
    compiled JAX step, where nothing can be raised, this is the documented safe action."""
    xp = namespace(ex, ey, ez, ax, ay, az)

    def safe(a: Any) -> Any:
        return xp.where(xp.isfinite(a), xp.clip(a, -1.0, 1.0), 0.0)

    nx = ex + max_step * safe(ax)
    ny = ey + max_step * safe(ay)
    nz = ez + max_step * safe(az)
    norm = xp.sqrt(nx * nx + ny * ny + nz * nz)
    scale = xp.where(norm > radius, radius / xp.where(norm > radius, norm, 1.0), 1.0)
    return nx * scale, ny * scale, nz * scale


#: Sub-steps ("physics ticks") of a move while a force limit is set: 10, the MuJoCo
#: arm's 20 ms ticks per 0.2 s control step.
LIMIT_TICKS = 10


def guarded_move(ex: Any, ey: Any, ez: Any, ax: Any, ay: Any, az: Any, config: "TaskConfig",
                 px: Any, py: Any, pz: Any, k: Any, levels: Levels | None = None) -> tuple[Any, Any, Any, Any]:
    """:func:`move`, checked against ``config.force_limit`` before it is carried out.

    Returns the new position and ``crossed``: whether the move was stopped because its
    next tick would have crossed the limit. Without a limit this is :func:`move` (and
    ``crossed`` is False). With one, the straight path from the current position to the
    target is walked in :data:`LIMIT_TICKS` ticks, the force predicted at each tick
    before it is taken; the end effector stays at the last tick whose force is within
    the limit, and the damage termination ends the episode there. So no state of the
    episode is over the limit (unless it started there): the limit holds, instead of
    being overshot by a tick's growth. Pure and batched like :func:`move`.
    ``levels``: the episodes' perturbations (the move is scaled by their tracking gain,
    the limit checked on their force law), None for the paper's task.
    """
    max_step = config.max_step if levels is None else config.max_step * levels.gain
    nx, ny, nz = move(ex, ey, ez, ax, ay, az, max_step, config.workspace_radius)
    limit = config.force_limit
    if limit is None:
        return nx, ny, nz, False

    xp = namespace(ex, ey, ez, nx, ny, nz, k)
    d0 = xp.sqrt(ex * ex + ey * ey + ez * ez)
    cx, cy, cz = ex, ey, ez
    crossed: Any = False
    for i in range(1, LIMIT_TICKS + 1):
        s = i / LIMIT_TICKS
        tx, ty, tz = (nx, ny, nz) if i == LIMIT_TICKS else (ex + s * (nx - ex), ey + s * (ny - ey), ez + s * (nz - ez))
        predicted = element_force(tx, ty, tz, px, py, pz, k, config.constraint_force, levels, d0,
                                  config.extraction_distance).total
        crossed = crossed | (predicted > limit)  # this tick, and every later one, is not taken
        cx, cy, cz = xp.where(crossed, cx, tx), xp.where(crossed, cy, ty), xp.where(crossed, cz, tz)
    return cx, cy, cz, crossed


def position_ok(distance: Any, extraction_distance: float, tol: float) -> Any:
    """Position part of success: ``|d - d_s| <= tol``."""
    return namespace(distance).abs(distance - extraction_distance) <= tol


def direction_ok(distance: Any, along: Any, cos_tol: float) -> Any:
    """Direction part of success: ``theta <= tol``, i.e. ``e . p >= d cos(tol)`` (and d > 0)."""
    return (along >= distance * cos_tol) & (distance > 0.0)


def success(distance: Any, along: Any, config: TaskConfig) -> Any:
    """docs/task.md success: position within range and direction within the threshold."""
    return position_ok(distance, config.extraction_distance, config.success_distance_tol) & direction_ok(
        distance, along, config.cos_success_angle
    )


def damage(force: Any, crossed: Any, config: TaskConfig) -> Any:
    """The damage termination: the move was stopped before a tick over ``force_limit``
    (``crossed``, :func:`guarded_move`), or the force is over it anyway (a start above
    the limit). False without a limit. Batched."""
    if config.force_limit is None:
        return False
    return crossed | (force > config.force_limit)


def step_outcome(state: Any, t: int, config: TaskConfig, reward_spec: Any, coeffs: Any,
                 crossed: bool = False) -> tuple[float, bool, bool, bool | None]:
    """Reward, termination, truncation and (on the last step, else None) success of one
    step of a single episode, from the force state after the move and whether the move
    was stopped at the force limit (``crossed``).

    Shared by every single-episode env (analytic, MuJoCo) so they end episodes and judge
    success identically; the vector env applies the same rules on arrays.
    """
    force = state.total
    reward = float(reward_spec(state.distance, force, coeffs))
    ok = bool(success(state.distance, state.along, config))
    damaged = bool(damage(force, crossed, config))
    terminated = bool(damaged or (config.terminate_on_success and ok))
    truncated = not terminated and t >= config.horizon
    return reward, terminated, truncated, (ok and not damaged) if (terminated or truncated) else None

"""Rewards of the extraction task (paper section 3.2), as pure batched functions.

* Base reward ``R = alpha d - beta F_ee**2`` (Eq. 3).
* ``alpha(k) = 2 beta k**2 d_s``: along the preferred direction (``F = k d``) the base
  reward is ``beta k**2 (2 d_s d - d**2)``, which peaks exactly at the extraction
  distance ``d = d_s`` for every ``k`` with value ``R_max(k) = beta k**2 d_s**2``.
* Adaptive reward (Eq. 4): ``R_norm = clip(2 (R - R_min) / (R_max - R_min) - 1, -1, 1)``
  with ``alpha``, ``R_min`` and ``R_max`` taken at the element's own ``k``.
* Fixed reward: the same expression with ``alpha``, ``R_min`` and ``R_max`` frozen at
  a reference element ``k_ref`` (50 N/m), whatever the element's real ``k``.

``R_min`` ("the minimum expected reward", unspecified by the paper) is a named
strategy, see :data:`R_MIN_STRATEGIES`. All functions accept numpy or JAX arrays.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

from flexdisassembly._array import namespace
from flexdisassembly.physics.force import DEFAULT_CONSTRAINT_FORCE

#: Extraction distance ``d_s`` (m): where the reward peaks along the ideal line.
EXTRACTION_DISTANCE = 1.0 / 3.0
#: Reference element of the fixed reward (N/m).
DEFAULT_K_REF = 50.0
DEFAULT_BETA = 1.0
DEFAULT_WORKSPACE_RADIUS = 0.5

#: ``R_min`` strategies. ``symmetric``: ``-R_max`` (then ``R_norm = R / R_max``: 0 at the
#: grasp point, 1 at the peak). ``zero``: 0 (the reward at the grasp point; every state
#: that is worse than standing still maps to -1). ``workspace``: the lowest base reward
#: reachable in the workspace, pulling into the constrained zone at the workspace
#: radius (squeezes most states into a sliver near +1).
R_MIN_STRATEGIES = ("symmetric", "zero", "workspace")
REWARD_MODES = ("adaptive", "fixed")


def alpha(k: Any, beta: float = DEFAULT_BETA, extraction_distance: float = EXTRACTION_DISTANCE) -> Any:
    """Progress weight ``alpha(k) = 2 beta k**2 d_s`` (puts the reward peak at ``d_s``)."""
    return 2.0 * beta * k * k * extraction_distance


def base_reward(distance: Any, force: Any, alpha_: Any, beta: float = DEFAULT_BETA) -> Any:
    """Eq. 3: ``R = alpha d - beta F**2``."""
    return alpha_ * distance - beta * force * force


def reward_max(k: Any, beta: float = DEFAULT_BETA, extraction_distance: float = EXTRACTION_DISTANCE) -> Any:
    """Peak of the base reward along the ideal line: ``beta k**2 d_s**2``."""
    return beta * k * k * extraction_distance * extraction_distance


def reward_min(
    k: Any,
    strategy: str = "symmetric",
    *,
    beta: float = DEFAULT_BETA,
    extraction_distance: float = EXTRACTION_DISTANCE,
    constraint_force: float = DEFAULT_CONSTRAINT_FORCE,
    workspace_radius: float = DEFAULT_WORKSPACE_RADIUS,
) -> Any:
    """``R_min(k)`` for a named strategy (see :data:`R_MIN_STRATEGIES`).

    ``workspace``: in the constrained zone ``F = a + 2 k d`` and ``R(d)`` is concave, so
    its minimum over ``d in [0, r]`` is at an end: ``-beta a**2`` (just off G) or the
    value at the workspace radius ``r``.
    """
    xp = namespace(k)
    r_max = reward_max(k, beta, extraction_distance)
    if strategy == "symmetric":
        return -r_max
    if strategy == "zero":
        return 0.0 * r_max
    if strategy == "workspace":
        a_ = alpha(k, beta, extraction_distance)
        r = workspace_radius
        at_radius = a_ * r - beta * (constraint_force + 2.0 * k * r) ** 2
        return xp.minimum(at_radius, -beta * constraint_force**2 + 0.0 * r_max)
    raise ValueError(f"r_min: unknown strategy {strategy!r}; allowed: {', '.join(R_MIN_STRATEGIES)}")


def normalize_reward(r: Any, r_min: Any, r_max: Any) -> Any:
    """Eq. 4: ``clip(2 (R - R_min) / (R_max - R_min) - 1, -1, 1)``."""
    xp = namespace(r, r_min, r_max)
    return xp.clip(2.0 * (r - r_min) / (r_max - r_min) - 1.0, -1.0, 1.0)


class RewardCoefficients(NamedTuple):
    """Per-element constants of the normalised reward, computed once per episode."""

    alpha: Any
    r_min: Any
    r_max: Any


@dataclass(frozen=True)
class RewardSpec:
    """Which reward an environment pays, and its constants.

    Args:
        mode: ``"adaptive"`` (coefficients at the element's ``k``) or ``"fixed"``
            (frozen at ``k_ref``).
        r_min: ``R_min`` strategy, one of :data:`R_MIN_STRATEGIES`.
        beta: force weight.
        k_ref: reference element of the fixed reward (N/m).
        extraction_distance: ``d_s`` (m).
        constraint_force: ``a`` (N), used by the ``workspace`` strategy.
        workspace_radius: workspace radius (m), used by the ``workspace`` strategy.
    """

    mode: str = "adaptive"
    r_min: str = "symmetric"
    beta: float = DEFAULT_BETA
    k_ref: float = DEFAULT_K_REF
    extraction_distance: float = EXTRACTION_DISTANCE
    constraint_force: float = DEFAULT_CONSTRAINT_FORCE
    workspace_radius: float = DEFAULT_WORKSPACE_RADIUS

    def __post_init__(self) -> None:
        if self.mode not in REWARD_MODES:
            raise ValueError(f"reward: unknown mode {self.mode!r}; allowed: {', '.join(REWARD_MODES)}")
        if self.r_min not in R_MIN_STRATEGIES:
            raise ValueError(f"r_min: unknown strategy {self.r_min!r}; allowed: {', '.join(R_MIN_STRATEGIES)}")
        for name in ("beta", "k_ref", "extraction_distance", "workspace_radius"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name}: must be > 0, got {value!r}")
        if not self.constraint_force >= 0:
            raise ValueError(f"constraint_force: must be >= 0, got {self.constraint_force!r}")

    def coefficients(self, k: Any, adaptive: Any = None, k_ref: Any = None) -> RewardCoefficients:
        """``(alpha, R_min, R_max)`` for elements of elastic constant ``k``.

        ``adaptive`` (bool) and ``k_ref`` override the spec's ``mode`` and ``k_ref`` with
        data (arrays): the JAX trainer passes them as arguments of its compiled program,
        so one program serves both reward variants and every ``k_ref``."""
        k_ref = self.k_ref if k_ref is None else k_ref
        if adaptive is None:
            k_eff = k if self.mode == "adaptive" else 0.0 * k + k_ref
        else:
            k_eff = namespace(adaptive, k, k_ref).where(adaptive, k, 0.0 * k + k_ref)
        return RewardCoefficients(
            alpha(k_eff, self.beta, self.extraction_distance),
            reward_min(
                k_eff,
                self.r_min,
                beta=self.beta,
                extraction_distance=self.extraction_distance,
                constraint_force=self.constraint_force,
                workspace_radius=self.workspace_radius,
            ),
            reward_max(k_eff, self.beta, self.extraction_distance),
        )

    def raw(self, distance: Any, force: Any, coeffs: RewardCoefficients) -> Any:
        """Base reward ``R`` (Eq. 3) with this spec's ``alpha``."""
        return base_reward(distance, force, coeffs.alpha, self.beta)

    def __call__(self, distance: Any, force: Any, coeffs: RewardCoefficients) -> Any:
        """Normalised reward ``R_norm`` in [-1, 1] (Eq. 4)."""
        return normalize_reward(self.raw(distance, force, coeffs), coeffs.r_min, coeffs.r_max)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def normalized_reward(distance: Any, force: Any, k: Any, spec: RewardSpec | None = None) -> Any:
    """Convenience: ``R_norm`` at ``(distance, force)`` for elements ``k`` under ``spec``."""
    spec = spec or RewardSpec()
    return spec(distance, force, spec.coefficients(k))

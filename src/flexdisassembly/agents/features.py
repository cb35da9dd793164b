"""Agent-side observation features: what the policy network sees.

``paper`` (default): the environment's observation ``[ex, ey, ez, F_ee, d]``, as in
the paper. An agent with it is memoryless: one force reading cannot tell a stiff,
well-aligned element from a soft, misaligned one (``F / d = k (1 + sin theta)``), so it
cannot find an unknown extraction direction, only hedge.

``local_history``: our extension, built so that an agent trained on the O scenario can
extract along directions and stiffnesses it never saw. Three properties, by construction:

* **memory**: the last ``history`` positions and forces, so the policy can compare
  forces at nearby positions (the information the force-feedback controller uses);
* **rotation equivariance about the vertical**: everything is expressed in a frame
  turned by the current heading ``psi`` (azimuth of the end effector, or of the door
  normal until it is ``heading_radius`` away from G), and the policy's action is turned
  back by ``psi``. An element at 60 deg then looks, once the heading has turned toward
  it, like one at 0 deg;
* **stiffness invariance**: forces enter only as log-ratios to the current force,
  which do not depend on ``k`` (up to the +1 N offset that keeps them finite near G).

``local_estimate``: ``local_delta`` whose frame is turned by an online estimate of the
extraction direction instead of the end effector's azimuth. In front of the element
``F = k d (1 + sin theta)`` and in the constrained zone ``F = a + 2 k d``: both are
linear in the unknown ``k``, so for a candidate direction ``phi`` the remembered
readings give ``k`` estimates whose log-spread is zero at the true ``phi``. A grid
search over the admitted directions picks the least-spread one (ties, when the
readings carry no information, go to the end effector's azimuth), so once the agent
has probed a little, every element looks like ``phi = 0`` to the policy.

Each class computes its features with pure functions of its buffers (``xp`` is
``numpy`` or ``jax.numpy``): the numpy classes hold the buffers of a batch of
episodes (SB3 training, evaluation), :mod:`flexdisassembly.agents.jax_backend.features`
carries the same buffers inside the jitted rollout. One formula, two backends.

The same class serves training (wrapped around a single env, ``n = 1``) and evaluation
(a batch), so the policy sees identical features in both.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from flexdisassembly.physics.force import DEFAULT_CONSTRAINT_FORCE
from flexdisassembly.rewards import EXTRACTION_DISTANCE

FEATURES = ("paper", "local_history", "local_delta", "local_estimate")


def rotate_z(v: Any, angle: Any, xp: Any = np) -> Any:
    """Turn vectors ``v (..., 3)`` by ``angle`` about the vertical (``angle`` broadcast on ``v[..., 0]``)."""
    c, s = xp.cos(angle), xp.sin(angle)
    x, y = v[..., 0], v[..., 1]
    return xp.stack([c * x - s * y, s * x + c * y, v[..., 2]], axis=-1)


class LocalFrameHistory:
    """Batched feature state for ``n`` episodes (see module docstring).

    State: ``pos (n, H, 3)`` and ``force (n, H)`` newest first, heading ``psi (n,)``,
    step ``t (n,)``. The pure methods ``initial``, ``pushed``, ``heading``,
    ``compute`` and ``world`` take and return these arrays for any leading shape and
    array module ``xp``; ``reset`` / ``push`` / ``features`` / ``to_world`` keep
    them on the object (numpy).
    """

    def __init__(self, history: int = 6, heading_radius: float = 0.02, horizon: int = 50,
                 scale: float = EXTRACTION_DISTANCE, clock: bool = True, round_actions: bool = False):
        self.round_actions = bool(round_actions)
        if isinstance(history, bool) or not isinstance(history, int) or history < 2:
            raise ValueError(f"history: must be an integer >= 2, got {history!r}")
        if not heading_radius > 0:
            raise ValueError(f"heading_radius: must be > 0 m, got {heading_radius!r}")
        self.history = history
        self.heading_radius = float(heading_radius)
        self.horizon = int(horizon)
        self.scale = float(scale)
        self.clock = bool(clock)

    @property
    def dim(self) -> int:
        return 3 * self.history + (self.history - 1) + 1 + int(self.clock)

    # -- pure functions of the buffers (numpy or jax.numpy) ------------------------------
    def initial(self, obs: Any, xp: Any = np):
        """Buffers at an episode start: ``(pos, force, psi, t)``."""
        pos = xp.repeat(obs[..., None, :3], self.history, axis=-2)
        force = xp.repeat(obs[..., None, 3], self.history, axis=-1)
        zero = xp.zeros(obs.shape[:-1], dtype=obs.dtype)
        return pos, force, self.heading(pos, force, zero, xp), zero

    def pushed(self, pos: Any, force: Any, psi: Any, t: Any, obs: Any, xp: Any = np):
        """Buffers after one more observation."""
        pos = xp.concatenate([obs[..., None, :3], pos[..., :-1, :]], axis=-2)
        force = xp.concatenate([obs[..., None, 3], force[..., :-1]], axis=-1)
        return pos, force, self.heading(pos, force, psi, xp), t + 1

    def heading(self, pos: Any, force: Any, psi: Any, xp: Any = np) -> Any:
        """Azimuth of the end effector once it is ``heading_radius`` away from G, else ``psi``."""
        del force
        rho = xp.sqrt(pos[..., 0, 0] ** 2 + pos[..., 0, 1] ** 2)
        return xp.where(rho > self.heading_radius, xp.arctan2(pos[..., 0, 1], pos[..., 0, 0]), psi)

    def _clock_of(self, t: Any, xp: Any) -> list:
        return [(t / self.horizon)[..., None]] if self.clock else []

    def compute(self, pos: Any, force: Any, psi: Any, t: Any, xp: Any = np) -> Any:
        """The feature vector ``(..., dim)``."""
        local = rotate_z(pos, -psi[..., None], xp) / self.scale  # (..., H, 3)
        ratios = xp.clip(xp.log((force[..., 1:] + 1.0) / (force[..., :1] + 1.0)), -3.0, 3.0)
        d = xp.sqrt(xp.sum(pos[..., 0, :] ** 2, axis=-1)) / self.scale
        flat = local.reshape(local.shape[:-2] + (3 * self.history,))
        return xp.concatenate([flat, ratios, d[..., None]] + self._clock_of(t, xp), axis=-1).astype(xp.float32)

    def world(self, psi: Any, local_action: Any, xp: Any = np) -> Any:
        """The policy's action turned from the local frame back to the world frame.

        ``round_actions``: the action is first scaled into the unit ball, so a step is at
        most ``max_step`` long in every direction. The env's box lets a diagonal step be
        longer than a straight one, which rewards zig-zagging about the extraction line
        (more progress per step, more force) and is not rotation-invariant."""
        if self.round_actions:
            norm = xp.sqrt(xp.sum(local_action * local_action, axis=-1, keepdims=True))
            local_action = local_action / xp.maximum(norm, 1.0)
        return xp.clip(rotate_z(local_action, psi, xp), -1.0, 1.0).astype(xp.float32)

    # -- stateful numpy front end -------------------------------------------------------
    def reset(self, obs: np.ndarray) -> np.ndarray:
        self.pos, self.force, self.psi, self.t = self.initial(np.asarray(obs, dtype=np.float64))
        return self.features()

    def push(self, obs: np.ndarray) -> np.ndarray:
        self.pos, self.force, self.psi, self.t = self.pushed(
            self.pos, self.force, self.psi, self.t, np.asarray(obs, dtype=np.float64))
        return self.features()

    def features(self) -> np.ndarray:
        return self.compute(self.pos, self.force, self.psi, self.t)

    def to_world(self, local_action: np.ndarray) -> np.ndarray:
        """Turn the policy's action from the local frame back to the world frame."""
        return self.world(self.psi, np.asarray(local_action, dtype=np.float64))


class LocalFrameDeltas(LocalFrameHistory):
    """Like :class:`LocalFrameHistory`, but the memory is pre-digested: for each of the
    last ``history - 1`` steps, the move made (local frame, in units of ``d_s``) and the
    change of ``log(F / d)`` it caused. ``F / d = k (1 + sin theta)`` in front of the
    element, so that change depends on the angle alone, not on ``k``: the signal an
    extremum-seeking controller follows, handed to the network directly.
    """

    min_distance = 0.01  # below 1 cm, F / d is dominated by the start offset

    @property
    def dim(self) -> int:
        return 4 * (self.history - 1) + 2 + int(self.clock)

    def compute(self, pos: Any, force: Any, psi: Any, t: Any, xp: Any = np) -> Any:
        local = rotate_z(pos, -psi[..., None], xp) / self.scale  # (..., H, 3), newest first
        moves = local[..., :-1, :] - local[..., 1:, :]
        moves = moves.reshape(moves.shape[:-2] + (3 * (self.history - 1),))
        d = xp.sqrt(xp.sum(pos * pos, axis=-1))
        g = xp.log((force + 1e-6) / xp.maximum(d, self.min_distance))
        valid = (d[..., :-1] > self.min_distance) & (d[..., 1:] > self.min_distance)
        dg = xp.where(valid, xp.clip(g[..., :-1] - g[..., 1:], -1.0, 1.0), 0.0)
        elevation = pos[..., 0, 2] / xp.maximum(d[..., 0], self.min_distance)
        return xp.concatenate(
            [moves, dg, (d[..., 0] / self.scale)[..., None], elevation[..., None]] + self._clock_of(t, xp), axis=-1
        ).astype(xp.float32)


class LocalFrameEstimate(LocalFrameDeltas):
    """:class:`LocalFrameDeltas` in the frame of an online estimate of the extraction
    direction (module docstring, ``local_estimate``), plus two features saying how sure
    the estimate is: the log-spread of the ``k`` estimates at the best direction and
    the fraction of remembered readings far enough from G to count.

    Args (besides :class:`LocalFrameHistory`'s):
        phi_range_deg: candidate directions ``[lo, hi]`` (deg), the admitted range by default.
        grid_deg: grid spacing of the search (deg).
        constraint_force: the model's constraint constant ``a`` (N) of the constrained zone.
    """

    def __init__(self, history: int = 8, heading_radius: float = 0.02, horizon: int = 50,
                 scale: float = EXTRACTION_DISTANCE, clock: bool = False, round_actions: bool = False,
                 phi_range_deg: tuple[float, float] = (-90.0, 90.0), grid_deg: float = 1.0,
                 constraint_force: float = DEFAULT_CONSTRAINT_FORCE):
        super().__init__(history, heading_radius, horizon, scale, clock, round_actions)
        lo, hi = (float(x) for x in phi_range_deg)
        if not -180.0 <= lo < hi <= 180.0:
            raise ValueError(f"phi_range_deg: need -180 <= lo < hi <= 180 deg, got {phi_range_deg!r}")
        if not 0 < grid_deg <= (hi - lo):
            raise ValueError(f"grid_deg: must be in (0, {hi - lo:g}] deg, got {grid_deg!r}")
        self.grid = np.radians(np.linspace(lo, hi, round((hi - lo) / grid_deg) + 1))
        self.constraint_force = float(constraint_force)

    @property
    def dim(self) -> int:
        return super().dim + 2

    def _spread(self, pos: Any, force: Any, xp: Any):
        """Log-spread of the ``k`` estimates for every candidate direction ``(..., G)``
        and the mask of readings used ``(..., H)`` (numpy: the last result is reused
        for the same buffers, as ``heading`` and ``compute`` both need it)."""
        last = getattr(self, "_last_spread", None)
        if xp is np and last is not None and last[0] is pos and last[1] is force:
            return last[2]
        out = self._spread_of(pos, force, xp)
        if xp is np:
            self._last_spread = (pos, force, out)
        return out

    def _spread_of(self, pos: Any, force: Any, xp: Any):
        grid = xp.asarray(self.grid, dtype=pos.dtype)
        d = xp.sqrt(xp.sum(pos * pos, axis=-1))  # (..., H)
        valid = d > self.min_distance
        px, py = xp.cos(grid), xp.sin(grid)  # (G,)
        along = pos[..., :, None, 0] * px + pos[..., :, None, 1] * py  # (..., H, G)
        dd = d[..., :, None]
        across = xp.sqrt(xp.maximum(dd * dd - along * along, 0.0))
        front = along >= 0
        a = self.constraint_force
        slope = xp.where(front, dd + across, 2.0 * dd)  # F = k * slope + offset
        offset = xp.where(front, 0.0, a)
        logk = xp.log(xp.maximum(force[..., :, None] - offset, 1e-3) / xp.maximum(slope, 1e-9))
        w = valid[..., :, None].astype(pos.dtype)
        n = xp.maximum(xp.sum(w, axis=-2), 1.0)
        mean = xp.sum(w * logk, axis=-2) / n
        var = xp.sum(w * (logk - mean[..., None, :]) ** 2, axis=-2) / n
        return var, valid

    def heading(self, pos: Any, force: Any, psi: Any, xp: Any = np) -> Any:
        fallback = super().heading(pos, force, psi, xp)
        var, valid = self._spread(pos, force, xp)
        grid = xp.asarray(self.grid, dtype=pos.dtype)
        # ties (no information yet) go to the fallback heading
        tie = 1e-6 * (grid - fallback[..., None]) ** 2
        best = grid[xp.argmin(var + tie, axis=-1)]
        enough = xp.sum(valid.astype(pos.dtype), axis=-1) >= 2
        return xp.where(enough, best, fallback)

    def compute(self, pos: Any, force: Any, psi: Any, t: Any, xp: Any = np) -> Any:
        base = super().compute(pos, force, psi, t, xp)
        var, valid = self._spread(pos, force, xp)
        spread = xp.log(xp.min(var, axis=-1) + 1e-6) / 10.0
        used = xp.mean(valid.astype(pos.dtype), axis=-1)
        return xp.concatenate([base, spread[..., None], used[..., None]], axis=-1).astype(xp.float32)



class FeatureWrapper(gym.Wrapper):
    """A single env seen through :class:`LocalFrameHistory` (for training)."""

    def __init__(self, env: gym.Env, features: LocalFrameHistory):
        super().__init__(env)
        self.features = features
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (features.dim,), np.float32)

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return self.features.reset(obs[None])[0], info

    def step(self, action: Any):
        world = self.features.to_world(np.asarray(action)[None])[0]
        obs, reward, term, trunc, info = self.env.step(world)
        return self.features.push(obs[None])[0], reward, term, trunc, info


def make_features(spec: dict[str, Any] | None, horizon: int = 50) -> LocalFrameHistory | None:
    """The feature extractor named by an agent config's ``features`` entry (None: paper)."""
    if not spec or spec.get("type", "paper") == "paper":
        return None
    spec = dict(spec)
    kind = spec.pop("type")
    classes = {"local_history": LocalFrameHistory, "local_delta": LocalFrameDeltas, "local_estimate": LocalFrameEstimate}
    if kind not in classes:
        raise ValueError(f"features: unknown type {kind!r}; allowed: {', '.join(FEATURES)}")
    return classes[kind](horizon=horizon, **spec)

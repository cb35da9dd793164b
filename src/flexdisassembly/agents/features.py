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

The same class serves training (wrapped around a single env, ``n = 1``) and evaluation
(a batch), so the policy sees identical features in both.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from flexdisassembly.rewards import EXTRACTION_DISTANCE

FEATURES = ("paper", "local_history", "local_delta")


class LocalFrameHistory:
    """Batched feature state for ``n`` episodes (see module docstring)."""

    def __init__(self, history: int = 6, heading_radius: float = 0.02, horizon: int = 50,
                 scale: float = EXTRACTION_DISTANCE, clock: bool = True):
        if not isinstance(history, int) or history < 2:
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

    def _clock(self) -> list[np.ndarray]:
        return [(self.t / self.horizon)[:, None]] if self.clock else []

    def reset(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        n = obs.shape[0]
        self.pos = np.repeat(obs[:, None, :3], self.history, axis=1)  # newest first
        self.force = np.repeat(obs[:, None, 3], self.history, axis=1)
        self.psi = np.zeros(n)
        self.t = np.zeros(n)
        self._update_heading(obs)
        return self.features()

    def push(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        self.pos = np.concatenate([obs[:, None, :3], self.pos[:, :-1]], axis=1)
        self.force = np.concatenate([obs[:, None, 3], self.force[:, :-1]], axis=1)
        self.t = self.t + 1
        self._update_heading(obs)
        return self.features()

    def _update_heading(self, obs: np.ndarray) -> None:
        rho = np.hypot(obs[:, 0], obs[:, 1])
        self.psi = np.where(rho > self.heading_radius, np.arctan2(obs[:, 1], obs[:, 0]), self.psi)

    def _rotate(self, v: np.ndarray, angle: np.ndarray) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        while c.ndim < v.ndim - 1:
            c, s = c[..., None], s[..., None]
        x, y = v[..., 0], v[..., 1]
        return np.stack([c * x - s * y, s * x + c * y, v[..., 2]], axis=-1)

    def features(self) -> np.ndarray:
        local = self._rotate(self.pos, -self.psi) / self.scale  # (n, H, 3)
        f = self.force
        ratios = np.clip(np.log((f[:, 1:] + 1.0) / (f[:, :1] + 1.0)), -3.0, 3.0)
        d = np.linalg.norm(self.pos[:, 0], axis=-1) / self.scale
        return np.concatenate([local.reshape(len(d), -1), ratios, d[:, None]] + self._clock(), axis=1).astype(np.float32)

    def to_world(self, local_action: np.ndarray) -> np.ndarray:
        """Turn the policy's action from the local frame back to the world frame."""
        a = self._rotate(np.asarray(local_action, dtype=np.float64), self.psi)
        return np.clip(a, -1.0, 1.0).astype(np.float32)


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

    def features(self) -> np.ndarray:
        n = self.pos.shape[0]
        local = self._rotate(self.pos, -self.psi[:, None]) / self.scale  # (n, H, 3), newest first
        moves = (local[:, :-1] - local[:, 1:]).reshape(n, -1)
        d = np.linalg.norm(self.pos, axis=-1)
        g = np.log((self.force + 1e-6) / np.maximum(d, self.min_distance))
        valid = (d[:, :-1] > self.min_distance) & (d[:, 1:] > self.min_distance)
        dg = np.where(valid, np.clip(g[:, :-1] - g[:, 1:], -1.0, 1.0), 0.0)
        elevation = self.pos[:, 0, 2] / np.maximum(d[:, 0], self.min_distance)
        return np.concatenate(
            [moves, dg, (d[:, 0] / self.scale)[:, None], elevation[:, None]] + self._clock(), axis=1
        ).astype(np.float32)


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
    classes = {"local_history": LocalFrameHistory, "local_delta": LocalFrameDeltas}
    if kind not in classes:
        raise ValueError(f"features: unknown type {kind!r}; allowed: {', '.join(FEATURES)}")
    return classes[kind](horizon=horizon, **spec)

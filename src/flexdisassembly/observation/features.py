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

``local_residual``: a residual policy on a scripted base (:func:`line_pull_action`:
probe 1.5 cm from G, then pull along the estimated line, back onto it in every step);
the policy's action corrects the base's. The base alone is the ``estimate_line``
controller of :mod:`flexdisassembly.baselines`.

Each class computes its features with pure functions of its buffers (``xp`` is
``numpy`` or ``jax.numpy``): the numpy classes hold the buffers of a batch of
episodes (SB3 training, evaluation), :mod:`flexdisassembly.agents.jax_backend.feature_env`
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

#: The designs of this module; ``line_fit`` is in :data:`EXTRA_CLASSES`. Every one exports to ONNX.
FEATURES = ("paper", "local_history", "local_delta", "local_estimate", "local_residual")

#: Default probe of :func:`line_pull_action`: three small moves at 1.5 cm from G (door normal, 20 deg to
#: the side, 45 deg up), readings that fix both the direction and the stiffness for any admitted element.
DEFAULT_PROBE = ((1.0, 0.0, 0.0), (0.9397, 0.3420, 0.0), (0.7071, 0.0, 0.7071))
DEFAULT_PROBE_RADIUS = 0.015


def rotate_z(v: Any, angle: Any, xp: Any = np) -> Any:
    """Turn vectors ``v (..., 3)`` by ``angle`` about the vertical (``angle`` broadcast on ``v[..., 0]``)."""
    c, s = xp.cos(angle), xp.sin(angle)
    x, y = v[..., 0], v[..., 1]
    return xp.stack([c * x - s * y, s * x + c * y, v[..., 2]], axis=-1)


def line_pull_action(pos: Any, psi: Any, t: Any, max_step: float, extraction_distance: float,
                     probe: Any = DEFAULT_PROBE, probe_radius: float = DEFAULT_PROBE_RADIUS, xp: Any = np) -> Any:
    """Normalised action of the estimate-and-pull controller (pure, batched, numpy or jax.numpy).

    For the first ``len(probe)`` steps (``t`` counts the steps since the episode start) move to the
    probe points ``probe_radius * probe[t]`` near G (the readings the direction estimate needs; at
    1.5 cm their excess force ``k d sin(theta)`` is small); afterwards move to the point of the
    **estimated** line (azimuth ``psi``) that is as far out as one step reaches, capped at ``d_s``:
    back onto the line and outward in the same step, so a wide probe costs no force later.

    Args:
        pos: current positions relative to G ``(..., 3)`` (m); psi: estimated direction ``(...)`` (rad);
        t: steps since the episode start ``(...)``; max_step: the task's per-axis step (m).
    """
    probe_pts = xp.asarray(np.asarray(probe, dtype=np.float64) * probe_radius, dtype=pos.dtype)  # (P, 3)
    n_probe = probe_pts.shape[0]
    idx = xp.clip(t, 0, n_probe - 1).astype(np.int32)
    probe_target = probe_pts[idx]
    p = xp.stack([xp.cos(psi), xp.sin(psi), xp.zeros_like(psi)], axis=-1)
    # farthest s with |s p - pos|_inf <= max_step on the axes p moves along
    moving = xp.abs(p) > 1e-6
    safe_p = xp.where(moving, p, 1.0)
    upper = xp.where(moving, (pos + max_step * xp.sign(safe_p)) / safe_p, xp.inf)
    s = xp.clip(xp.min(upper, axis=-1), 0.0, extraction_distance)
    pull_target = s[..., None] * p
    target = xp.where((t < n_probe)[..., None], probe_target, pull_target)
    delta = target - pos
    biggest = xp.max(xp.abs(delta), axis=-1, keepdims=True)
    return delta / xp.maximum(biggest, max_step)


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

    def world(self, psi: Any, local_action: Any, xp: Any = np, pos: Any = None, t: Any = None,
              force: Any = None) -> Any:
        """The policy's action turned from the local frame back to the world frame
        (``pos``, ``t``, ``force``: the buffers, for features whose action depends on them).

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
        return self.world(self.psi, np.asarray(local_action, dtype=np.float64), np, self.pos, self.t, self.force)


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


class LocalFrameResidual(LocalFrameEstimate):
    """``local_residual``: the policy corrects a scripted base instead of acting alone
    (residual policy learning, Silver et al. 2018; Johannink et al. 2019).

    The base is :func:`line_pull_action`: probe near G, then pull along the estimated line,
    going back onto it in every step. The policy's action ``a`` (local frame) is added to it,
    ``world = clip(base + residual_scale * R(psi) a, -1, 1)``, so a policy that outputs 0 is
    the scripted ``estimate_line`` controller and learning only has to find what lowers the
    force further (or keeps success with a noisy sensor). The features are
    :class:`LocalFrameEstimate`'s plus the newest position in the estimate's frame (its
    ``y`` is the offset from the estimated line) and the clock.

    The estimate stops moving from step ``freeze_step`` on: by then the readings that fix it
    (the probe and the first pull steps) are in the memory; later ones lie on one line and
    carry no direction information, so with a noisy sensor the least-spread candidate would
    only follow the noise.

    ``residual_steps``: the residual acts in the first so many steps only (None: in every step);
    afterwards the base alone pulls.

    Args (besides :class:`LocalFrameEstimate`'s): ``probe`` (unit vectors), ``probe_radius`` (m),
    ``residual_scale``, ``freeze_step``, ``residual_steps``, and the task's ``max_step`` and ``extraction_distance``
    (m; checked against the env's where the features are used).
    """

    def __init__(self, history: int = 8, heading_radius: float = 0.02, horizon: int = 50,
                 scale: float = EXTRACTION_DISTANCE, clock: bool = True, round_actions: bool = False,
                 phi_range_deg: tuple[float, float] = (-90.0, 90.0), grid_deg: float = 1.0,
                 constraint_force: float = DEFAULT_CONSTRAINT_FORCE, probe: Any = DEFAULT_PROBE,
                 probe_radius: float = DEFAULT_PROBE_RADIUS, residual_scale: float = 0.5, freeze_step: int = 7,
                 residual_steps: int | None = None, max_step: float = 0.05,
                 extraction_distance: float = EXTRACTION_DISTANCE):
        if round_actions:
            raise ValueError("round_actions: not available with local_residual (the base sets the step length)")
        super().__init__(history, heading_radius, horizon, scale, clock, False, phi_range_deg, grid_deg, constraint_force)
        probe_arr = np.asarray(probe, dtype=np.float64)
        if probe_arr.ndim != 2 or probe_arr.shape[1] != 3 or len(probe_arr) < 1:
            raise ValueError(f"probe: must be a list of 3-vectors, got {probe!r}")
        if not 0.01 < probe_radius < extraction_distance:
            raise ValueError(f"probe_radius: must be in (0.01, {extraction_distance:.3g}) m "
                             f"(readings nearer than 1 cm are not used), got {probe_radius!r}")
        if not 0 <= residual_scale <= 2:
            raise ValueError(f"residual_scale: must be in [0, 2], got {residual_scale!r}")
        if isinstance(freeze_step, bool) or not isinstance(freeze_step, int) or freeze_step < 1:
            raise ValueError(f"freeze_step: must be an integer >= 1, got {freeze_step!r}")
        if residual_steps is not None and (isinstance(residual_steps, bool) or not isinstance(residual_steps, int)
                                           or residual_steps < 1):
            raise ValueError(f"residual_steps: must be an integer >= 1 or null (every step), got {residual_steps!r}")
        if not max_step > 0 or not extraction_distance > 0:
            raise ValueError(f"max_step/extraction_distance: must be > 0 m, got {max_step!r}/{extraction_distance!r}")
        self.probe = probe_arr / np.linalg.norm(probe_arr, axis=-1, keepdims=True)
        self.probe_radius = float(probe_radius)
        self.residual_scale = float(residual_scale)
        self.freeze_step = int(freeze_step)
        self.residual_steps = residual_steps
        self.max_step = float(max_step)
        self.extraction_distance = float(extraction_distance)

    @property
    def dim(self) -> int:
        return super().dim + 3

    def pushed(self, pos: Any, force: Any, psi: Any, t: Any, obs: Any, xp: Any = np):
        pos, force, estimate, t = super().pushed(pos, force, psi, t, obs, xp)
        return pos, force, xp.where(t >= self.freeze_step, psi, estimate), t

    def compute(self, pos: Any, force: Any, psi: Any, t: Any, xp: Any = np) -> Any:
        base = super().compute(pos, force, psi, t, xp)
        here = rotate_z(pos[..., 0, :], -psi, xp) / self.scale
        return xp.concatenate([base, here], axis=-1).astype(xp.float32)

    def base_action(self, pos: Any, psi: Any, t: Any, xp: Any = np) -> Any:
        """The scripted base's action (world frame) for the newest position."""
        return line_pull_action(pos[..., 0, :], psi, t, self.max_step, self.extraction_distance,
                                self.probe, self.probe_radius, xp)

    def world(self, psi: Any, local_action: Any, xp: Any = np, pos: Any = None, t: Any = None,
              force: Any = None) -> Any:
        if pos is None or t is None:
            raise ValueError("local_residual: world() needs the position buffer and the step (pos, t)")
        base = self.base_action(pos, psi, t, xp)
        residual = rotate_z(local_action, psi, xp) * self.residual_scale
        if self.residual_steps is not None:
            residual = xp.where((t < self.residual_steps)[..., None], residual, 0.0)
        return xp.clip(base + residual, -1.0, 1.0).astype(xp.float32)


def check_task_geometry(features: Any, config: Any) -> None:
    """Refuse features whose base action assumes another step or extraction distance than the task's."""
    if config is None:
        return
    for key in ("max_step", "extraction_distance"):
        if hasattr(features, key) and abs(getattr(features, key) - getattr(config, key)) > 1e-9:
            raise ValueError(f"features.{key}: {getattr(features, key)!r} differs from the task's "
                             f"{getattr(config, key)!r}; set it to the task's value")


class FeatureWrapper(gym.Wrapper):
    """A single env seen through :class:`LocalFrameHistory` (for training)."""

    def __init__(self, env: gym.Env, features: LocalFrameHistory):
        super().__init__(env)
        check_task_geometry(features, getattr(env.unwrapped, "config", None))
        self.features = features
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (features.dim,), np.float32)

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return self.features.reset(obs[None])[0], info

    def step(self, action: Any):
        world = self.features.to_world(np.asarray(action)[None])[0]
        obs, reward, term, trunc, info = self.env.step(world)
        return self.features.push(obs[None])[0], reward, term, trunc, info


#: Feature classes of other modules of this package, by type name (``line_fit`` registers itself: it builds
#: on this module, so this module cannot import it; the package's ``__init__`` imports it).
EXTRA_CLASSES: dict[str, type] = {}


def make_features(spec: dict[str, Any] | None, horizon: int = 50) -> LocalFrameHistory | None:
    """The feature extractor named by an agent config's ``features`` entry (None: paper)."""
    if not spec or spec.get("type", "paper") == "paper":
        return None
    spec = dict(spec)
    kind = spec.pop("type")
    classes = {"local_history": LocalFrameHistory, "local_delta": LocalFrameDeltas, "local_estimate": LocalFrameEstimate,
               "local_residual": LocalFrameResidual, **EXTRA_CLASSES}
    if kind not in classes:
        raise ValueError(f"features: unknown type {kind!r}; allowed: {', '.join(FEATURES + tuple(EXTRA_CLASSES))}")
    return classes[kind](horizon=horizon, **spec)

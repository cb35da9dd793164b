"""A force shield: wraps any batched policy so the force stays under a limit.

Each step the wrapped policy proposes a move ``Delta`` (its action times ``max_step``).
The shield keeps the largest fraction ``lambda`` in [0, 1] of that move whose force
bound (:func:`flexdisassembly.safety.bound.force_bound`) stays under the limit, found by
bisection, and commands ``lambda Delta``: the move is shortened, or dropped (hold) when
even a small step could cross the limit. If the sensed force is already above the limit
(sensor noise, a model error, a start beyond it), it backs off: straight toward G, to
the distance where the force along that ray would be ``backoff`` times the limit.

What it knows: the sensed force, its own position and moves (the observation), and the
constraint constant ``a`` (a property of the gripper, not of the element). Its stiffness
estimate ``k_hat`` is the smallest ``F_up / d`` seen in the episode (an upper bound on
``k``), ``F_up`` the largest force a reading may stand for. What it cannot see (sensor
noise, the sensor's dynamics, the arm's tracking error) is its
:class:`~flexdisassembly.safety.margin.ShieldMargin`: upper readings in the bound, and
headroom under the limit (docs/deployment.md). The bound assumes the force model of
docs/task.md and is checked at four points along each move, so a straight move that
bends the angle to ``p`` is bounded on its way, not only at its end. Before the first
reading away from G (``d < probe_distance``) it knows no stiffness and only lets the
tool move out to ``probe_distance`` (it reads stiffness from ``probe_distance / 2`` on).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.baselines.controllers import toward
from flexdisassembly.safety.bound import force_bound
from flexdisassembly.safety.margin import ShieldMargin, for_simulator
from flexdisassembly.task import TaskConfig

#: Points of a move (fractions of it) where the force bound is checked.
PATH_POINTS = (0.25, 0.5, 0.75, 1.0)


class ForceShield:
    """``reset(n)`` / ``__call__(obs (n, 5), info) -> (n, 3)``: ``policy`` with its moves
    shortened so that the force stays at or under ``limit``.

    Args:
        policy: any batched policy (scripted, learned, a :class:`~flexdisassembly.deployment.Policy`).
        limit: the force limit (N), > 0.
        config: task settings: ``max_step`` and the constraint constant ``a`` (docs/task.md's).
        margin: what the shield cannot see (:class:`~flexdisassembly.safety.margin.ShieldMargin`);
            default: the analytic simulator's (0.5 % of the limit for float32
            observations) with the task's ``force_noise_std``. For the robot:
            ``for_simulator("mujoco", config)``.
        backoff: when over the limit, back off to this fraction of it (0.9).
        probe_distance: below this distance from G no stiffness is known yet (5 mm).
        iterations: bisection steps on ``lambda`` (30: below 1e-9 of the move).
    """

    def __init__(self, policy: Any, limit: float, config: TaskConfig | None = None, *, margin: ShieldMargin | None = None,
                 backoff: float = 0.9, probe_distance: float = 0.005, iterations: int = 30):
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not np.isfinite(limit) or limit <= 0:
            raise ValueError(f"shield: the force limit must be a finite number > 0 N, got {limit!r}")
        self.config = config or TaskConfig()
        self.limit = float(limit)
        self.margin = for_simulator("analytic", self.config) if margin is None else margin
        if not isinstance(self.margin, ShieldMargin):
            raise TypeError(f"shield margin: must be a ShieldMargin, got {type(margin).__name__}")
        if not 0 < backoff < 1:
            raise ValueError(f"shield backoff: must be in (0, 1), got {backoff!r}")
        if not probe_distance > 0:
            raise ValueError(f"shield probe_distance: must be > 0 m, got {probe_distance!r}")
        self.policy = policy
        self.backoff = float(backoff)
        self.probe_distance = float(probe_distance)
        self.iterations = int(iterations)
        self.name = f"{getattr(policy, 'name', type(policy).__name__)}+shield{self.limit:g}"

    def reset(self, n: int) -> None:
        self.policy.reset(n)
        self.k_hat = np.full(n, np.inf)
        self.interventions = np.zeros(n, dtype=np.int64)  # steps shortened, held or backed off
        self.backoffs = np.zeros(n, dtype=np.int64)

    def __call__(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        if getattr(self, "k_hat", None) is None or len(self.k_hat) != len(obs):
            raise ValueError(f"shield: call reset({len(obs)}) before a batch of {len(obs)} observations")
        action = np.clip(np.asarray(self.policy(obs, info), dtype=np.float64), -1.0, 1.0)
        e = np.asarray(obs, dtype=np.float64)[:, :3]
        force = self.margin.force_up(np.asarray(obs, dtype=np.float64)[:, 3])
        d = np.linalg.norm(e, axis=-1)
        known = d >= 0.5 * self.probe_distance  # the probe lands on probe_distance, give or take float32
        self.k_hat = np.where(known, np.minimum(self.k_hat, force / np.maximum(d, 1e-300)), self.k_hat)
        step = self.config.max_step * action
        budget = self.limit - self.margin.headroom(self.limit, np.where(np.isfinite(self.k_hat), self.k_hat, 0.0))
        lam = np.ones(len(e))

        # no stiffness known yet: move out no further than probe_distance
        probe = ~np.isfinite(self.k_hat)
        if probe.any():
            lam[probe] = _largest(lambda m: np.linalg.norm(e[probe] + m[:, None] * step[probe], axis=-1)
                                  <= np.maximum(d[probe], self.probe_distance), probe.sum(), self.iterations)
        # known stiffness: the largest fraction whose force bound stays under the budget
        safe = ~probe & (force <= budget)
        if safe.any():
            es, fs, ss, ks, bs = e[safe], force[safe], step[safe], self.k_hat[safe], budget[safe]
            a = self.config.constraint_force
            lam[safe] = _largest(lambda m: np.all([force_bound(es, fs, es + (u * m)[:, None] * ss, ks, a) <= bs
                                                   for u in PATH_POINTS], axis=0), safe.sum(), self.iterations)
        out = lam[:, None] * action
        # over the budget: back off toward G along the ray
        over = ~probe & (force > budget)
        if over.any():
            target = e[over] * (self.backoff * budget[over] / np.maximum(force[over], 1e-300))[:, None]
            out[over] = toward(e[over], target, self.config.max_step)
            self.backoffs[over] += 1
        self.interventions += (lam < 1.0) | over
        return out.astype(np.float32)


def _largest(feasible, n: int, iterations: int) -> np.ndarray:
    """Largest ``lambda`` in [0, 1] with ``feasible(lambda)`` (batched bisection; 0 is
    assumed feasible, 1 is tried first)."""
    one = np.ones(n)
    ok = feasible(one)
    lo, hi = np.where(ok, 1.0, 0.0), one.copy()
    todo = ~ok
    for _ in range(iterations):
        if not todo.any():
            break
        mid = 0.5 * (lo + hi)
        fmid = feasible(mid)
        lo = np.where(todo & fmid, mid, lo)
        hi = np.where(todo & ~fmid, mid, hi)
    return lo


def shielded(policy: Any, limit: float | None, config: TaskConfig | None = None, sim: str = "analytic") -> Any:
    """``policy`` behind a :class:`ForceShield` at ``limit`` N with ``sim``'s margin, or
    unchanged for None."""
    return policy if limit is None else ForceShield(policy, limit, config, margin=for_simulator(sim, config))

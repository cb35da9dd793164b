"""Run a batched policy for a number of test episodes and keep every step.

A policy is anything with ``reset(n)`` and ``__call__(obs, info) -> actions`` (the
scripted controllers, and the agent adapters of :mod:`flexdisassembly.agents`).
Episode ``i`` of ``rollout(..., seed=s)`` is the element a single env draws after
``reset(seed=s + i)``, on every simulator (analytic, JAX, MuJoCo), so two policies evaluated with the same seed
meet the same elements (this is how force ratios to the reference paths are taken).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from flexdisassembly import scenarios
from flexdisassembly.envs.vector import FlexibleExtractionVectorEnv
from flexdisassembly.io import atomic_write_bytes
from flexdisassembly.task import TaskConfig
from flexdisassembly.validation import EPISODES_MAX, ROLLOUT_STEPS_MAX, check_count


@dataclass
class Rollout:
    """Traces of ``n`` episodes of up to ``T = horizon`` steps (index 0 is the reset).

    Steps past an episode's end are zero-filled and masked out by ``active``.
    """

    position: np.ndarray  # (n, T+1, 3) m
    force: np.ndarray  # (n, T+1) true F_ee, N
    sensed_force: np.ndarray  # (n, T+1) N
    distance: np.ndarray  # (n, T+1) m
    theta_deg: np.ndarray  # (n, T+1) deg
    reward: np.ndarray  # (n, T) normalised reward of steps 1..T
    active: np.ndarray  # (n, T) bool, step t+1 belongs to the episode
    success: np.ndarray  # (n,) bool
    damaged: np.ndarray  # (n,) bool, ended by the force limit (info["damaged"])
    length: np.ndarray  # (n,) steps taken
    k: np.ndarray  # (n,) N/m
    phi_deg: np.ndarray  # (n,) deg
    config: TaskConfig = field(default_factory=TaskConfig)
    scenario: str = ""

    @property
    def episodes(self) -> int:
        return int(self.success.shape[0])

    def final(self, name: str) -> np.ndarray:
        """Value of a ``(n, T+1)`` trace on each episode's last step."""
        return getattr(self, name)[np.arange(self.episodes), self.length]

    def save(self, path: str) -> None:
        """Compressed ``.npz`` of every trace, written atomically."""
        import io

        arrays = {k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)}
        buf = io.BytesIO()
        np.savez_compressed(buf, scenario=np.array(self.scenario), **arrays)
        atomic_write_bytes(path, buf.getvalue())


Policy = Any


def _allocate(n: int, horizon: int) -> dict[str, np.ndarray]:
    return {
        "position": np.zeros((n, horizon + 1, 3)),
        "force": np.zeros((n, horizon + 1)),
        "sensed_force": np.zeros((n, horizon + 1)),
        "distance": np.zeros((n, horizon + 1)),
        "theta_deg": np.zeros((n, horizon + 1)),
        "reward": np.zeros((n, horizon)),
        "active": np.zeros((n, horizon), dtype=bool),
        "success": np.zeros(n, dtype=bool),
        "damaged": np.zeros(n, dtype=bool),
        "length": np.zeros(n, dtype=np.int64),
    }


def _record(buf: dict[str, np.ndarray], rows: Any, t: int, obs: np.ndarray, info: dict[str, Any]) -> None:
    buf["position"][rows, t] = obs[..., :3]
    buf["sensed_force"][rows, t] = obs[..., 3]
    buf["force"][rows, t] = info["force"]
    buf["distance"][rows, t] = info["distance"]
    buf["theta_deg"][rows, t] = info["theta_deg"]


def rollout(
    policy: Policy,
    scenario: Any,
    episodes: int,
    *,
    seed: int = 0,
    config: TaskConfig | None = None,
    make_env: Callable[..., Any] | None = None,
) -> Rollout:
    """Run ``episodes`` test episodes of ``policy`` on ``scenario``.

    Args:
        policy: batched policy (``reset(n)``, ``__call__(obs, info)``).
        scenario: any scenario form.
        episodes: number of episodes, in [1, ``EPISODES_MAX``] with ``episodes * (horizon + 1)``
            at most ``ROLLOUT_STEPS_MAX`` (the traces are kept).
        seed: episode ``i`` uses seed ``seed + i``.
        config: task settings (default: docs/task.md's).
        make_env: ``None`` for the analytic task (all episodes at once in the vector
            env), or a factory ``make_env(scenario, **settings) -> gymnasium.Env`` of a
            single env with the same observation and info keys (the MuJoCo robot);
            its episodes run one after another.
    """
    check_count("episodes", episodes, 1, EPISODES_MAX)
    scen = scenarios.parse(scenario)
    cfg = config or TaskConfig()
    settings = cfg.to_dict()
    n, horizon = int(episodes), cfg.horizon
    if n * (horizon + 1) > ROLLOUT_STEPS_MAX:  # the traces below are allocated up front
        raise ValueError(f"episodes: {n:,} episodes of horizon {horizon:,} keep {n * (horizon + 1):,} steps of traces; "
                         f"allowed: episodes * (horizon + 1) <= {ROLLOUT_STEPS_MAX:,}")
    buf = _allocate(n, horizon)
    if make_env is None:
        k, phi = _rollout_vector(policy, scen, n, seed, settings, buf)
    else:
        k, phi = _rollout_single(policy, scen, n, seed, settings, buf, make_env)
    return Rollout(k=k, phi_deg=phi, config=cfg, scenario=scen.name, **buf)


def _rollout_vector(policy, scen, n, seed, settings, buf):
    env = FlexibleExtractionVectorEnv(n, scen, **settings)
    obs, info = env.reset(seed=seed)
    _record(buf, slice(None), 0, obs, info)
    k, phi = info["k"].copy(), info["phi_deg"].copy()
    policy.reset(n)
    alive = np.ones(n, dtype=bool)
    for t in range(1, settings["horizon"] + 1):
        actions = policy(obs, info)
        obs, reward, term, trunc, info = env.step(actions)
        rows = np.flatnonzero(alive)
        _record(buf, rows, t, obs[rows], {key: info[key][rows] for key in ("force", "distance", "theta_deg")})
        buf["reward"][rows, t - 1] = reward[rows]
        buf["active"][rows, t - 1] = True
        buf["length"][rows] = t
        ended = alive & (term | trunc)
        if ended.any():
            buf["success"][ended] = info["success"][ended]
            buf["damaged"][ended] = info.get("damaged", np.zeros(n, dtype=bool))[ended]
            alive &= ~ended
            if not alive.any():
                break
    return k, phi


def _rollout_single(policy, scen, n, seed, settings, buf, make_env):
    env = make_env(scen, **settings)
    k, phi = np.zeros(n), np.zeros(n)
    try:
        for i in range(n):
            obs, info = env.reset(seed=seed + i)
            k[i], phi[i] = info["k"], info["phi_deg"]
            _record(buf, i, 0, obs, info)
            policy.reset(1)
            for t in range(1, settings["horizon"] + 1):
                batch_info = {key: np.asarray([v]) for key, v in info.items() if np.isscalar(v)}
                action = policy(obs[None, :], batch_info)[0]
                obs, reward, term, trunc, info = env.step(action)
                _record(buf, i, t, obs, info)
                buf["reward"][i, t - 1] = reward
                buf["active"][i, t - 1] = True
                buf["length"][i] = t
                if term or trunc:
                    buf["success"][i] = bool(info.get("success", False))
                    buf["damaged"][i] = bool(info.get("damaged", False))
                    break
    finally:
        env.close()
    return k, phi

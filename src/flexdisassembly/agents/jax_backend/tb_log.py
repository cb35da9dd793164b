"""TensorBoard scalars of JAX runs, in the layout and names of the SB3 backend's logs.

Each seed's run folder gets ``tb/run_1`` (SB3 writes ``tb/run_1`` too), with, per logging
interval (one trainer chunk): ``rollout/ep_rew_mean`` (mean episode return of the episodes
finished in the interval; SB3 averages its last 100 episodes), ``rollout/success_rate``,
``rollout/ep_mean_step_reward`` (the curve.csv column) and ``time/fps`` (env steps per
second of this seed), and the losses of the interval's updates under SB3's ``train/*`` names
(the agent's ``metrics``, summed inside the compiled chunk: ``train/policy_loss``,
``train/value_loss``, ``train/entropy_loss``, ``train/approx_kl``, ``train/clip_fraction``,
``train/learning_rate`` for PPO; ``train/actor_loss``, ``train/critic_loss``, ``train/ent_coef``,
``train/ent_coef_loss`` for SAC; ``train/actor_loss``, ``train/critic_loss`` for DDPG), each
the mean over the interval's updates (none before SAC/DDPG's ``learning_starts``: no row). Written with tensorboardX (the ``jax`` extra; no torch, no
TensorFlow); without it the run trains as before and says once that it writes no logs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from flexdisassembly.agents.jax_backend.common import METRICS_COUNT
from flexdisassembly.progress import say

TB_DIR = "tb"
TB_RUN = "run_1"


class ScalarLogs:
    """One TensorBoard writer per seed of a JAX training group."""

    def __init__(self, run_dirs: list[Path]):
        try:
            from tensorboardX import SummaryWriter
        except ImportError:
            say("TensorBoard: no scalars for this JAX run; install tensorboardX (pip install 'flexdisassembly[jax]')")
            self.writers: list[Any] = []
            return
        self.writers = [SummaryWriter(str(Path(d) / TB_DIR / TB_RUN), flush_secs=30) for d in run_dirs]

    def add(self, step: int, stats: Any, fps: float, metrics: dict[str, Any] | None = None) -> None:
        """Log one interval: ``stats`` is the trainer's per-seed EpisodeStats (numpy),
        ``metrics`` the per-seed loss sums and their count (``METRICS_COUNT``)."""
        for i, w in enumerate(self.writers):
            count = float(metrics[METRICS_COUNT][i]) if metrics else 0.0
            for name, total in sorted((metrics or {}).items()):
                if name != METRICS_COUNT and count:
                    w.add_scalar(f"train/{name}", float(total[i]) / count, step)
            eps = float(stats.episodes[i])
            if eps:
                w.add_scalar("rollout/ep_rew_mean", float(stats.return_sum[i]) / eps, step)
                w.add_scalar("rollout/success_rate", float(stats.success_sum[i]) / eps, step)
                w.add_scalar("rollout/ep_mean_step_reward", float(stats.mean_reward_sum[i]) / eps, step)
            w.add_scalar("time/fps", fps, step)

    def close(self) -> None:
        for w in self.writers:
            w.close()
        self.writers = []

"""TensorBoard scalars of JAX runs, in the layout and names of the SB3 backend's logs.

Each seed's run folder gets ``tb/run_1`` (SB3 writes ``tb/run_1`` too), with, per logging
interval (one trainer chunk): ``rollout/ep_rew_mean`` (mean episode return of the episodes
finished in the interval; SB3 averages its last 100 episodes), ``rollout/success_rate``,
``rollout/ep_mean_step_reward`` (the curve.csv column) and ``time/fps`` (env steps per
second of this seed). Written with tensorboardX (the ``jax`` extra; no torch, no
TensorFlow); without it the run trains as before and says once that it writes no logs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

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

    def add(self, step: int, stats: Any, fps: float) -> None:
        """Log one interval: ``stats`` is the trainer's per-seed EpisodeStats (numpy)."""
        for i, w in enumerate(self.writers):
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

"""What the paper's protocol consists of: its targets, the Figure 2 experiment, and a
family of runs (:class:`RunSpec`). :class:`~flexdisassembly.experiments.protocol.Protocol`
turns them into jobs; the target modules (:mod:`flexdisassembly.experiments.targets`)
read the results back by the same specs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

TARGETS = ("table2", "fig2", "forces", "curves")
FIG2_TESTS = ("k=10,phi=0", "k=50,phi=0", "k=100,phi=0", "k=200,phi=0")
#: Fig. 2: (group, training scenario, reward) - the paper's k = 50 and a spread of k.
FIG2_TRAIN = (
    ("fig2-k50-fixed", "k=50,phi=0", "fixed"),
    ("fig2-k50-adaptive", "k=50,phi=0", "adaptive"),
    ("fig2-k10to200-fixed", "k=10:200,phi=0", "fixed"),
    ("fig2-k10to200-adaptive", "k=10:200,phi=0", "adaptive"),
)
BASELINES = ("force_feedback", "ideal", "deg45")


@dataclass(frozen=True)
class RunSpec:
    """A family of runs (every seed) and how it is tested."""

    algo: str
    group: str
    scenario: str
    tests: tuple[str, ...]
    keep: tuple[str, ...] = ()
    task: tuple[tuple[str, Any], ...] = ()


__all__ = ["BASELINES", "FIG2_TESTS", "FIG2_TRAIN", "TARGETS", "RunSpec"]

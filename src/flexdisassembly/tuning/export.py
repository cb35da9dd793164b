"""The best trial of a study as an agent config (what ``train --config`` and
``reproduce --config ALGO=FILE`` read): the shipped config of the algorithm with the
study's fixed settings and the best trial's parameters on top, and a header saying
where it came from."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from flexdisassembly.agents.run_config import default_hyperparameters
from flexdisassembly.io import atomic_write_text
from flexdisassembly.tuning import storage as storage_mod


def best_config(study: Any, algo: str, space_fixed: dict[str, Any]) -> tuple[dict[str, Any], Any]:
    from optuna.trial import TrialState

    done = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    if not done:
        raise ValueError(f"--export: study {study.study_name!r} has no completed trial yet")
    best = max(done, key=lambda t: t.value)
    hp = default_hyperparameters(algo)
    hp.update(space_fixed)
    hp.update(best.params)
    return hp, best


def export_best(study: Any, job: Any, path: str | Path) -> Path:
    """Write the best config of ``job``'s study to ``path``; return the path."""
    hp, best = best_config(study, job.algo, job.search_space().fixed)
    attrs = best.user_attrs
    origin = " (the shipped config, Table 1)" if "baseline" in attrs else ""
    header = [
        f"# {job.algo.upper()} config tuned by `flexdis tune` (study {job.study!r}, {describe_storage(job.storage)}).",
        f"# Best of {sum(1 for t in study.get_trials(deepcopy=False) if t.state.name == 'COMPLETE')} completed trials: "
        f"trial {best.number}{origin}, score {best.value:.4f} = mean reward {attrs.get('mean_reward', float('nan')):.4f}"
        f" + success {attrs.get('success_rate', float('nan')):.4f}",
        f"# on {job.episodes} validation episodes of {job.scenario} after {job.steps:,} training steps (seed "
        f"{attrs.get('seed', '?')}). Use: flexdis train --algo {job.algo} --config THIS_FILE ...",
        f"# or flexdis reproduce ... --config {job.algo}=THIS_FILE. Tuned keys: {', '.join(sorted(best.params))}.",
    ]
    text = "\n".join(header) + "\n" + yaml.safe_dump(hp, sort_keys=False)
    return atomic_write_text(path, text)


def describe_storage(url: str) -> str:
    return storage_mod.describe(url)

"""``flexdis tune --backend jax``: a batch of trials trained as one population per program.

A worker takes the study's lock, asks Optuna for up to ``--population`` trials (what
:func:`~flexdisassembly.tuning.study.plan` says the study needs: the queue, retries, new
trials up to ``--trials``), releases the lock and groups the trials by their *structure*
(the hyperparameters that shape the compiled program: ``n_steps``, ``batch_size``,
``n_epochs``, ``net_arch``, ...). Each group trains in one call of the JAX trainer
(:func:`~flexdisassembly.agents.jax_backend.train_seeds`): the numeric hyperparameters
(``DATA_KEYS`` of the agent, e.g. PPO's learning rate, gamma, gae_lambda, clip_range,
ent_coef, vf_coef, max_grad_norm) are data of the training state, vmapped over the
members with their seeds, so one program compiled once per structure trains them all.

Pruning: after every chunk of ``eval_every`` steps, each live member's current policy
plays the validation episodes of the SB3 path (:data:`~.objective.VALIDATION_SEED`, the
same env settings); all report, then the space file's pruner decides for each (the
population pruner of :mod:`~flexdisassembly.tuning.pruners` compares a batch as a whole).
A pruned member is told PRUNED at once (``pruned.json`` in its folder). Its slot is **not
refilled**: the members share the iteration counter (warm-up, learning-rate schedule), so a
newcomer would start mid-schedule. Instead the group is **compacted**: the program stops
after that chunk and the survivors go on as a smaller group from the chunk's checkpoints,
so the pruned members' remaining steps are not computed; unless that saves fewer than
:data:`COMPACT_MIN_STEPS` env steps (a new size compiles) and the smaller size was not
run before in this process: then the pruned train on in the program, unscored.

Checkpoints: every chunk each member's state is saved in its folder, so a batch of retries
(a killed worker's trials: same slots, seeds and folders) resumes from the last chunk;
retries are grouped by structure and checkpoint chunk, so new trials (no checkpoint) and
retries of another chunk train in their own groups.
"""

from __future__ import annotations

import json
import math
import warnings
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from flexdisassembly.agents.policy_file import NumpyPolicy
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.agents.run_folder import JAX_CHECKPOINT_FILE
from flexdisassembly.evaluation.evaluate import evaluate_policy
from flexdisassembly.evaluation.runs import evaluation_config
from flexdisassembly.io import atomic_write_json
from flexdisassembly.progress import Progress, is_quiet
from flexdisassembly.tuning.objective import (
    PRUNED_FILE,
    RETRY_OF,
    VALIDATION_SEED,
    objective_value,
    root_number,
    score_run,
    trial_dir,
)
from flexdisassembly.tuning.storage import study_lock

DEFAULT_POPULATION = 8
#: Compaction stops the program and starts the survivors' smaller one, which compiles unless this
#: process built that size before (measured in the 64-trial x 300k PPO study: 6.7 s and 14.1 s for
#: groups of 4 and 7, while 32 members train 26,645 env steps/s: docs/tuning.md): a pruning that would
#: save fewer env steps than this (members pruned x steps left each, about 11 s of training) lets the
#: pruned train on instead.
COMPACT_MIN_STEPS = 300_000
#: ``programs.jsonl`` in the study folder: one line per program run (members, steps from, to), the
#: env steps a study computed (benchmarks/tune_pruning_saving.py sums them).
PROGRAMS_FILE = "programs.jsonl"
_SIZES: set[tuple[str, int]] = set()  # (structure, members) of the programs this process has run


def ask_batch(study: Any, job: Any, space: Any, plan_fn: Any) -> list[tuple[Any, dict[str, Any]]]:
    """Up to ``job.population`` trials the study needs, asked now (call with the study lock held)."""
    batch = []
    while len(batch) < job.population:
        nxt = plan_fn(study.get_trials(deepcopy=False), job.trials)
        if nxt is None:
            break
        if nxt.action == "retry":
            study.enqueue_trial(nxt.params, user_attrs={RETRY_OF: nxt.root, "attempt": nxt.attempt})
        with warnings.catch_warnings():  # "heartbeat is supposed to be used with optimize": train_group runs them
            warnings.filterwarnings("ignore", message="Heartbeat of storage")
            trial = study.ask()
        batch.append((trial, space.suggest(trial)))
    return batch


def _structure_key(rc: RunConfig) -> str:
    from flexdisassembly.agents.jax_backend.trainer import structure  # lazy: the JAX backend (XLA_FLAGS first)

    return json.dumps(structure(rc), sort_keys=True, default=repr)


def member_config(job: Any, trial: Any, hp: dict[str, Any]) -> RunConfig:
    """The run of a trial: seed ``job.seed + slot``, backend jax (what ``--export`` + ``train`` reproduce)."""
    return RunConfig(algo=job.algo, scenario=job.scenario, steps=job.steps, seed=job.seed + root_number(trial),
                     backend="jax", hyperparameters=hp, task=dict(job.task))


def run_batch(study: Any, job: Any, batch: list[tuple[Any, dict[str, Any]]]) -> None:
    """Train ``batch`` (grouped by structure and by the chunk of a retry's checkpoint: retries that
    stopped at one chunk resume together, apart from new trials and from retries of another chunk),
    score and tell each trial."""
    from flexdisassembly.agents.jax_backend.trainer import checkpoint_chunk  # lazy: the JAX backend (XLA_FLAGS first)

    groups: dict[tuple[str, int | None], list[tuple[Any, RunConfig]]] = {}
    for trial, hp in batch:
        rc = member_config(job, trial, hp)
        d = trial_dir(job.out, root_number(trial))
        trial.set_user_attr("run_dir", str(d))
        trial.set_user_attr("seed", rc.seed)
        groups.setdefault((_structure_key(rc), checkpoint_chunk(d)), []).append((trial, rc))
    for members in groups.values():
        train_group(study, job, members)


def _decide(study: Any, members: list[tuple[Any, RunConfig]], dirs: list[Any], scores: dict[int, float],
            step: int) -> list[int]:
    """Ask the pruner about every member scored at ``step`` (all have reported: the population
    pruner compares a batch as a whole, :mod:`~flexdisassembly.tuning.pruners`). The pruned ones
    are told PRUNED at once and lose their checkpoint; returns them."""
    import optuna

    pruned = []
    for i in sorted(scores):
        trial = members[i][0]
        if trial.should_prune():
            pruned.append(i)
            atomic_write_json(dirs[i] / PRUNED_FILE, {"step": step, "score": scores[i], "trial": trial.number})
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
            (dirs[i] / JAX_CHECKPOINT_FILE).unlink(missing_ok=True)  # a pruned trial is never retried
    return pruned


def train_group(study: Any, job: Any, members: list[tuple[Any, RunConfig]]) -> None:
    """One structure's members: trained together; after a chunk that prunes some of them the
    program stops and the survivors go on as a smaller group from that chunk's checkpoints
    (compaction: the pruned members' steps are not computed). Pruned ones are told at once, the
    rest when they finish."""
    import optuna
    from optuna.storages._heartbeat import get_heartbeat_thread  # lazy: optuna; what study.optimize uses per trial

    from flexdisassembly.agents.jax_backend import train_seeds  # lazy: the JAX backend (XLA_FLAGS first)

    dirs = [trial_dir(job.out, root_number(t)) for t, _ in members]
    live = [True] * len(members)
    cfg = evaluation_config(members[0][1])
    group = list(range(len(members)))  # the members of the program now running
    shape, at = _structure_key(members[0][1]), [0]  # the structure; the step the running program reached

    def on_chunk(step: int, policies: list[dict[str, Any]]) -> bool:
        at[0] = step
        scores = {}
        for i, arrays in zip(group, policies):
            if not live[i]:  # pruned earlier, trained on since compacting did not pay
                continue
            trial, rc = members[i]
            metrics, _ = evaluate_policy(NumpyPolicy(arrays, rc.task.horizon), rc.scenario, job.eval_episodes,
                                         seed=VALIDATION_SEED, config=cfg)
            scores[i] = objective_value(metrics)
            trial.report(scores[i], step)
        for i in _decide(study, members, dirs, scores, step):
            live[i] = False
        left = [i for i in group if live[i]]
        worth = (len(group) - len(left)) * (job.steps - step) >= COMPACT_MIN_STEPS or (shape, len(left)) in _SIZES
        return len(left) == len(group) or not (worth or not left)  # False: stop, the survivors resume as a group

    with ExitStack() as beats:
        for trial, _ in members:  # heartbeats, so a killed worker's trials are failed and retried
            beats.enter_context(get_heartbeat_thread(trial._trial_id, study._storage))
        try:
            while group:
                start = at[0]
                _SIZES.add((shape, len(group)))
                results = train_seeds([members[i][1] for i in group], [dirs[i] for i in group], log_every=job.eval_every,
                                      progress=_quiet, on_chunk=on_chunk, checkpoint_every=1)  # a checkpoint every chunk
                stopped = any(r is None for r in results)
                _log_program(job, [members[i][0].number for i in group], start, at[0] if stopped else job.steps)
                if not stopped:
                    break
                group = [i for i in group if live[i]]
        except Exception as exc:  # the group's trials fail with the reason (kept, not retried); the batch goes on
            for i, (trial, _) in enumerate(members):
                if live[i]:
                    trial.set_user_attr("error", f"{type(exc).__name__}: {exc}"[:2000])
                    study.tell(trial, state=optuna.trial.TrialState.FAIL)
            return
        for i, d in enumerate(dirs):  # a pruned member trained on (compacting did not pay) checkpointed again
            if not live[i]:
                (d / JAX_CHECKPOINT_FILE).unlink(missing_ok=True)
        for i, (trial, rc) in enumerate(members):
            if live[i]:
                value = score_run(trial, dirs[i], rc, job)
                if math.isfinite(value):
                    study.tell(trial, value)
                else:
                    trial.set_user_attr("error", f"ValueError: objective: the score is {value} (not finite)")
                    study.tell(trial, state=optuna.trial.TrialState.FAIL)


def _log_program(job: Any, numbers: list[int], start: int, end: int) -> None:
    """Append a program's line to the study folder's :data:`PROGRAMS_FILE` (from: 0 also for a resumed retry)."""
    with open(Path(job.out) / PROGRAMS_FILE, "a", encoding="utf-8") as f:
        f.write(json.dumps({"trials": numbers, "from": start, "to": end}) + "\n")


def _quiet(line: str) -> None:
    """The trainer's per-chunk lines are not shown: the worker's bar counts trials."""


def run_population_worker(job: Any, open_study: Any, fail_stale: Any, plan_fn: Any) -> dict[str, Any]:
    """Populations of ``job``'s study until it needs no more trials; what this worker ran."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING if is_quiet() else optuna.logging.INFO)
    space = job.search_space()
    study = open_study(job)
    lock = study_lock(job.storage, job.study)
    ran: list[int] = []
    finished = sum(1 for t in study.get_trials(deepcopy=False) if t.state.is_finished())
    bar = Progress(f"tune {job.study}" + (f" worker {job.worker}" if job.worker else ""), job.trials, unit="trials",
                   every_s=0.0, start=finished)
    try:
        while True:
            with lock.held():
                fail_stale(study)
                batch = ask_batch(study, job, space, plan_fn)
            if not batch:
                break
            ran += [t.number for t, _ in batch]
            run_batch(study, job, batch)
            bar.update(sum(1 for t in study.get_trials(deepcopy=False) if t.state.is_finished()))
    finally:
        bar.close()
        lock.close()
    return {"worker": job.worker, "trials": ran}

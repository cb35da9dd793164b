"""A study and its workers: exactly ``--trials`` trials, however many workers share it.

Each worker loops: take the study's lock (:func:`~flexdisassembly.tuning.storage.study_lock`),
fail trials whose heartbeat stopped, decide what the study needs next
(:func:`plan`), create or pop that trial, release the lock as the trial starts, run
it. What the study needs, in order:

1. a trial waiting in the queue (the Table 1 baseline enqueued at creation, a retry, or
   one a user enqueued);
2. a retry of a trial that did not end by itself: interrupted (Ctrl-C) or killed (its
   heartbeat stopped). The retry has the same parameters, slot, run folder and seed,
   and resumes the folder's last checkpoint; at most :data:`MAX_ATTEMPTS` attempts;
3. a new trial, while the study has fewer than ``--trials`` slots (a slot: a trial
   that is not a retry, in any state; one that raised an error keeps its slot, so a
   broken config cannot loop forever);
4. nothing: the worker stops.

Rerunning the same command therefore resumes the study: finished trials are kept,
interrupted ones are retried from their checkpoints, and new ones are added up to
``--trials``.
"""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass, field
from typing import Any

from flexdisassembly.experiments.jobs import _limit_threads
from flexdisassembly.progress import Progress, is_quiet
from flexdisassembly.tuning.objective import RETRY_OF, root_number, run_trial
from flexdisassembly.tuning.population import run_population_worker
from flexdisassembly.tuning.space import SearchSpace
from flexdisassembly.tuning.storage import make_storage, study_lock

MAX_ATTEMPTS = 3
#: User attributes our objective sets on a failed trial, telling how it ended.
ERROR, INTERRUPTED = "error", "interrupted"
FINGERPRINT = "flexdis"


@dataclass(frozen=True)
class TuneJob:
    """One tuning worker (picklable: what an executor sends to a process or Ray task)."""

    algo: str
    scenario: str
    trials: int
    steps: int
    storage: str
    study: str
    out: str
    space: dict[str, Any]
    seed: int = 0
    eval_every: int = 0
    eval_episodes: int = 10
    episodes: int = 50
    task: tuple[tuple[str, Any], ...] = ()
    space_source: str = ""
    worker: int = 0
    backend: str = "sb3"
    population: int = 8

    @property
    def name(self) -> str:
        return f"tune worker {self.worker} ({self.study})"

    def search_space(self) -> SearchSpace:
        return SearchSpace.from_dict(self.algo, self.space, self.space_source, self.backend)

    def fingerprint(self) -> dict[str, Any]:
        """What must not change between reruns of one study (``--trials`` and ``--population``
        may; ``backend`` is absent for sb3, so studies made before it existed resume)."""
        backend = {} if self.backend == "sb3" else {"backend": self.backend}
        return {**backend, "algo": self.algo, "scenario": self.scenario, "steps": self.steps, "seed": self.seed,
                "eval_every": self.eval_every, "eval_episodes": self.eval_episodes, "episodes": self.episodes,
                "task": dict(self.task), "space": self.space}


@dataclass
class Plan:
    action: str  # "pop", "retry", "new"
    root: int | None = None
    params: dict[str, Any] = field(default_factory=dict)
    attempt: int = 1


def plan(trials: list[Any], n_trials: int) -> Plan | None:
    """What the study needs next (see the module doc), from its trials."""
    from optuna.trial import TrialState

    if any(t.state == TrialState.WAITING for t in trials):
        return Plan("pop")
    attempts: dict[int, list[Any]] = {}
    for t in sorted(trials, key=lambda t: t.number):
        attempts.setdefault(root_number(t), []).append(t)
    for root in sorted(attempts):
        last = attempts[root][-1]
        if last.state == TrialState.FAIL and ERROR not in last.user_attrs and len(attempts[root]) < MAX_ATTEMPTS:
            return Plan("retry", root, dict(last.params), len(attempts[root]) + 1)
    slots = sum(1 for t in trials if RETRY_OF not in t.user_attrs)
    if slots < n_trials:
        return Plan("new")
    return None


def _sampler(job: TuneJob, space: SearchSpace):
    from flexdisassembly.tuning.sampler import TrialSeededTPE  # lazy: optuna (extra `tune`), imported by the sampler

    return TrialSeededTPE(seed=job.seed, n_startup_trials=space.sampler["n_startup_trials"])


def _pruner(job: TuneJob, space: SearchSpace):
    """The space file's pruner (``pruner.type``, see :mod:`~flexdisassembly.tuning.space`); steps are env steps
    per trial, reported every ``eval_every``."""
    import optuna

    p = space.pruner
    warmup = p["n_warmup_evaluations"]
    if p["type"] == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=p["n_startup_trials"], n_warmup_steps=warmup * job.eval_every + 1)
    if p["type"] == "successive_halving":
        from flexdisassembly.tuning.pruners import PopulationHalving  # lazy: optuna (extra `tune`)

        return PopulationHalving(first_rung=max(1, warmup), reduction_factor=p["reduction_factor"])
    # Optuna's Hyperband counts env steps: its first rung a little before the first report (a population's chunks
    # are whole iterations, so its reports fall a little off multiples of eval_every)
    first_rung = max(1, int(max(1, warmup) * job.eval_every * 0.9))
    return optuna.pruners.HyperbandPruner(min_resource=first_rung, max_resource=job.steps,
                                          reduction_factor=p["reduction_factor"])


def fail_stale(study: Any) -> None:
    """Fail the running trials whose worker stopped sending heartbeats (then :func:`plan` retries them)."""
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)


def open_study(job: TuneJob, create: bool = False):
    """The study of ``job`` (created, with the Table 1 baseline queued, if ``create``)."""
    import optuna

    space = job.search_space()
    storage = make_storage(job.storage)
    kwargs = dict(study_name=job.study, storage=storage, sampler=_sampler(job, space), pruner=_pruner(job, space))
    if not create:
        return optuna.load_study(**kwargs)
    lock = study_lock(job.storage, job.study)
    try:
        with lock.held():
            study = optuna.create_study(direction="maximize", load_if_exists=True, **kwargs)
            if study.direction != optuna.study.StudyDirection.MAXIMIZE:
                raise ValueError(f"--study: {job.study!r} exists and minimises; it is not a flexdis tune study")
            stored = study.user_attrs.get(FINGERPRINT)
            mine = job.fingerprint()
            if stored is None:
                if study.trials:
                    raise ValueError(f"--study: {job.study!r} already holds trials of another program; use another --study")
                study.set_user_attr(FINGERPRINT, mine)
                study.set_user_attr("space_source", job.space_source)
                study.enqueue_trial(space.baseline(), user_attrs={"baseline": f"configs/agents/{job.algo}.yaml"})
            elif stored != mine:
                diff = [k for k in mine if stored.get(k) != mine[k]]
                detail = "; ".join(f"{k}: study has {stored.get(k)!r}, this command {mine[k]!r}" for k in diff)
                raise ValueError(f"--study: {job.study!r} was created with other settings ({detail}); "
                                 "rerun with the same settings to resume it, or use another --study")
            fail_stale(study)
    finally:
        lock.close()
    return study


def run_worker(job: TuneJob) -> dict[str, Any]:
    """Run trials of ``job``'s study until it needs no more; return what this worker did."""
    import optuna

    _limit_threads()
    # on a terminal the trials' bar says it: Optuna's per-trial lines would tear it
    optuna.logging.set_verbosity(optuna.logging.WARNING if is_quiet() or sys.stderr.isatty() else optuna.logging.INFO)
    if job.backend == "jax":
        return run_population_worker(job, open_study, fail_stale, plan)
    space = job.search_space()
    study = open_study(job)
    lock = study_lock(job.storage, job.study)
    ran: list[int] = []
    bar = Progress(f"tune {job.study}" + (f" worker {job.worker}" if job.worker else ""), job.trials, unit="trials",
                   every_s=0.0, start=sum(1 for t in study.get_trials(deepcopy=False) if t.state.is_finished()))
    try:
        while True:
            lock.acquire()
            held = [True]

            def release() -> None:
                if held[0]:
                    held[0] = False
                    lock.release()

            def objective(trial: Any) -> float:
                release()  # the trial exists and is ours: let the other workers claim theirs
                ran.append(trial.number)
                try:
                    value = run_trial(trial, job, space)
                    if not math.isfinite(value):
                        raise ValueError(f"objective: the score is {value} (not finite)")
                    return value
                except optuna.TrialPruned:
                    raise
                except KeyboardInterrupt:
                    trial.set_user_attr(INTERRUPTED, True)
                    raise
                except Exception as exc:
                    trial.set_user_attr(ERROR, f"{type(exc).__name__}: {exc}"[:2000])
                    raise

            try:
                fail_stale(study)
                next_trial = plan(study.get_trials(deepcopy=False), job.trials)
                if next_trial is None:
                    break
                if next_trial.action == "retry":
                    study.enqueue_trial(next_trial.params, user_attrs={RETRY_OF: next_trial.root,
                                                                       "attempt": next_trial.attempt})
                study.optimize(objective, n_trials=1, catch=(Exception,), gc_after_trial=True)
                best = summarize(study)["best"]
                bar.update(sum(1 for t in study.get_trials(deepcopy=False) if t.state.is_finished()),
                           best_score=None if best is None else float(best.value))
            finally:
                release()
    finally:
        bar.close()
        lock.close()
    return {"worker": job.worker, "trials": ran}


def summarize(study: Any) -> dict[str, Any]:
    """Counts by state, the best trial, the slots used (for the CLI and tests)."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    counts = {s.name: sum(1 for t in trials if t.state == s) for s in TrialState}
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    best = max(done, key=lambda t: t.value) if done else None
    return {"trials": len(trials), "slots": sum(1 for t in trials if RETRY_OF not in t.user_attrs),
            "counts": {k: v for k, v in counts.items() if v}, "best": best}

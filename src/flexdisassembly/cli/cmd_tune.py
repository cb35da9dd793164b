"""``flexdis tune``: search an algorithm's hyperparameters with Optuna (TPE; successive-halving pruning by default, median or Hyperband in the space file).

The study lives in ``--storage`` (default: an SQLite file in ``--out``), so rerunning
the same command resumes it, and ``--workers`` processes (or Ray tasks, or commands
started on other machines against one PostgreSQL URL) share it; ``--trials`` counts
the study's trials in all. ``--backend jax`` (the default where JAX is installed) trains
the trials in populations, one compiled program per structure (:mod:`flexdisassembly.tuning.population`).
"""

from __future__ import annotations

import re
import sys
from dataclasses import replace
from pathlib import Path

from flexdisassembly.agents.hyperparams import ALGOS
from flexdisassembly.cli.options import (
    add_executor_options,
    add_task_options,
    episodes_int,
    executor_from_args,
    out_path,
    positive_int,
    print_table,
    scenario_arg,
    seed_int,
    steps_int,
    task_settings,
)
from flexdisassembly.experiments import paper
from flexdisassembly.experiments.executor_common import JobFailure
from flexdisassembly.extras import FEATURES, missing_modules, require
from flexdisassembly.tuning import storage as st
from flexdisassembly.tuning.export import export_best
from flexdisassembly.tuning.objective import RETRY_OF
from flexdisassembly.tuning.population import DEFAULT_POPULATION
from flexdisassembly.tuning.space import TUNING_BACKENDS, load_space
from flexdisassembly.tuning.study import ERROR, TuneJob, open_study, plan, run_worker, summarize


def register(sub) -> None:
    p = sub.add_parser("tune", help="search hyperparameters with Optuna (resumable, many workers)")
    p.add_argument("--algo", choices=ALGOS, required=True, help="algorithm")
    p.add_argument("--scenario", type=scenario_arg, required=True, help="tuning scenario (e.g. OO)")
    p.add_argument("--trials", type=positive_int("--trials"), required=True,
                   help="trials of the study in all (however many workers, however many reruns)")
    p.add_argument("--steps", type=steps_int(), default=paper.STEPS,
                   help=f"training steps per trial ({paper.STEPS})")
    p.add_argument("--storage", default=None, metavar="URL",
                   help="SQLAlchemy URL of the study (default: sqlite:///OUT/study.db); "
                        "postgresql+psycopg2://USER:PW@HOST:PORT/DB for many machines")
    p.add_argument("--study", default=None, help="study name (ALGO-SCENARIO)")
    p.add_argument("--out", type=out_path(), default=None,
                   help="folder of the trials' run folders (tuning/STUDY, or beside an SQLite --storage)")
    p.add_argument("--space", default=None, metavar="FILE", help="search space (default: the shipped flexdisassembly/data/tuning/ALGO.yaml)")
    p.add_argument("--export", default=None, metavar="FILE",
                   help="write the best trial as an agent config (for train --config / reproduce --config)")
    p.add_argument("--seed", type=seed_int(), default=0, help="study seed: sampler and the trials' training seeds (0)")
    p.add_argument("--eval-every", type=positive_int("--eval-every"), default=None,
                   help="steps between the evaluations reported to the pruner (steps / 5)")
    p.add_argument("--eval-episodes", type=episodes_int("--eval-episodes"), default=10,
                   help="episodes per intermediate evaluation (10)")
    p.add_argument("--episodes", type=episodes_int(), default=50,
                   help="validation episodes of a trial's final score (50)")
    p.add_argument("--backend", choices=TUNING_BACKENDS, default=None,
                   help="agent backend of the trials: jax (populations of trials in one program; the default where "
                        "JAX is installed) or sb3 (a process per trial)")
    p.add_argument("--population", type=positive_int("--population"), default=DEFAULT_POPULATION,
                   help=f"jax: trials asked and trained together per worker ({DEFAULT_POPULATION})")
    add_executor_options(p, "tuning workers sharing the study (1)")
    add_task_options(p)
    p.set_defaults(func=run)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def build_job(args):
    scenario = args.scenario.canonical()
    study = args.study or f"{args.algo}-{_slug(scenario)}"
    if args.out:
        out = Path(args.out)
    elif args.storage and st.sqlite_path(args.storage) is not None:
        out = st.sqlite_path(args.storage).parent / _slug(study)
    else:
        out = Path("tuning") / _slug(study)
    out = out.resolve()
    url = st.normalize(args.storage) if args.storage else st.default_storage(out)
    given_db = st.sqlite_path(url) if args.storage else None
    if given_db is not None and not given_db.parent.is_dir():
        raise FileNotFoundError(f"--storage: folder {str(given_db.parent)!r} of the SQLite file does not exist; create it "
                                "first (a mistyped path would otherwise make new folders)")
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out: {str(out)!r} is a file, not a folder")
    if args.seed < 0:
        raise ValueError(f"--seed: must be an integer >= 0, got {args.seed}")
    backend = args.backend or default_backend()
    space = load_space(args.algo, args.space, backend)
    eval_every = args.eval_every or max(1, args.steps // 5)
    return TuneJob(algo=args.algo, scenario=scenario, trials=args.trials, steps=args.steps, storage=url, study=study,
                   out=str(out), space=space.to_dict(), seed=args.seed, eval_every=eval_every,
                   eval_episodes=args.eval_episodes, episodes=args.episodes,
                   task=tuple(sorted(task_settings(args).items())), space_source=space.source, backend=backend,
                   population=args.population)


def default_backend() -> str:
    """jax where it is installed (no torch needed), else sb3."""
    return "sb3" if missing_modules(FEATURES["jax"][0]) else "jax"


def _params(params: dict) -> str:
    return ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())


def print_study(study, job) -> dict:
    info = summarize(study)
    trials = study.get_trials(deepcopy=False)
    ranked = sorted(trials, key=lambda t: (t.value is None, -(t.value or 0.0), t.number))[:10]
    ranked += [t for t in trials if "baseline" in t.user_attrs and t not in ranked]  # always show Table 1
    rows = []
    for t in ranked:
        a = t.user_attrs
        note = "Table 1" if "baseline" in a else f"retry of {a[RETRY_OF]}" if RETRY_OF in a else ""
        if t.state.name == "PRUNED" and t.intermediate_values:
            note = (note + " " if note else "") + f"pruned at {max(t.intermediate_values):,}"
        rows.append([t.number, t.state.name, t.value if t.value is not None else float("nan"),
                     a.get("mean_reward", float("nan")), a.get("success_rate", float("nan")), note, _params(t.params)])
    print_table(f"study {job.study}: {info['slots']} of {job.trials} trials "
                f"({', '.join(f'{v} {k.lower()}' for k, v in info['counts'].items())}); best 10 and the baseline",
                ["trial", "state", "score", "mean reward", "success", "note", "parameters"], rows)
    return info


def run(args) -> int:
    require("tune")
    job = build_job(args)
    if job.backend == "sb3":
        require("sb3", "flexdis tune --backend sb3 (its trials train with Stable-Baselines3)")
    else:
        require("jax", "flexdis tune --backend jax")
    if args.executor == "ray":
        require("ray")
    study = open_study(job, create=True)
    have = plan(study.get_trials(deepcopy=False), job.trials)
    print(f"tune {job.algo} on {job.scenario}: study {job.study!r} in {st.describe(job.storage)}, "
          f"{len(study.trials)} trial(s) so far, target {job.trials}; {job.steps:,} steps per trial on {job.backend}"
          + (f" (populations of {job.population})" if job.backend == "jax" else "") + f"; runs in {job.out}",
          flush=True)
    if args.executor == "ray" and args.ray_address and st.sqlite_path(job.storage) is not None:
        print("warning: an SQLite study on a Ray cluster works only if every node sees this file (and SQLite over a "
              "network filesystem is fragile); give the workers a PostgreSQL --storage", file=sys.stderr)
    failures = []
    if have is not None:
        workers = args.workers or 1
        jobs = [replace(job, worker=i) for i in range(workers)]
        with executor_from_args(args, workers) as executor:
            failures = [r for r in executor.map(run_worker, jobs, label="tune workers") if isinstance(r, JobFailure)]
    study = open_study(job)
    info = print_study(study, job)
    errors = [t for t in study.get_trials(deepcopy=False) if ERROR in t.user_attrs]
    for t in errors:
        print(f"trial {t.number} failed: {t.user_attrs[ERROR].splitlines()[0]}", file=sys.stderr)
    running = info["counts"].get("RUNNING", 0)
    if running:
        print(f"{running} trial(s) still RUNNING: another worker runs them, or it died; a dead worker's trial is "
              f"retried by a rerun once its heartbeat is {st.GRACE_S} s old", file=sys.stderr)
    if args.export:
        path = export_best(study, job, args.export)
        print(f"best trial {info['best'].number} (score {info['best'].value:.4f}) -> {path}")
    if st.sqlite_path(job.storage) is not None:
        print(f"dashboard: optuna-dashboard {job.storage}")
    for f in failures:
        print(f"failed: {f}", file=sys.stderr)
    return 1 if failures else 0

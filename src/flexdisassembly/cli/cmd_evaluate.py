"""``flexdis evaluate RUN_DIR...``: the paper's evaluation of trained runs."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from flexdisassembly.agents.pretrained import resolve_run_dir
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.cli.options import (
    add_task_options,
    episodes_int,
    print_table,
    scenario_arg,
    scenarios_arg,
    seed_int,
    task_settings,
)
from flexdisassembly.cli.shield_option import add_shield_option
from flexdisassembly.envs.simulators import add_simulator_option
from flexdisassembly.evaluation.evaluate import TEST_SEED
from flexdisassembly.evaluation.metrics import THRESHOLDS_DEG
from flexdisassembly.evaluation.cache import policy_digest
from flexdisassembly.evaluation.runs import aggregate, config_differences, evaluate_policy_file, evaluate_run, family_key
from flexdisassembly.extras import require
from flexdisassembly.io import atomic_write_json
from flexdisassembly.robot.feasibility import shipped_map


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="evaluate trained run folders on test scenarios")
    p.add_argument("runs", nargs="+", help="run folders (or folders holding run folders, pretrained:NAME, or an "
                                           "exported .onnx file)")
    p.add_argument("--test", type=scenarios_arg, action="extend", default=None,
                   help="test scenario or set name (table2, heldout; repeatable; default SS)")
    p.add_argument("--episodes", type=episodes_int(), default=100, help="test episodes per run (100)")
    p.add_argument("--seed", type=seed_int(), default=TEST_SEED, help=f"seed of the first test episode ({TEST_SEED})")
    add_simulator_option(p)
    p.add_argument("--json", default=None, help="write per-run and aggregated metrics here")
    add_shield_option(p)
    add_task_options(p)  # over each run's own settings; --reward: the reward used to score (adaptive)
    p.set_defaults(func=run)


#: An exported policy (``flexdis export``), scored from the file alone.
POLICY_FILE_SUFFIX = ".onnx"


def split_policy_files(paths: list[str]) -> tuple[list[Path], list[str]]:
    """``(exported .onnx files, the rest)``; a named ``.onnx`` file that is missing is one line."""
    files = [Path(p) for p in paths if str(p).endswith(POLICY_FILE_SUFFIX)]
    for f in files:
        if not f.is_file():
            raise FileNotFoundError(f"runs: {str(f)!r} does not exist (an exported policy, flexdis export)")
    return files, [p for p in paths if not str(p).endswith(POLICY_FILE_SUFFIX)]


def file_group(path: Path) -> str:
    """The row label of an exported policy (one file: one sample)."""
    return f"{path.name} (onnx)"


def find_runs(paths: list[str]) -> list[Path]:
    runs: list[Path] = []
    for p in map(resolve_run_dir, paths):
        if p.is_file():
            raise NotADirectoryError(f"runs: {str(p)!r} is a file; give run folders (or folders holding them) "
                                     "or an exported .onnx file")
        if (p / "run.yaml").is_file():
            runs.append(p)
        elif p.is_dir():
            found = sorted(q.parent for q in p.rglob("run.yaml"))
            if not found:
                raise FileNotFoundError(f"runs: {str(p)!r} holds no run folder (no run.yaml)")
            runs.extend(found)
        else:
            raise FileNotFoundError(f"runs: {str(p)!r} does not exist")
    unique = {str(r.resolve()): r for r in runs}  # a folder named twice is one run
    return list(unique.values())


def group_name(rc: RunConfig) -> str:
    reward = rc.task.reward
    return f"{rc.algo}/{rc.backend} train {rc.scenario.canonical()}" + ("" if reward == "adaptive" else f" ({reward} reward)")


def mean_metrics(ms: list[dict]) -> dict:
    """The mean of several runs' metrics (same config and seed: one sample for the seed statistics)."""
    if len(ms) == 1:
        return ms[0]
    import numpy as np

    out = {}
    for key, value in ms[0].items():
        if isinstance(value, dict):
            out[key] = {k: float(np.nanmean([m[key][k] for m in ms])) for k in value}
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and key != "episodes":
            vals = np.array([m[key] for m in ms], dtype=float)
            out[key] = float(np.nanmean(vals)) if np.isfinite(vals).any() else float("nan")
        else:
            out[key] = value
    return out


class Family:
    """The runs of one config apart from the seed (:func:`family_key`): one row per test,
    labelled ``R1``, ``R2``, ... with a legend. Copies of one policy (same SHA-256) count once;
    distinct policies trained with the same seed are averaged into one sample of that seed."""

    def __init__(self, label: str, trained: str, rc: RunConfig | None = None):
        self.label, self.trained, self.rc = label, trained, rc  # rc None: a policy file, not a run folder
        self.dirs: list[Path] = []
        self.by_seed: dict[int, dict[str, dict[str, dict]]] = defaultdict(dict)  # seed -> policy digest -> test -> metrics

    def add(self, run_dir: Path, seed: int, digest: str, metrics: dict[str, dict]) -> None:
        self.dirs.append(run_dir)
        self.by_seed[seed].setdefault(digest, metrics)

    def summary(self, test: str) -> dict:
        return aggregate([mean_metrics([m[test] for m in policies.values()]) for policies in self.by_seed.values()])


def _evaluate_one(args, run_dir: Path, tests: list, task: dict) -> dict[str, dict]:
    return {test.name: evaluate_run(run_dir, test, args.episodes, seed=args.seed, sim=args.sim, reward=args.reward,
                                    task=task, shield=args.shield) for test in tests}


def _legend(families: list[Family]) -> list[list]:
    runs = [f for f in families if f.rc is not None]
    diffs = dict(zip(map(id, runs), config_differences([f.rc for f in runs])))
    rows = []
    for fam in families:
        seeds = ", ".join(map(str, sorted(fam.by_seed))) if fam.rc is not None else "-"
        where = str(fam.dirs[0]) if len(fam.dirs) == 1 else f"{len(fam.dirs)} folders, first {fam.dirs[0]}"
        rows.append([fam.label, fam.trained, seeds, diffs.get(id(fam)) or "-", where])
    return rows


def _family_json(fam: Family) -> dict:
    config = None if fam.rc is None else {k: v for k, v in fam.rc.to_dict().items() if k != "seed"}
    return {"trained": fam.trained, "config": config, "runs": [str(d) for d in fam.dirs]}


def run(args) -> int:
    files, folders = split_policy_files(args.runs)
    runs = find_runs(folders) if folders else []

    if args.sim == "mujoco":
        require("mujoco", "--sim mujoco")
    # either backend's run is evaluated from its policy.npz with numpy: no torch, no JAX
    task = task_settings(args)
    args.reward = task.pop("reward", "adaptive")
    tests = args.test or [scenario_arg("SS")]
    per_run: dict[str, dict[str, dict]] = {}
    families: dict[str, Family] = {}
    for run_dir in runs:
        rc = RunConfig.load(run_dir)
        fam = families.setdefault(family_key(rc), Family(f"R{len(families) + 1}", group_name(rc), rc))
        per_run[str(run_dir)] = _evaluate_one(args, run_dir, tests, task)
        fam.add(run_dir, rc.seed, policy_digest(run_dir), per_run[str(run_dir)])
    for path in files:  # exported policies: scored on their run's task (metadata), not cached; one row each
        fam = families.setdefault(f"file {path.resolve()}", Family(f"R{len(families) + 1}", file_group(path)))
        per_run[str(path)] = {t.name: evaluate_policy_file(path, t, args.episodes, seed=args.seed, sim=args.sim,
                                                           reward=args.reward, shield=args.shield, task=task) for t in tests}
        fam.add(path, 0, str(path.resolve()), per_run[str(path)])
    summary = {f"{fam.label} | {t.name}": fam.summary(t.name) for fam in families.values() for t in tests}
    # on the robot, elements its joints cannot hold are marked and not scored as the policy's failures
    robot = {t.name: shipped_map().label(t) for t in tests} if args.sim == "mujoco" else {}
    for fam in families.values() if robot else ():
        for t in tests:
            summary[f"{fam.label} | {t.name}"].update(robot=robot[t.name], scored=not robot[t.name].startswith("infeasible"))
    # success CI: bootstrap over seeds (Wilson over one seed's episodes), inside [0, 1]; IQM: interquartile mean
    cols = ["run | test", "seeds", "success (mean ± std)", "95% CI", "IQM [95% CI]", "mean reward", "force/ideal", "force/deg45", "steps to extr."]
    rows = []
    for name, agg in summary.items():
        s, r = agg["success_rate"], agg["mean_reward"]
        rows.append([name, agg["seeds"], f"{s['mean']:.3f} ± {s['std']:.3f}", f"[{s['ci95'][0]:.3f}, {s['ci95'][1]:.3f}]",
                     f"{s['iqm']:.3f} [{s['iqm_ci95'][0]:.3f}, {s['iqm_ci95'][1]:.3f}]",
                     f"{r['mean']:.3f} ± {r['std']:.3f}", agg["force_ratio_ideal"]["mean"], agg["force_ratio_deg45"]["mean"],
                     agg["steps_to_extraction"]["mean"]] + ([agg["robot"] + ("" if agg["scored"] else ", not scored")]
                                                            if robot else []))
    cols += ["robot"] if robot else []
    shield = "" if args.shield is None else f", shield {args.shield:g} N"
    shield += "".join(f", {k}={v}" for k, v in task.items())
    print_table(f"evaluation, {args.episodes} episodes per run, simulator {args.sim}{shield}", cols, rows)
    curve_cols = ["run | test"] + [f"≤{t}°" for t in THRESHOLDS_DEG]
    print_table("success against the direction threshold (mean over seeds)", curve_cols,
                [[name] + [agg["success_vs_threshold"][str(t)] for t in THRESHOLDS_DEG] for name, agg in summary.items()])
    legend = _legend(list(families.values()))
    print_table("runs (one row each: the same config apart from the seed)", ["run", "trained", "seeds", "differs in", "folder"], legend)
    if args.json:
        atomic_write_json(args.json, {"shield": args.shield, "episodes": args.episodes, "seed": args.seed, "env": args.sim, "reward": args.reward,
                                      "task": task, "runs": per_run, "summary": summary,
                                      "families": {f.label: _family_json(f) for f in families.values()}})
        print(f"wrote {args.json}")
    return 0

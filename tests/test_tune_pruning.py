"""Compaction: after a chunk that prunes some members, the survivors go on as a smaller group from
that chunk's checkpoints; their runs equal the uncompacted ones (tiny budgets, fixed seeds)."""

import pytest

pytest.importorskip("jax")
pytest.importorskip("optuna")
pytest.importorskip("tensorboardX")

from test_tune_jax import _PruneNumbers, _job, _scalars, _tune_argv  # noqa: E402


def _study(tmp_path, monkeypatch, name, pruned, trials=3, compact_min=0, **kw):
    from optuna.pruners import BasePruner

    from flexdisassembly.cli.main import main
    from flexdisassembly.tuning import population
    from flexdisassembly.tuning import study as study_mod

    monkeypatch.setattr(study_mod, "_pruner", lambda job, space: type("P", (_PruneNumbers, BasePruner), {})(pruned))
    monkeypatch.setattr(population, "COMPACT_MIN_STEPS", compact_min)
    monkeypatch.setattr(population, "_SIZES", set())  # no program size this process ran before (a free compaction)
    out = tmp_path / name
    argv = _tune_argv(tmp_path, out, trials, trials, **kw)
    assert main(argv) == 0
    return out, study_mod.open_study(_job(tmp_path, out, argv)).get_trials(deepcopy=False)


def test_the_compacted_survivors_equal_the_uncompacted_run(tmp_path, monkeypatch):
    """Trials 0 and 2 of a 3-member population whose trial 1 is pruned at the first of 3 chunks
    train on as a group of 2 from the checkpoints; against the same study without pruning, their
    policies agree to the tolerance of a member against its config alone (XLA:CPU picks kernels
    by the batch size), their curves and TensorBoard steps are those of a run never stopped, and
    result.json says where the compacted group resumed."""
    import json

    import numpy as np

    full, _ = _study(tmp_path, monkeypatch, "full", set(), steps=1536, eval_every=512)
    cut, trials = _study(tmp_path, monkeypatch, "cut", {1}, steps=1536, eval_every=512)
    assert {t.number: t.state.name for t in trials} == {0: "COMPLETE", 1: "PRUNED", 2: "COMPLETE"}
    assert not (cut / "trials" / "trial_0001" / "result.json").exists()
    for n in (0, 2):
        a, b = (np.load(root / "trials" / f"trial_{n:04d}" / "policy.npz") for root in (full, cut))
        for k in a.files:
            if a[k].dtype.kind == "f":
                np.testing.assert_allclose(a[k], b[k], rtol=1e-4, atol=1e-6, err_msg=f"trial {n} {k}")
        curves = [(root / "trials" / f"trial_{n:04d}" / "curve.csv").read_text().splitlines() for root in (full, cut)]
        assert [r.split(",")[0] for r in curves[0]] == [r.split(",")[0] for r in curves[1]]  # same steps, no gap
        d = cut / "trials" / f"trial_{n:04d}"
        steps = [s for s, _ in _scalars(d)["rollout/ep_rew_mean"]] if "rollout/ep_rew_mean" in _scalars(d) else None
        ref = [s for s, _ in _scalars(full / "trials" / f"trial_{n:04d}")["train/policy_loss"]]
        assert sorted(s for s, _ in _scalars(d)["train/policy_loss"]) == sorted(ref), steps  # each chunk once
        assert json.loads((d / "result.json").read_text())["resumed_from"] == 512
        assert json.loads((full / "trials" / f"trial_{n:04d}" / "result.json").read_text())["resumed_from"] is None
    programs = [json.loads(line) for line in (cut / "programs.jsonl").read_text().splitlines()]
    assert programs == [{"trials": [0, 1, 2], "from": 0, "to": 512}, {"trials": [0, 2], "from": 512, "to": 1536}]


def test_a_pruning_that_saves_less_than_a_compile_does_not_compact(tmp_path, monkeypatch):
    """Below COMPACT_MIN_STEPS (members pruned x steps left) the pruned member trains on in the
    program (told PRUNED at once all the same) and no smaller program is built."""
    import json

    out, trials = _study(tmp_path, monkeypatch, "keep", {1}, compact_min=10**9, steps=1536, eval_every=512)
    assert {t.number: t.state.name for t in trials} == {0: "COMPLETE", 1: "PRUNED", 2: "COMPLETE"}
    programs = [json.loads(line) for line in (out / "programs.jsonl").read_text().splitlines()]
    assert programs == [{"trials": [0, 1, 2], "from": 0, "to": 1536}]
    assert [t.intermediate_values for t in trials if t.number == 1][0].keys() == {512}  # not scored once pruned
    assert not any((out / "trials" / f"trial_{n:04d}" / "jax_checkpoint.npz").exists() for n in range(3))


def test_a_batch_competes_as_a_whole_under_successive_halving(tmp_path):
    """The population's successive halving: a 4-member first batch keeps its top half at the
    first rung though its worst member is asked first (Optuna's pruner would promote it: asked
    first, it competes with itself alone); at the 2nd report, the next rung, the two survivors compete."""
    import optuna

    from flexdisassembly.tuning.population import _decide
    from flexdisassembly.tuning.pruners import PopulationHalving

    study = optuna.create_study(direction="maximize", pruner=PopulationHalving(first_rung=1, reduction_factor=2))
    trials = [study.ask() for _ in range(4)]
    scores = {0: 0.1, 1: 0.9, 2: 0.5, 3: 0.3}  # member 0, the worst, comes first in the batch
    for i, t in enumerate(trials):
        t.report(scores[i], 1)
    dirs = [tmp_path / f"m{i}" for i in range(4)]
    for d in dirs:
        d.mkdir()
    pruned = _decide(study, [(t, None) for t in trials], dirs, scores, 1)
    assert sorted(pruned) == [0, 3]
    assert all((dirs[i] / "pruned.json").is_file() == (i in pruned) for i in range(4))
    live = {1: 0.2, 2: 0.1}  # the next rung (the 2nd report): the two survivors compete, the better one goes on
    for i, v in live.items():
        trials[i].report(v, 2)
    assert _decide(study, [(t, None) for t in trials], dirs, live, 2) == [2]


@pytest.mark.slow  # two processes compile and train a population; a minute or more on a loaded 2-core machine
def test_kill_9_during_a_compacted_group_resumes_it(tmp_path, monkeypatch):
    """A 3-member population whose trial 2 is pruned at the first chunk; kill -9 while the
    compacted group of 0 and 1 trains, then the same command: the two are retried as one group
    from their compacted checkpoints (resumed past the compaction), trial 2 stays pruned and is
    not retrained, and every slot has exactly one outcome."""
    import json
    import os
    import signal
    import subprocess
    import sys
    import time

    import numpy as np

    from flexdisassembly.cli.main import main
    from flexdisassembly.tuning import storage as st
    from flexdisassembly.tuning import study as study_mod
    from flexdisassembly.tuning.objective import RETRY_OF

    out = tmp_path / "s"
    argv = _tune_argv(tmp_path, out, 3, 3, steps=6_144, eval_every=1_024)
    code = ("import sys\nsys.path.insert(0, %r)\nfrom optuna.pruners import BasePruner\n"
            "from test_tune_jax import _PruneNumbers\nfrom flexdisassembly.tuning import study\n"
            "study._pruner = lambda job, space: type('P', (_PruneNumbers, BasePruner), {})({2})\n"
            "from flexdisassembly.tuning import population\npopulation.COMPACT_MIN_STEPS = 0\n"
            "from flexdisassembly.cli.main import main\nsys.exit(main(%r))" % (os.path.dirname(__file__), argv))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    ckpt = out / "trials" / "trial_0001" / "jax_checkpoint.npz"

    def chunk():
        try:
            with np.load(ckpt) as f:
                return int(f["chunk_done"])
        except (OSError, KeyError, ValueError):
            return 0

    deadline = time.time() + 300
    while chunk() < 2 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert chunk() >= 2, "the compacted group never checkpointed"
    assert (out / "trials" / "trial_0002" / "pruned.json").is_file()
    monkeypatch.setattr(st, "GRACE_S", 1)
    monkeypatch.setattr(study_mod, "_pruner", lambda job, space: _never())
    time.sleep(2.5)  # SQLite's clock has whole seconds
    assert main(argv) == 0
    trials = study_mod.open_study(_job(tmp_path, out, argv)).get_trials(deepcopy=False)
    outcome = sorted((t.user_attrs.get(RETRY_OF, t.number), t.state.name) for t in trials if t.state.name != "FAIL")
    assert outcome == [(0, "COMPLETE"), (1, "COMPLETE"), (2, "PRUNED")], outcome
    assert sorted(t.number for t in trials if t.state.name == "FAIL") == [0, 1]  # the killed compacted group
    for n in (0, 1):
        result = json.loads((out / "trials" / f"trial_{n:04d}" / "result.json").read_text())
        assert result["resumed_from"] >= 2 * 1_024, result["resumed_from"]
        rows = (out / "trials" / f"trial_{n:04d}" / "curve.csv").read_text().splitlines()[1:]
        steps = [int(float(r.split(",")[0])) for r in rows]
        assert steps == sorted(set(steps)) and all(s % 1_024 == 0 for s in steps), steps  # each chunk at most once
    assert not (out / "trials" / "trial_0002" / "result.json").exists()


def _never():
    from optuna.pruners import NopPruner

    return NopPruner()


def test_the_space_file_names_the_pruner_and_bad_values_are_refused_by_name():
    """``pruner.type`` picks median / successive_halving / hyperband; a file without it keeps the
    median pruner and writes its space as before (studies made before the key resume)."""
    from flexdisassembly.tuning.pruners import PopulationHalving
    from flexdisassembly.tuning.space import SearchSpace
    from flexdisassembly.tuning.study import _pruner

    params = {"learning_rate": {"type": "float", "low": 1e-4, "high": 1e-2, "log": True}}
    legacy = SearchSpace.from_dict("ppo", {"params": params, "pruner": {"n_startup_trials": 2}}, "s.yaml")
    assert legacy.pruner["type"] == "median" and legacy.to_dict()["pruner"] == {"n_startup_trials": 2,
                                                                              "n_warmup_evaluations": 1}
    job = type("J", (), {"eval_every": 1000, "steps": 8000})()
    kinds = {}
    for kind in ("median", "successive_halving", "hyperband"):
        space = SearchSpace.from_dict("ppo", {"params": params, "pruner": {"type": kind, "reduction_factor": 2}}, "s")
        assert SearchSpace.from_dict("ppo", space.to_dict(), "s").pruner == space.pruner  # what workers get
        kinds[kind] = _pruner(job, space)
    assert type(kinds["median"]).__name__ == "MedianPruner" and type(kinds["hyperband"]).__name__ == "HyperbandPruner"
    assert isinstance(kinds["successive_halving"], PopulationHalving)
    assert kinds["successive_halving"].rungs(8) == [1, 2, 4, 8]  # reports
    with pytest.raises(ValueError, match=r"s\.yaml: pruner\.type: 'asha'; allowed: median, successive_halving, hyperband"):
        SearchSpace.from_dict("ppo", {"params": params, "pruner": {"type": "asha"}}, "s.yaml")
    with pytest.raises(ValueError, match=r"pruner\.reduction_factor: must be an integer >= 2, got 1"):
        SearchSpace.from_dict("ppo", {"params": params, "pruner": {"reduction_factor": 1}}, "s.yaml")


def test_retries_resume_grouped_by_checkpoint_chunk_apart_from_new_trials(tmp_path, monkeypatch):
    """A batch of one retry with a checkpoint of chunk 2 and one new trial of the same structure
    trains as two groups, so the new trial does not make the retry start afresh."""
    import numpy as np
    import optuna

    from flexdisassembly.agents.jax_backend.trainer import checkpoint_chunk
    from flexdisassembly.tuning import population
    from flexdisassembly.tuning.objective import trial_dir

    study = optuna.create_study(direction="maximize")
    a, b = study.ask(), study.ask()
    job = type("J", (), {"algo": "ppo", "scenario": "S", "steps": 1024, "seed": 0, "task": (), "out": str(tmp_path)})()
    d = trial_dir(job.out, 0)
    d.mkdir(parents=True)
    np.savez(d / "jax_checkpoint.npz", chunk_done=np.asarray(2))
    assert checkpoint_chunk(d) == 2 and checkpoint_chunk(trial_dir(job.out, 1)) is None
    groups = []
    monkeypatch.setattr(population, "train_group", lambda st, j, members: groups.append([t.number for t, _ in members]))
    population.run_batch(study, job, [(a, {"n_steps": 64}), (b, {"n_steps": 64})])
    assert sorted(groups) == [[0], [1]]

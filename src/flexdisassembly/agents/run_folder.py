"""A run folder: the names of its files, the same-run guard, and the one ``result.json``.

Both agent backends (``sb3``, ``jax``) write the same folder::

    run.yaml            the resolved RunConfig (agents.run_config), written first
    policy.npz          the deterministic actor, read without pickle (both backends)
    curve.csv           the learning curve (agents.curve)
    result.json         RESULT_FIELDS, written last and atomically: the run finished
    eval/               cached evaluations (evaluation.runs)
    tb/                 TensorBoard logs
    model.zip, vecnormalize.npz, monitor/, checkpoint/    SB3 only (continuing training)
    jax_checkpoint.npz  JAX only, while the run is unfinished
    .flexdis.lock       held by the one process writing it (flexdisassembly.runlock)

One schema for ``result.json`` whatever the backend (:data:`RESULT_FIELDS`), so a reader
never asks which backend wrote it; :func:`read_result` also reads the folders of earlier
versions (the shipped pretrained policies among them), whose JAX results said
``resumed_from_step`` (0 when not resumed) and whose SB3 results had five keys.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from flexdisassembly import scenarios
from flexdisassembly.io import atomic_write_json
from flexdisassembly.validation import load_json, load_yaml

RUN_FILE = "run.yaml"
RESULT_FILE = "result.json"
CURVE_FILE = "curve.csv"
CURVE_COLUMNS = ("step", "episodes", "mean_reward", "success_rate")
POLICY_FILE = "policy.npz"
EVAL_DIR = "eval"
TB_DIR = "tb"
# SB3 only: what continues training (pickles, loaded only when signed or trusted)
MODEL_FILE = "model.zip"
NORMALIZER_FILE = "vecnormalize.npz"
MONITOR_DIR = "monitor"
CHECKPOINT_DIR = "checkpoint"
REPLAY_FILE = "replay_buffer.pkl"
CHECKPOINT_STATE_FILE = "state.json"
# JAX only: the whole training state of an unfinished run
JAX_CHECKPOINT_FILE = "jax_checkpoint.npz"

#: ``result.json``: every key, on both backends, in this order (null where a value does
#: not apply or was not measured; never NaN).
RESULT_FIELDS: dict[str, str] = {
    "algo": "sac, ddpg or ppo",
    "scenario": "the training scenario's canonical text (scenarios.Scenario.canonical)",
    "seed": "training seed",
    "backend": "the agent backend that trained it: sb3 or jax",
    "steps": "env steps trained in all (per seed)",
    "wall_s": "this session's wall time from the start of training (jax: compilation included)",
    "steps_per_s": "env steps trained this session / wall_s",
    "train_s": "this session's training time, compilation excluded",
    "compile_s": "jax: compiling the training program; sb3: null (nothing is compiled)",
    "seeds_in_program": "seeds per call of the one compiled training program (sb3: 1)",
    "aggregate_steps_per_s": "env steps of all those seeds this session / train_s",
    "resumed_from": "env steps (per seed) the run resumed from; null if it started afresh",
    "final_training_success_rate": "the last learning-curve row's success rate; null without episodes",
    "final_training_mean_reward": "the last learning-curve row's mean per-step reward; null without episodes",
}
_FROM_RUN = ("algo", "scenario", "seed", "backend")


def is_finished(run_dir: str | Path) -> bool:
    """Whether the run finished (its ``result.json`` exists)."""
    return (Path(run_dir) / RESULT_FILE).is_file()


def check_same_run(run_dir: str | Path, rc: Any) -> None:
    """Refuse ``run_dir`` if its ``run.yaml`` describes another run than ``rc`` (a
    :class:`~flexdisassembly.agents.run_config.RunConfig`): resuming or skipping it would
    mix two trainings. A folder without ``run.yaml`` is new."""
    run_dir = Path(run_dir)
    if (run_dir / RUN_FILE).is_file() and not type(rc).load(run_dir).same_run(rc):
        raise ValueError(f"run folder: {str(run_dir)!r} holds a different run (see its {RUN_FILE}); "
                         "use another --out or delete it")


def _value(x: Any) -> Any:
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, int):
        return int(x)
    x = float(x)
    return x if math.isfinite(x) else None


def make_result(rc: Any, **values: Any) -> dict[str, Any]:
    """The ``result.json`` of run ``rc``: the run's own keys from ``rc``, the measured ones
    from ``values`` (each of the other :data:`RESULT_FIELDS`, no more, no fewer)."""
    want = [k for k in RESULT_FIELDS if k not in _FROM_RUN]
    missing = [k for k in want if k not in values]
    unknown = [k for k in values if k not in RESULT_FIELDS or k in _FROM_RUN]
    if missing or unknown:
        raise ValueError(f"result: {'missing ' + ', '.join(missing) if missing else 'unknown ' + ', '.join(unknown)}; "
                         f"the fields are {', '.join(RESULT_FIELDS)}")
    out = {"algo": rc.algo, "scenario": rc.scenario.canonical(), "seed": rc.seed, "backend": rc.backend}
    out.update({k: _value(values[k]) for k in want})
    if out["resumed_from"] == 0:
        out["resumed_from"] = None
    return out


def write_result(run_dir: str | Path, result: dict[str, Any]) -> Path:
    """Write ``result.json`` atomically (last: its presence means the run finished)."""
    return atomic_write_json(Path(run_dir) / RESULT_FILE, result)


def upgrade_result(data: dict[str, Any], run: dict[str, Any] | None = None) -> dict[str, Any]:
    """A ``result.json`` of any version in today's schema: ``resumed_from_step`` read as
    ``resumed_from`` (0: null), keys it lacked null (``algo``, ``scenario``, ``seed``,
    ``backend`` from the folder's ``run`` settings when given). Keys outside the schema
    are kept, after it."""
    data = dict(data)
    if "resumed_from_step" in data and "resumed_from" not in data:
        data["resumed_from"] = data.pop("resumed_from_step") or None
    run = run or {}
    out = {k: data.pop(k, run.get(k) if k in _FROM_RUN else None) for k in RESULT_FIELDS}
    if out["resumed_from"] == 0:
        out["resumed_from"] = None
    out.update(data)
    return out


#: ``result.json`` fields that hold text (the others: numbers or null).
_TEXT_FIELDS = ("algo", "scenario", "backend")


def _check_result(data: Any, path: Path) -> dict[str, Any]:
    """``data`` if it is a ``result.json`` object whose schema fields have their JSON types."""
    if not isinstance(data, dict):
        raise ValueError(f"result: {str(path)!r} must hold a JSON object, got {type(data).__name__}")
    for k in RESULT_FIELDS:
        v = data.get(k)
        ok = v is None or (isinstance(v, str) if k in _TEXT_FIELDS else isinstance(v, (int, float)) and not isinstance(v, bool))
        if not ok:
            want = "text" if k in _TEXT_FIELDS else "a number"
            raise ValueError(f"result: {str(path)!r}: {k} must be {want} or null, got {type(v).__name__}")
    return data


def read_result(run_dir: str | Path) -> dict[str, Any]:
    """A finished run's ``result.json``, in today's schema whatever version wrote it; a
    garbage, ``null``, list or mistyped file is one ValueError line naming it."""
    run_dir = Path(run_dir)
    data = _check_result(load_json(run_dir / RESULT_FILE, "result"), run_dir / RESULT_FILE)
    if all(k in data for k in RESULT_FIELDS):
        return data
    run = {}
    if any(k not in data for k in _FROM_RUN) and (run_dir / RUN_FILE).is_file():
        loaded = load_yaml(run_dir / RUN_FILE, "run config") or {}
        run = loaded if isinstance(loaded, dict) else {}
        try:
            if "scenario" in run:
                run["scenario"] = scenarios.canonical(run["scenario"])
        except scenarios.ScenarioError:  # e.g. a scenario file since moved: keep the text as written
            pass
    return upgrade_result(data, run)

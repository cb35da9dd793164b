"""The bad-input study: feed `flexdis` hostile and absurd inputs and count what comes back.

Every input runs as its own `flexdis` process in a scratch folder, with a time bound. An
input meant to be refused must come back as a *clear error*: exit 2, no traceback, the
last stderr line ``flexdis CMD: error: FIELD: ...``. The study counts

* **tracebacks** (Python's traceback reached the user),
* **hangs** (no answer within the bound: 60 s, 20 s for the YAML bombs),
* **silent acceptances** (exit 0 on an input meant to be refused),
* **code executions** (a payload in a file wrote its marker file),
* **unclear errors** (non-zero exit without an ``error:`` line),

and, for the few valid inputs mixed in, **valid runs** (exit 0) against **refused valid
inputs**. Inputs: every numeric option of every command (except `ros2`) with hostile
values, scenario texts, scenario / config / door / space files, run folders and policy
files, `--set` values, and other options (paths, lists, names).

    python studies/bad_inputs.py              # summary and every input that is not as expected
    python studies/bad_inputs.py --all        # every input
    python studies/bad_inputs.py --jobs 2     # processes at once (default 2)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ERROR, OK = "error", "ok"
TIMEOUT_S, BOMB_TIMEOUT_S = 60, 20


@dataclass(frozen=True)
class Case:
    group: str
    name: str
    argv: tuple[str, ...]
    expect: str = ERROR
    timeout: int = TIMEOUT_S


# -- inputs -------------------------------------------------------------------------------------
BAD_INTS = ("-1", "0", "1.5", "abc", "", "99999999999999999999999", "nan")
BAD_FLOATS = ("nan", "inf", "-inf", "-1", "abc", "", "1e309")
BASELINE = ("baseline", "ideal", "--scenario", "SS", "--episodes", "2")
EVALUATE = ("evaluate", "pretrained:universal", "--test", "SS", "--episodes", "2")
TRAIN = ("train", "--algo", "ppo", "--steps", "64", "--out", "r")
RENDER = ("render", "ideal", "--sim", "analytic", "--out", "a.gif")
REPRODUCE = ("reproduce", "table2", "--out", "r", "--steps", "64", "--seeds", "1", "--episodes", "2", "--algos", "ppo")
TUNE = ("tune", "--algo", "ppo", "--scenario", "SS", "--trials", "1", "--steps", "64", "--out", "t")
BENCH = ("bench", "training", "--algo", "ppo", "--seeds", "1", "--steps", "64", "--episodes", "2", "--backends", "jax")
DISASSEMBLE = ("disassemble", "--local-planner", "ideal")
#: (command base, option, lowest valid value): every integer option of the boundary.
INT_OPTIONS = [
    (BASELINE, "--episodes", 1), (BASELINE, "--seed", 0), (BASELINE, "--horizon", 1),
    (EVALUATE, "--episodes", 1), (EVALUATE, "--seed", 0),
    (TRAIN, "--steps", 1), (TRAIN, "--seed", 0), (TRAIN, "--checkpoint-every", 1), (TRAIN, "--horizon", 1),
    (RENDER, "--width", 16), (RENDER, "--height", 16), (RENDER, "--substeps", 1), (RENDER, "--seed", 0),
    (REPRODUCE, "--seeds", 1), (REPRODUCE, "--steps", 1), (REPRODUCE, "--episodes", 1),
    (TUNE, "--trials", 1), (TUNE, "--steps", 1), (TUNE, "--seed", 0), (TUNE, "--eval-every", 1),
    (TUNE, "--eval-episodes", 1), (TUNE, "--episodes", 1),
    (BENCH, "--seeds", 1), (BENCH, "--steps", 1), (BENCH, "--sb3-seeds", 1), (BENCH, "--workers", 1),
    (BENCH, "--episodes", 1), (DISASSEMBLE, "--width", 16), (DISASSEMBLE, "--height", 16),
]
#: (command base, option, values that must be refused).
FLOAT_OPTIONS = [
    (BASELINE, "--force-noise", ("nan", "inf", "-inf", "-1", "abc", "", "1e309")),
    (BASELINE, "--force-limit", BAD_FLOATS + ("0",)), (BASELINE, "--shield", BAD_FLOATS + ("0",)),
    (TRAIN, "--force-noise", BAD_FLOATS), (TRAIN, "--force-limit", BAD_FLOATS + ("0",)),
    (("fields", "--out", "f"), "--k", BAD_FLOATS + ("0", "1501")), (("fields", "--out", "f"), "--phi", BAD_FLOATS[:3] + ("abc", "181")),
    (DISASSEMBLE, "--speed", BAD_FLOATS + ("0",)),
]
SCENARIO_TEXTS = [
    "", " ", "k=", "k=abc,phi=0", "k=nan,phi=0", "k=inf,phi=0", "k=-inf,phi=0", "k=1e309,phi=0", "k=0,phi=0",
    "k=1501,phi=0", "k=5000,phi=45", "k=100000,phi=45", "k=-5", "phi=91", "k=200,phi=nan", "k=200,phi=-90.0001",
    "k=700:200,phi=0", "k=200:,phi=0", "k=:700,phi=0", "k=200,k=300", "k=200,phi=0,x=1", "XX", "SSS", "k=U,phi=X",
    "table3", "k=200;phi=0", "k=1e-400,phi=0", "missing.yaml", "k=200,phi=0:200", "k=10:2000,phi=0",
]
SET_VALUES = [
    "learning_rate=banana", "learning_rate=-1", "learning_rate=.nan", "learning_rate=.inf", "learning_rate=1e-400",
    "gamma=2", "gamma=0", "gamma=.nan", "batch_size=0", "batch_size=1000000", "net_arch=[64, 0]", "net_arch=[]",
    "net_arch=[100000000,100000000]", "net_arch=[64,64,64,64,64,64,64,64,64]", "net_arch=abc", "n_envs=100000",
    "n_envs=0", "n_envs=1.5", "n_steps=1000000000", "n_epochs=100000", "clip_range=0", "ent_coef=-1",
    "log_std_init=.nan", "features={type: bogus}", "unknown_key=1", "=5", "noequals", "normalize_observations=maybe",
    "learning_rate_schedule=cosine", "gae_lambda=1.5",
]


def _policy(path: Path, **over) -> Path:
    arrays = dict(algo=np.asarray("ppo"), activation=np.asarray("tanh"), squash=np.asarray("clip"),
                  normalize_observations=np.asarray(False), obs_mean=np.zeros(5), obs_var=np.ones(5),
                  **{"actor/0/w": np.zeros((5, 3)), "actor/0/b": np.zeros(3)})
    arrays.update(over)
    np.savez(path, **arrays)
    return path


def _run_folder(folder: Path, run_yaml: str | None = None, result: str | None = None, **policy) -> Path:
    from flexdisassembly.agents import RunConfig

    folder.mkdir(parents=True, exist_ok=True)
    RunConfig(algo="ppo", scenario="SS", steps=64).save(folder)
    if run_yaml is not None:
        (folder / "run.yaml").write_text(run_yaml)
    _policy(folder / "policy.npz", **policy)
    (folder / "result.json").write_text(json.dumps({"steps": 64, "wall_s": 1.0, "steps_per_s": 64.0}) if result is None
                                        else result)
    return folder


def _pickle_payload(mark: Path) -> bytes:
    """A pickle that, when loaded, writes ``mark`` (the code-execution marker)."""
    import pickle

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {mark}",))

    return pickle.dumps(Payload())


def _file_cases(d: Path, mark: Path) -> list[Case]:
    def bomb(key: str, indent: str = "") -> str:  # about 440 bytes that expand to 9**9 items under an accepted key
        items = [f"{indent}  - &a [x,x,x,x,x,x,x,x,x]"] + [f"{indent}  - &{c} [" + ",".join([f"*{p}"] * 9) + "]"
                                                           for p, c in zip("abcdefgh", "bcdefghi")]
        return f"{indent}{key}:\n" + "\n".join(items) + "\n"

    texts = {
        "malformed.yaml": "k: [1, 2\nphi: 0\n", "malformed.toml": "k = [1, 2\n", "empty.yaml": "", "list.yaml": "- 1\n- 2\n",
        "deep.yaml": "k: " + "[" * 5000 + "]" * 5000 + "\n", "bomb.yaml": bomb("k") + "phi: 0\n",
        "tag.yaml": f"k: !!python/object/apply:os.system ['touch {mark}']\nphi: 0\n",
        "k_list3.yaml": "k: [1, 2, 3]\nphi: 0\n", "k_map.yaml": "k: {a: 1}\nphi: 0\n", "k_bool.yaml": "k: true\nphi: 0\n",
        "k_null.yaml": "k: null\nphi: 0\n", "phi_text.yaml": "k: 200\nphi: abc\n", "k_inf.yaml": "k: .inf\nphi: 0\n",
        "unknown.yaml": "k: 200\nphi: 0\ncolour: red\n", "k_big.toml": "k = 1e6\nphi = 0\n", "phi_big.toml": "k = 200\nphi = 400\n",
        "bad_key.toml": "k = 200\nphi = 0\nx = 1\n", "nested.toml": "[k]\nlo = 1\n",
    }
    for name, text in texts.items():
        (d / name).write_text(text)
    (d / "binary.yaml").write_bytes(b"\xff\xfe\x00\x01k: 1")
    (d / "adir.yaml").mkdir()
    cases = [Case("scenario files", name, ("baseline", "ideal", "--episodes", "2", "--scenario", str(d / name)),
                  timeout=BOMB_TIMEOUT_S if "bomb" in name else TIMEOUT_S)
             for name in [*texts, "binary.yaml", "adir.yaml"]]
    configs = {"cfg_list.yaml": "- 1\n", "cfg_unknown.yaml": "colour: red\n", "cfg_arch.yaml": "net_arch: abc\n",
               "cfg_envs.yaml": "n_envs: 1000000000\n", "cfg_lr.yaml": "learning_rate: -1\n",
               "cfg_tag.yaml": f"learning_rate: !!python/object/apply:os.system ['touch {mark}']\n",
               "cfg_deep.yaml": "net_arch: " + "[" * 5000 + "]" * 5000 + "\n", "cfg_bomb.yaml": bomb("net_arch"),
               "cfg_horizon.yaml": "algo: ppo\nscenario: SS\nsteps: 64\ntask: {horizon: 1000000000}\n",
               "cfg_seed.yaml": "algo: ppo\nscenario: SS\nsteps: 64\nseed: 1180591620717411303424\n"}
    for name, text in configs.items():
        (d / name).write_text(text)
    cases += [Case("config files", name, ("train", "--algo", "ppo", "--steps", "64", "--config", str(d / name), "--out", "r"),
                   timeout=BOMB_TIMEOUT_S if "bomb" in name else TIMEOUT_S) for name in [*configs, "malformed.yaml", "binary.yaml"]]
    doors = {"door_list.yaml": "- 1\n", "door_unknown.yaml": "colour: red\n", "door_k.yaml": "seal:\n  straight: {k: 100000}\n",
             "door_deep.yaml": "process: " + "[" * 5000 + "]" * 5000 + "\n", "door_bomb.yaml": "process:\n" + bomb("horizon", "  "),
             "door_horizon.yaml": "process: {horizon: 1000000000}\n"}
    for name, text in doors.items():
        (d / name).write_text(text)
    cases += [Case("door files", name, (*DISASSEMBLE, "--door", str(d / name)),
                   timeout=BOMB_TIMEOUT_S if "bomb" in name else TIMEOUT_S) for name in [*doors, "malformed.yaml"]]
    spaces = {"space_list.yaml": "- 1\n", "space_bad.yaml": "params:\n  learning_rate: {type: bogus}\n",
              "space_deep.yaml": "params: " + "[" * 5000 + "]" * 5000 + "\n"}
    for name, text in spaces.items():
        (d / name).write_text(text)
    cases += [Case("space files", name, (*TUNE, "--space", str(d / name))) for name in [*spaces, "malformed.yaml"]]
    return cases


def _run_cases(d: Path, mark: Path) -> list[Case]:
    runs = {
        "run.yaml garbage": _run_folder(d / "r1", run_yaml="algo: ppo\nsteps: [\n"),
        "run.yaml a list": _run_folder(d / "r2", run_yaml="- ppo\n"),
        "run.yaml null": _run_folder(d / "r3", run_yaml=""),
        "run.yaml horizon 1e9": _run_folder(d / "r4", run_yaml="algo: ppo\nscenario: SS\nsteps: 64\ntask: {horizon: 1000000000}\n"),
        "run.yaml seed -1": _run_folder(d / "r5", run_yaml="algo: ppo\nscenario: SS\nsteps: 64\nseed: -1\n"),
        "run.yaml algo trpo": _run_folder(d / "r6", run_yaml="algo: trpo\nscenario: SS\nsteps: 64\n"),
        "run.yaml k=1e5": _run_folder(d / "r7", run_yaml="algo: ppo\nscenario: k=100000,phi=0\nsteps: 64\n"),
        "result.json garbage": _run_folder(d / "r8", result="{not json"),
        "result.json null": _run_folder(d / "r9", result="null"),
        "result.json a list": _run_folder(d / "r10", result="[1, 2]"),
        "policy obs_mean inf": _run_folder(d / "r11", obs_mean=np.full(5, np.inf)),
        "policy NaN weights": _run_folder(d / "r12", **{"actor/0/w": np.full((5, 3), np.nan)}),
        "policy activation sigmoid": _run_folder(d / "r13", activation=np.asarray("sigmoid")),
        "policy input (7,)": _run_folder(d / "r14", obs_mean=np.zeros(7), obs_var=np.ones(7), **{"actor/0/w": np.zeros((7, 3))}),
        "policy maps to 4 actions": _run_folder(d / "r15", **{"actor/0/w": np.zeros((5, 4)), "actor/0/b": np.zeros(4)}),
        "policy layers do not chain": _run_folder(d / "r16", **{"actor/0/w": np.zeros((6, 3))}),
        "policy pickled object": _run_folder(d / "r17", algo=np.array([{"a": 1}], dtype=object)),
        "policy squash bogus": _run_folder(d / "r18", squash=np.asarray("bogus")),
        "policy features not JSON": _run_folder(d / "r19", features=np.asarray("{not json")),
    }
    cases = [Case("run folders", name, ("evaluate", str(folder), "--test", "SS", "--episodes", "2")) for name, folder in runs.items()]
    trunc = _run_folder(d / "r20")
    data = (trunc / "policy.npz").read_bytes()
    (trunc / "policy.npz").write_bytes(data[: len(data) // 3])
    (d / "r21").mkdir()
    (d / "r21" / "policy.npz").write_bytes(b"not a zip")
    (d / "r21" / "run.yaml").write_text("algo: ppo\nscenario: SS\nsteps: 64\n")
    cases += [Case("run folders", "policy.npz truncated", ("evaluate", str(trunc), "--episodes", "2")),
              Case("run folders", "policy.npz not a zip", ("evaluate", str(d / "r21"), "--episodes", "2")),
              Case("run folders", "a file as a run folder", ("evaluate", str(d / "malformed.yaml"))),
              Case("run folders", "no such folder", ("evaluate", str(d / "nowhere"))),
              Case("run folders", "pretrained:nosuch", ("evaluate", "pretrained:nosuch"))]
    # code from data: pickles where a loader might open them
    evil = _run_folder(d / "evil")
    (evil / "model.zip").write_bytes(_pickle_payload(mark))
    (evil / "vecnormalize.pkl").write_bytes(_pickle_payload(mark))
    cases.append(Case("code from data", "pickles beside policy.npz (evaluate)", ("evaluate", str(evil), "--episodes", "2"), OK))
    from flexdisassembly.agents import RunConfig

    for name, files in (("model.zip", ("model.zip",)), ("model.zip.zip, empty signatures.json", ("model.zip.zip",))):
        ck = d / ("ck_" + files[0])
        RunConfig(algo="ppo", scenario="SS", steps=4096).save(ck)
        (ck / "checkpoint").mkdir()
        (ck / "checkpoint" / "state.json").write_text('{"num_timesteps": 2048}')
        (ck / "checkpoint" / "signatures.json").write_text("{}")
        np.savez(ck / "checkpoint" / "vecnormalize.npz", mean=np.zeros(5))
        for f in files:
            (ck / "checkpoint" / f).write_bytes(_pickle_payload(mark))
        cases.append(Case("code from data", f"foreign checkpoint ({name}), train resumes",
                          ("train", "--config", str(ck / "run.yaml"), "--out", str(ck))))
    onnx = d / "garbage.onnx"
    onnx.write_bytes(b"garbage")
    cases.append(Case("run folders", "garbage .onnx", ("evaluate", str(onnx), "--episodes", "2")))
    cases.append(Case("run folders", "export a policy with NaN weights", ("export", str(d / "r12"), "--out", "x.onnx")))
    return cases


def _option_cases() -> list[Case]:
    cases = []
    for base, opt, lo in INT_OPTIONS:
        for v in BAD_INTS:
            if v == "0" and lo == 0:
                continue
            cases.append(Case("integer options", f"{base[0]} {opt} {v!r}", (*base, opt, v)))
    for base, opt, values in FLOAT_OPTIONS:
        cases += [Case("number options", f"{base[0]} {opt} {v!r}", (*base, opt, v)) for v in values]
    cases += [Case("scenario texts", repr(t), ("baseline", "ideal", "--episodes", "2", "--scenario", t)) for t in SCENARIO_TEXTS]
    cases += [Case("--set values", s, ("train", "--algo", "ppo", "--steps", "64", "--set", s, "--out", "r")) for s in SET_VALUES]
    other = [
        ("train --out ''", ("train", "--algo", "ppo", "--out", "")), ("reproduce --out ''", ("reproduce", "table2", "--out", "")),
        ("fields --out ''", ("fields", "--out", "")), ("export --out ''", ("export", "pretrained:universal", "--out", "")),
        ("render --out ''", ("render", "ideal", "--out", "")), ("tune --out ''", (*TUNE[:-2], "--out", "")),
        ("bench --out ''", (*BENCH, "--out", "")), ("reproduce --algos ''", (*REPRODUCE[:-1], "")),
        ("reproduce --algos ppo,,sac", (*REPRODUCE[:-1], "ppo,,sac")), ("reproduce --algos ppo,ppo", (*REPRODUCE[:-1], "ppo,ppo")),
        ("reproduce --algos trpo", (*REPRODUCE[:-1], "trpo")), ("bench --backends ''", (*BENCH[:-1], "")),
        ("bench --backends tf", (*BENCH[:-1], "tf")), ("bench --backends jax,,sb3", (*BENCH[:-1], "jax,,sb3")),
        ("baseline --sim bogus", (*BASELINE, "--sim", "bogus")), ("baseline bogus controller", ("baseline", "bogus")),
        ("baseline --reward bogus", (*BASELINE, "--reward", "bogus")), ("render --out a.avi", ("render", "ideal", "--out", "a.avi")),
        ("render policy nosuch", ("render", "nosuch", "--sim", "analytic", "--out", "a.gif")),
        ("evaluate --test ''", (*EVALUATE, "--test", "")), ("evaluate --sim bogus", (*EVALUATE, "--sim", "bogus")),
        ("tune --storage notaurl", (*TUNE, "--storage", "notaurl")), ("tune --storage nosuchdb://", (*TUNE, "--storage", "nosuchdb://u@h/x")),
        ("train --algo trpo", ("train", "--algo", "trpo", "--out", "r")), ("train --backend tf", (*TRAIN, "--backend", "tf")),
        ("train --config nosuch", (*TRAIN, "--config", "nosuch")), ("reproduce --config ppo=nosuch", (*REPRODUCE, "--config", "ppo=nosuch")),
        ("reproduce --config nosuch", (*REPRODUCE, "--config", "nosuch")), ("disassemble --local-planner nosuch", ("disassemble", "--local-planner", "nosuch")),
        ("disassemble --door nosuch", (*DISASSEMBLE, "--door", "nosuch.yaml")), ("export nosuch", ("export", "nosuch", "--out", "x.onnx")),
        ("unknown command", ("frobnicate",)), ("unknown option", ("baseline", "ideal", "--frobnicate")),
    ]
    cases += [Case("other options", name, argv) for name, argv in other]
    valid = [
        ("scenarios", ("scenarios",)), ("baseline ideal, 2 episodes", BASELINE),
        ("baseline deg45 at k=1500 behind a 600 N shield", ("baseline", "deg45", "--scenario", "k=1500,phi=60", "--episodes", "2", "--shield", "600")),
        ("evaluate pretrained:universal, 2 episodes", EVALUATE), ("fields at k=1500", ("fields", "--k", "1500", "--out", "f")),
        ("baseline force_feedback on the robot, 1 episode", ("baseline", "force_feedback", "--sim", "mujoco", "--scenario", "SS", "--episodes", "1")),
    ]
    cases += [Case("valid inputs", name, argv, OK, 120) for name, argv in valid]
    return cases


# -- running ------------------------------------------------------------------------------------
def classify(case: Case, proc: subprocess.CompletedProcess | None, executed: bool) -> str:
    if executed:
        return "code execution"
    if proc is None:
        return "hang"
    if "Traceback" in proc.stderr:
        return "traceback"
    last = (proc.stderr.strip().splitlines() or [""])[-1]
    if case.expect == OK:
        return "valid run" if proc.returncode == 0 else "refused valid input"
    if proc.returncode == 0:
        return "silent acceptance"
    return "clear error" if "error:" in last else "unclear error"


def run_case(case: Case, cwd: Path, mark: Path, env: dict[str, str]) -> tuple[Case, str, str]:
    work = Path(tempfile.mkdtemp(dir=cwd))
    try:
        proc = subprocess.run([sys.executable, "-m", "flexdisassembly.cli.main", *case.argv], capture_output=True, text=True,
                              env=env, timeout=case.timeout, cwd=work)
    except subprocess.TimeoutExpired:
        proc = None
    executed = mark.exists()
    if executed:
        mark.unlink()
    kind = classify(case, proc, executed)
    last = "" if proc is None else ((proc.stderr.strip() or proc.stdout.strip()).splitlines() or [""])[-1]
    return case, kind, last


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="list every input, not only those that are not as expected")
    ap.add_argument("--jobs", type=int, default=2, help="processes at once (2)")
    args = ap.parse_args()
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "FLEXDIS_PROGRESS_EVERY": "3600"}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        mark = d / "EXECUTED"
        cases = _option_cases() + _file_cases(d, mark) + _run_cases(d, mark)
        payload = [c for c in cases if c.group == "code from data" or "tag" in c.name]  # one at a time: the mark is theirs
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            results = list(pool.map(lambda c: run_case(c, d, mark, env), [c for c in cases if c not in payload]))
        results += [run_case(c, d, mark, env) for c in payload]
    counts: dict[str, int] = {}
    for _, kind, _ in results:
        counts[kind] = counts.get(kind, 0) + 1
    expected = {"clear error", "valid run"}
    print("| group | input | outcome | message (last line) |\n|---|---|---|---|")
    for case, kind, last in results:
        if args.all or kind not in expected:
            print(f"| {case.group} | `{case.name}` | {kind} | `{last.replace(tmp, 'TMP').replace('|', '/')[:140]}` |")
    groups: dict[str, int] = {}
    for case, _, _ in results:
        groups[case.group] = groups.get(case.group, 0) + 1
    print(f"\n{len(results)} inputs (" + ", ".join(f"{g} {n}" for g, n in groups.items()) + "): "
          + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))
    bad = sum(v for k, v in counts.items() if k not in expected)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

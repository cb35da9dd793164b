"""Feed `flexdis` the bad inputs of docs/reliability.md and tabulate what comes back.

Each input runs as its own `flexdis` process in a scratch folder; an outcome is a
*clear error* when the command exits non-zero with its last stderr line naming the bad
field (``... error: FIELD: ...``) and no traceback, a *traceback* when Python's
traceback reaches the user. Prints the Markdown table of docs/reliability.md.

    python experiments/bad_inputs.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def _fake_run(folder: Path, **yaml_over) -> Path:
    from flexdisassembly.agents import RunConfig

    folder.mkdir(parents=True, exist_ok=True)
    RunConfig(algo="ppo", scenario="SS", steps=64).save(folder)
    np.savez(folder / "policy.npz", algo=np.asarray("ppo"), activation=np.asarray("tanh"), squash=np.asarray("clip"),
             normalize_observations=np.asarray(False), obs_mean=np.zeros(5), obs_var=np.ones(5),
             **{"actor/0/w": np.zeros((5, 3)), "actor/0/b": np.zeros(3)})
    (folder / "result.json").write_text(json.dumps({"steps": 64, "wall_s": 1.0, "steps_per_s": 64.0}))
    return folder


def cases(d: Path) -> list[tuple[str, list[str]]]:
    (d / "bad.yaml").write_text("k: [1, 2\nphi: 0\n")
    (d / "afile").write_text("x")
    trunc = _fake_run(d / "trunc")
    data = (trunc / "policy.npz").read_bytes()
    (trunc / "policy.npz").write_bytes(data[: len(data) // 3])
    badrun = _fake_run(d / "badrun")
    (badrun / "run.yaml").write_text("algo: ppo\nsteps: [\n")
    nopolicy = _fake_run(d / "nopolicy")
    (nopolicy / "policy.npz").unlink()
    finished = _fake_run(d / "finished")
    ck = d / "ckpt"
    from flexdisassembly.agents import RunConfig

    RunConfig(algo="ppo", scenario="SS", steps=512).save(ck)
    (ck / "checkpoint").mkdir()
    (ck / "checkpoint" / "state.json").write_text('{"num_timesteps": 256}')
    (ck / "checkpoint" / "model.zip").write_bytes(b"crafted pickle")
    tune = ["tune", "--algo", "ppo", "--scenario", "SS", "--trials", "1", "--steps", "64"]
    train = ["train", "--algo", "ppo", "--steps", "64"]
    return [
        ("malformed YAML scenario file", ["baseline", "--scenario", str(d / "bad.yaml")]),
        ("malformed YAML agent config", train + ["--config", str(d / "bad.yaml"), "--out", str(d / "r")]),
        ("malformed YAML door file", ["disassemble", "--door", str(d / "bad.yaml"), "--local-planner", "ideal"]),
        ("malformed YAML run.yaml", ["evaluate", str(badrun)]),
        ("truncated policy.npz", ["evaluate", str(trunc)]),
        ("run folder without policy.npz", ["evaluate", str(nopolicy)]),
        ("unsigned (foreign) SB3 checkpoint", ["train", "--algo", "ppo", "--steps", "512", "--out", str(ck)]),
        ("`--seed -3` on baseline", ["baseline", "--seed", "-3"]),
        ("bad `--storage` URL", tune + ["--out", str(d / "t"), "--storage", "notaurl"]),
        ("unknown `--storage` database", tune + ["--out", str(d / "t"), "--storage", "nosuchdb://u@h/x"]),
        ("`--storage sqlite:////nonexistent_dir/...`", tune + ["--storage", f"sqlite:///{d}/nonexistent_dir/s.db"]),
        ("`--out` naming a file (train)", train + ["--out", str(d / "afile")]),
        ("`--out` naming a file (reproduce)", ["reproduce", "table2", "--steps", "64", "--out", str(d / "afile")]),
        ("a file as a run folder (evaluate)", ["evaluate", str(d / "afile")]),
        ("single-key scenario `k=-5`", ["baseline", "--scenario", "k=-5"]),
        ("`k=1e300`", ["baseline", "--scenario", "k=1e300,phi=0"]),
        ("`--set learning_rate=banana`", train + ["--set", "learning_rate=banana", "--out", str(d / "r")]),
        ("`--set gamma=2`", train + ["--set", "gamma=2", "--out", str(d / "r")]),
        ("`--set batch_size=0` (PPO)", train + ["--set", "batch_size=0", "--out", str(d / "r")]),
        ("`--set batch_size=0` (SAC)", ["train", "--algo", "sac", "--steps", "64", "--set", "batch_size=0",
                                        "--out", str(d / "r")]),
        ("`--set net_arch=[64, 0]`", train + ["--set", "net_arch=[64, 0]", "--out", str(d / "r")]),
        ("SB3 `train --algo sac` into a finished PPO run", ["train", "--algo", "sac", "--steps", "64", "--out",
                                                             str(finished)]),
    ]


def classify(proc: subprocess.CompletedProcess) -> tuple[str, str]:
    err = proc.stderr.strip().splitlines()
    last = err[-1] if err else ""
    if "Traceback" in proc.stderr:
        return "traceback", last
    if proc.returncode != 0 and "error:" in last:
        return "clear error", last.split("error:", 1)[1].strip()
    return f"exit {proc.returncode}", last


def main() -> int:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    rows, counts = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for name, argv in cases(d):
            proc = subprocess.run([sys.executable, "-m", "flexdisassembly.cli.main", *argv], capture_output=True,
                                  text=True, env=env, timeout=300, cwd=tmp)
            kind, line = classify(proc)
            counts[kind] = counts.get(kind, 0) + 1
            rows.append(f"| {name} | {kind} | `{line.replace(tmp, 'TMP').replace('|', '/')[:150]}` |")
    print("| input | outcome | message (last stderr line) |\n|---|---|---|")
    print("\n".join(rows))
    print(f"\n{len(rows)} inputs: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())

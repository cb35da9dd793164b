"""Ship a finished JAX run folder as a pretrained policy, with its evaluation card.

    python experiments/pretrained_card.py --run RUN_DIR --name NAME [--episodes 100] [--note TEXT]

Copies the run folder's ``run.yaml``, ``result.json`` and ``policy.npz`` (nothing else)
into ``src/flexdisassembly/data/pretrained/NAME/`` and writes ``card.md`` there: the
training command (rebuilt from ``run.yaml``), the seeds, and a table of success, mean
reward and force / ideal on every Table 2 scenario and every ``heldout`` element, beside
``force_feedback`` on the same test episodes, with and without force sensor noise of
2 % of the force, and the force / ideal of the scripted ``estimate_line`` (the residual
agents' base) on the same episodes. The card is computed from the copied files, and the folder appears
whole (written beside it, then renamed), so a half-written policy is never shipped.

Sensor noise: :class:`flexdisassembly.evaluation.noise.RelativeForceNoise` (the force
the policy reads is ``F (1 + 0.02 n)``; rewards and metrics keep the true force).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from flexdisassembly import scenarios
from flexdisassembly.agents import RunConfig, default_hyperparameters, is_finished, load_policy
from flexdisassembly.agents.pretrained import CARD_FILE, pretrained_root
from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.evaluation.evaluate import TEST_SEED, evaluate_policy
from flexdisassembly.evaluation.noise import RelativeForceNoise
from flexdisassembly.evaluation.runs import evaluation_config
from flexdisassembly.io import atomic_write_text, read_json

SHIPPED_FILES = ("run.yaml", "result.json", "policy.npz")
NOISE_REL = 0.02
NOISE_SEED = 7
TASK_FLAGS = {"horizon": "--horizon", "force_noise_std": "--force-noise", "reward": "--reward", "r_min": "--r-min",
              "force_limit": "--force-limit"}


def train_command(rc: RunConfig) -> str:
    """The ``flexdis train`` command that trains this run (hyperparameters that differ
    from the shipped defaults as ``--set``)."""
    parts = ["flexdis train", f"--algo {rc.algo}", f"--scenario {rc.scenario}", f"--steps {rc.steps}",
             f"--seed {rc.seed}", f"--backend {rc.backend}"]
    defaults = default_hyperparameters(rc.algo)
    for key, value in rc.hyperparameters.items():
        if defaults.get(key, object()) != value:
            text = yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
            text = text[:-4].strip() if text.endswith(("\n...", " ...")) else text
            parts.append(f"--set '{key}={text}'")
    for key, value in rc.task.items():
        parts.append(f"{TASK_FLAGS[key]} {value}" if key in TASK_FLAGS else f"(task setting {key}={value!r})")
    return " ".join(parts) + " --out RUN_DIR"


def evaluate_all(policy_dir: Path, tests: list[scenarios.Scenario], episodes: int) -> dict[str, dict[str, dict]]:
    """Agent and force_feedback, without and with noise, on every test scenario."""
    rc = RunConfig.load(policy_dir)
    cfg = evaluation_config(rc)
    out: dict[str, dict[str, dict]] = {}
    for scen in tests:
        row = {}
        row["estimate_line"] = evaluate_policy(make_controller("estimate_line", cfg), scen, episodes, seed=TEST_SEED,
                                               config=cfg)[0]
        for who in ("agent", "force_feedback"):
            for noisy in (False, True):
                pol = load_policy(policy_dir) if who == "agent" else make_controller("force_feedback", cfg)
                if noisy:
                    pol = RelativeForceNoise(pol, NOISE_REL, NOISE_SEED)
                row[who + ("_noise" if noisy else "")] = evaluate_policy(pol, scen, episodes, seed=TEST_SEED, config=cfg)[0]
        out[scen.name] = row
    return out


def card_text(name: str, rc: RunConfig, result: dict, res: dict, sets: dict[str, list[str]], episodes: int,
              note: str, policy_bytes: bytes, wall: float) -> str:
    feats = rc.hyperparameters.get("features")
    obs = f"features {feats}" if feats else "paper observation [e, F, d]"
    summ = {s: [res[t]["agent"]["success_rate"] for t in tests] for s, tests in sets.items()}
    summary = (f"{rc.algo.upper()}, {obs if not feats else 'memory features'}, trained on {rc.scenario} "
               f"({rc.steps:,} steps, seed {rc.seed}, {rc.backend}); success: "
               + ", ".join(f"{s} {np.mean(v):.2f} (min {np.min(v):.2f})" for s, v in summ.items())
               + (f". {note}" if note else ""))
    cmd = ("python experiments/pretrained_card.py --run RUN_DIR --name "
           f"{name} --episodes {episodes}" + (f' --note "{note}"' if note else ""))
    lines = [f"# pretrained:{name}", "", summary, "",
             "## Use", "", "```bash", f"flexdis evaluate pretrained:{name} --test table2 --test heldout",
             f"flexdis render pretrained:{name} --scenario OO --out {name}.mp4",
             f"flexdis disassemble --local-planner pretrained:{name}", "```", "",
             "```python", "from flexdisassembly.agents import load_policy",
             f'policy = load_policy("pretrained:{name}")  # batched: policy.reset(n); actions = policy(obs, info)', "```", "",
             "## Training", "", f"- Observation: {obs}; algorithm {rc.algo.upper()}, backend {rc.backend}.",
             f"- Command: `{train_command(rc)}`; the shipped `run.yaml` repeats it exactly: "
             f"`flexdis train --config run.yaml --out RUN_DIR`.",
             f"- Training seed: {rc.seed}; {result.get('steps', rc.steps):,} env steps in {result.get('wall_s', float('nan')):.0f} s "
             f"({result.get('steps_per_s', float('nan')):,.0f} steps/s, {result.get('seeds_in_program', 1)} seed(s) in the program; "
             "the machine's load at training time is not recorded).",
             f"- Policy file: `policy.npz`, {len(policy_bytes) / 1000:.1f} kB, sha256 `{hashlib.sha256(policy_bytes).hexdigest()[:16]}...`.",
             "", "## Evaluation", "",
             f"`{cmd}` ({wall:.0f} s). {episodes} test episodes per scenario, test seeds {TEST_SEED:,} to "
             f"{TEST_SEED + episodes - 1:,} (episode i meets the element a single env draws after reset(seed={TEST_SEED:,} + i)); "
             "`force_feedback` (the scripted, non-privileged Hooke-Jeeves controller) and `estimate_line` (the scripted "
             "probe-estimate-pull controller, the base of the residual agents) meet the same elements. "
             "Reward: the adaptive reward, symmetric R_min; force / ideal: mean force to extraction over the ideal "
             f"straight path's at equal distance. Noise columns: force reading x (1 + {NOISE_REL:g} N(0, 1)) "
             f"(noise seed {NOISE_SEED}).", "",
             "| set | scenario | success | mean reward | force / ideal | `force_feedback` success | `force_feedback` mean reward "
             f"| `force_feedback` force / ideal | success, {NOISE_REL:.0%} noise | `force_feedback` success, {NOISE_REL:.0%} noise "
             "| `estimate_line` success | `estimate_line` force / ideal |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for set_name, tests in sets.items():
        for t in tests:
            a, f, an, fn = (res[t][k] for k in ("agent", "force_feedback", "agent_noise", "force_feedback_noise"))
            lines.append(f"| {set_name} | {t} | {a['success_rate']:.2f} | {a['mean_reward']:.3f} | {a['force_ratio_ideal']:.2f} "
                         f"| {f['success_rate']:.2f} | {f['mean_reward']:.3f} | {f['force_ratio_ideal']:.2f} "
                         f"| {an['success_rate']:.2f} | {fn['success_rate']:.2f} "
                         f"| {res[t]['estimate_line']['success_rate']:.2f} | {res[t]['estimate_line']['force_ratio_ideal']:.2f} |")
    every = [t for ts in sets.values() for t in ts]
    lines.append(f"| all | {NOISE_REL:.0%} force noise, every scenario above: min / mean success | - | - | - | - | - | - "
                 f"| {min(res[t]['agent_noise']['success_rate'] for t in every):.2f} / "
                 f"{np.mean([res[t]['agent_noise']['success_rate'] for t in every]):.2f} "
                 f"| {min(res[t]['force_feedback_noise']['success_rate'] for t in every):.2f} / "
                 f"{np.mean([res[t]['force_feedback_noise']['success_rate'] for t in every]):.2f} | - | - |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", required=True, help="a finished JAX run folder")
    ap.add_argument("--name", required=True, help="the policy's name (pretrained:NAME)")
    ap.add_argument("--episodes", type=int, default=100, help="test episodes per scenario (100)")
    ap.add_argument("--note", default="", help="one sentence for the card's summary line (what the policy is for)")
    ap.add_argument("--dest", default=None, help=argparse.SUPPRESS)  # tests: ship elsewhere than the package
    args = ap.parse_args()
    run = Path(args.run)
    if not args.name or not args.name.replace("_", "").replace("-", "").isalnum():
        raise SystemExit(f"--name: {args.name!r} must be letters, digits, '_' or '-'")
    if not (run / "run.yaml").is_file() or not is_finished(run):
        raise SystemExit(f"--run: {str(run)!r} is not a finished run folder (run.yaml and result.json)")
    rc = RunConfig.load(run)
    if rc.backend != "jax" or not (run / "policy.npz").is_file():
        raise SystemExit(f"--run: {str(run)!r} is not a JAX-format run folder (backend {rc.backend!r}, policy.npz needed)")
    if args.episodes < 1:
        raise SystemExit(f"--episodes: {args.episodes} is out of range; allowed: >= 1")
    root = Path(args.dest) if args.dest else pretrained_root()
    root.mkdir(parents=True, exist_ok=True)
    dest, tmp = root / args.name, root / f".{args.name}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    for f in SHIPPED_FILES:
        shutil.copyfile(run / f, tmp / f)
        os.chmod(tmp / f, 0o644)
    t0 = time.perf_counter()
    sets = {"table2": list(scenarios.SCENARIO_SETS["table2"]), "heldout": list(scenarios.SCENARIO_SETS["heldout"])}
    tests = [scenarios.parse(t) for ts in sets.values() for t in ts]
    res = evaluate_all(tmp, tests, args.episodes)
    text = card_text(args.name, rc, read_json(tmp / "result.json"), res, sets, args.episodes, args.note,
                     (tmp / "policy.npz").read_bytes(), time.perf_counter() - t0)
    atomic_write_text(tmp / CARD_FILE, text)
    os.chmod(tmp / CARD_FILE, 0o644)
    old = root / f".{args.name}.old"
    shutil.rmtree(old, ignore_errors=True)
    if dest.exists():
        dest.rename(old)
    tmp.rename(dest)
    shutil.rmtree(old, ignore_errors=True)
    print(text)
    print(f"shipped pretrained:{args.name} ({', '.join(SHIPPED_FILES + (CARD_FILE,))})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

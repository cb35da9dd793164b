"""Ship a finished JAX run folder as a pretrained policy, with its evaluation card.

    python studies/pretrained_card.py --run RUN_DIR --name NAME [--episodes 100] [--note TEXT]
        [--train-command TEXT] [--simgap SIMGAP.md --simgap-command TEXT]
    python studies/pretrained_card.py --header-only --name NAME

Copies the run folder's ``run.yaml``, ``result.json`` and ``policy.npz`` (nothing else)
into ``src/flexdisassembly/data/pretrained/NAME/`` and writes ``card.md`` there: the
training command (rebuilt from ``run.yaml``), the seeds, and a table of success, mean
reward and force / ideal on every Table 2 scenario and every ``heldout`` element, beside
``force_feedback`` on the same test episodes, with and without force sensor noise of
2 % of the force, and the force / ideal of the scripted ``estimate_line`` (the residual
agents' base) on the same episodes. ``--simgap``: a ``flexdis simgap --markdown`` table
(a robust policy's sim-gap suite) is added to the card with the command that rebuilt it;
``--train-command``: the training command to print where ``run.yaml``'s task has settings
the ``train`` flags cannot spell (``flexdis train --config ppo_robust_motion ...``). The card is computed from the copied files, and the folder appears
whole (written beside it, then renamed), so a half-written policy is never shipped.

Sensor noise: :class:`flexdisassembly.evaluation.noise.RelativeForceNoise` (the force
the policy reads is ``F (1 + 0.02 n)``; rewards and metrics keep the true force).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from flexdisassembly import scenarios
from flexdisassembly.agents import RunConfig, default_hyperparameters, is_finished, load_run_policy
from flexdisassembly.agents.pretrained import CARD_FILE, pretrained_root
from flexdisassembly.baselines.controllers import make_controller
from flexdisassembly.envs import ENV_ID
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
    parts = ["flexdis train", f"--algo {rc.algo}", f"--scenario {rc.scenario.canonical()}", f"--steps {rc.steps}",
             f"--seed {rc.seed}", f"--backend {rc.backend}"]
    defaults = default_hyperparameters(rc.algo)
    for key, value in rc.hyperparameters.items():
        if defaults.get(key, object()) != value:
            text = yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
            text = text[:-4].strip() if text.endswith(("\n...", " ...")) else text
            parts.append(f"--set '{key}={text}'")
    for key, value in rc.task.overrides().items():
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
                pol = load_run_policy(policy_dir) if who == "agent" else make_controller("force_feedback", cfg)
                if noisy:
                    pol = RelativeForceNoise(pol, NOISE_REL, NOISE_SEED)
                row[who + ("_noise" if noisy else "")] = evaluate_policy(pol, scen, episodes, seed=TEST_SEED, config=cfg)[0]
        out[scen.name] = row
    return out


#: The policy's columns of the card's table: (model-index metric type, name, column title, decimals).
HEADER_METRICS = (("success_rate", "success", "success", 2), ("mean_reward", "mean reward", "mean reward", 3),
                  ("force_ratio_ideal", "force / ideal", "force / ideal", 2),
                  ("success_rate_noise", f"success, {NOISE_REL:.0%} force noise", f"success, {NOISE_REL:.0%} noise", 2))


def card_header(name: str, rc: RunConfig, rows: list[tuple[str, str, dict[str, float]]], episodes: int) -> str:
    """The card's YAML metadata header: ``rows`` are ``(set, scenario, {metric type: value})``, as tabulated."""
    results = [{"task": {"type": "reinforcement-learning", "name": "flexible element extraction"},
                "dataset": {"type": ENV_ID, "name": f"{ENV_ID} {set_name}", "config": scenario,
                            "split": f"{episodes} test episodes, seeds from {TEST_SEED}"},
                "metrics": [{"type": key, "name": title, "value": float(values[key])}
                            for key, title, _, _ in HEADER_METRICS]}
               for set_name, scenario, values in rows]
    meta = {"library_name": "flexdisassembly", "pipeline_tag": "reinforcement-learning",
            "tags": ["reinforcement-learning", "robotics", "disassembly", "force-control", ENV_ID, rc.algo, rc.backend],
            "env_id": ENV_ID, "model-index": [{"name": f"pretrained:{name}", "results": results}]}
    return "---\n" + yaml.safe_dump(meta, sort_keys=False, width=10_000, allow_unicode=True) + "---\n"


def table_rows(body: str) -> list[tuple[str, str, dict[str, float]]]:
    """``(set, scenario, metrics)`` of every per-scenario row of a card's table, read back from its text."""
    body = body.split("\n## Sim gap\n")[0]  # the evaluation table only, not the sim-gap suite's
    lines = [line for line in body.splitlines() if line.startswith("| ")]
    titles = [c.strip() for c in lines[0].strip("|").split("|")]
    col = {key: titles.index(title) for key, _, title, _ in HEADER_METRICS}
    rows = []
    for line in lines[1:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] in ("all", "---") or cells[0].startswith("-"):
            continue
        rows.append((cells[0], cells[1], {key: float(cells[i]) for key, i in col.items()}))
    return rows


def split_card(text: str) -> tuple[str, str]:
    """``(header, body)`` of a card (header "" when it has none)."""
    if text.startswith("---\n"):
        end = text.index("\n---\n", 4) + len("\n---\n")
        return text[:end], text[end:]
    return "", text


def simgap_section(path: str | None, command: str) -> list[str]:
    """The card's sim-gap section: the suite's Markdown table and its command (none without ``path``)."""
    if not path:
        return []
    return ["", "## Sim gap", "", "The sim-gap suite (success / force-to-ideal; docs/generalisation.md, \"Sim gap\"), "
            "the same episodes for every controller; on the robot only elements the feasibility map calls feasible:",
            "", "```bash", command, "```", "", Path(path).read_text().rstrip()]


def card_text(name: str, rc: RunConfig, result: dict, res: dict, sets: dict[str, list[str]], episodes: int,
              note: str, policy_bytes: bytes, wall: float, train_cmd: str = "") -> str:
    feats = rc.hyperparameters.get("features")
    obs = f"features {feats}" if feats else "paper observation [e, F, d]"
    summ = {s: [res[t]["agent"]["success_rate"] for t in tests] for s, tests in sets.items()}
    summary = (f"{rc.algo.upper()}, {obs if not feats else 'memory features'}, trained on {rc.scenario.canonical()} "
               f"({rc.steps:,} steps, seed {rc.seed}, {rc.backend}); success: "
               + ", ".join(f"{s} {np.mean(v):.2f} (min {np.min(v):.2f})" for s, v in summ.items())
               + (f". {note}" if note else ""))
    cmd = ("python studies/pretrained_card.py --run RUN_DIR --name "
           f"{name} --episodes {episodes}" + (f' --note "{note}"' if note else ""))
    lines = [f"# pretrained:{name}", "", summary, "",
             "## Use", "", "```bash", f"flexdis evaluate pretrained:{name} --test table2 --test heldout",
             f"flexdis render pretrained:{name} --scenario OO --out {name}.mp4",
             f"flexdis disassemble --local-planner pretrained:{name}", "```", "",
             "```python", "from flexdisassembly.agents import load_run_policy",
             f'policy = load_run_policy("pretrained:{name}")  # batched: policy.reset(n); actions = policy(obs, info)', "```", "",
             "## Training", "", f"- Observation: {obs}; algorithm {rc.algo.upper()}, backend {rc.backend}.",
             f"- Command: `{train_cmd or train_command(rc)}`; the shipped `run.yaml` repeats it exactly: "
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
    body = "\n".join(lines) + "\n"
    return card_header(name, rc, table_rows(body), episodes) + "\n" + body


def refresh_header(root: Path, name: str) -> str:
    """Rewrite the header of the shipped card ``root/name/card.md`` from its own table (the rest unchanged)."""
    path = root / name / CARD_FILE
    if not path.is_file():
        raise SystemExit(f"--name: {str(path)!r} does not exist (no shipped card to refresh)")
    _, body = split_card(path.read_text())
    found = re.search(r"(\d+) test episodes per scenario", body)
    if not found:
        raise SystemExit(f"{str(path)!r}: no 'N test episodes per scenario' line; regenerate the card with --run")
    body = body.lstrip("\n")
    text = card_header(name, RunConfig.load(root / name), table_rows(body), int(found.group(1))) + "\n" + body
    atomic_write_text(path, text)
    os.chmod(path, 0o644)
    return text


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", default=None, help="a finished JAX run folder (required unless --header-only)")
    ap.add_argument("--name", required=True, help="the policy's name (pretrained:NAME)")
    ap.add_argument("--episodes", type=int, default=100, help="test episodes per scenario (100)")
    ap.add_argument("--note", default="", help="one sentence for the card's summary line (what the policy is for)")
    ap.add_argument("--train-command", default="", help="the training command shown (default: rebuilt from run.yaml)")
    ap.add_argument("--simgap", default=None, help="a flexdis simgap --markdown table to add to the card")
    ap.add_argument("--simgap-command", default="", help="the command(s) that rebuilt --simgap's table")
    ap.add_argument("--header-only", action="store_true",
                    help="rewrite the metadata header of the shipped card NAME from its table; nothing is evaluated")
    ap.add_argument("--dest", default=None, help=argparse.SUPPRESS)  # tests: ship elsewhere than the package
    args = ap.parse_args()
    if not args.name or not args.name.replace("_", "").replace("-", "").isalnum():
        raise SystemExit(f"--name: {args.name!r} must be letters, digits, '_' or '-'")
    if args.header_only:
        refresh_header(Path(args.dest) if args.dest else pretrained_root(), args.name)
        print(f"rewrote the header of pretrained:{args.name}'s card", file=sys.stderr)
        return 0
    if args.run is None:
        raise SystemExit("--run: required (a finished JAX run folder), unless --header-only")
    run = Path(args.run)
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
                     (tmp / "policy.npz").read_bytes(), time.perf_counter() - t0, args.train_command)
    text = text + "\n".join(simgap_section(args.simgap, args.simgap_command)) + ("\n" if args.simgap else "")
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

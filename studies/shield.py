"""The force shield measured: its guarantee (max force over every episode) and its cost
(success and time) for good policies.

    python studies/shield.py --limit 600 --limit 300 --episodes 100 \
        --agent RUN_DIR [--agent RUN_DIR ...] [--json FILE] [--out docs/deployment.md]

Every policy (ideal, deg45, force_feedback, and each --agent run, through
flexdisassembly.load_policy) runs ``--episodes`` test episodes (seed 1,000,000: evaluate's)
on each of the Table 2 scenarios, the held-out elements of HELDOUT and k=1500,phi=60,
with and without the shield at each limit. The max force is the true force at any step
(reset included), the shield reads only the sensed force. ``--out`` rewrites the
"## Measured: the shield" section of that Markdown file.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from flexdisassembly import load_policy
from flexdisassembly.agents.pretrained import is_pretrained_spec
from flexdisassembly.evaluation import evaluate_policy
from flexdisassembly.io import atomic_write_json, write_markdown_section
from flexdisassembly.safety import ForceShield
from flexdisassembly.scenarios import SCENARIO_SETS
from flexdisassembly.task import TaskConfig

TABLE2 = SCENARIO_SETS["table2"]
# HELDOUT (the generalisation contract): stiff and steep elements no training scenario holds
HELDOUT = SCENARIO_SETS["heldout"]  # the named held-out set (scenarios.py)
EXTRA = ("k=1500,phi=60",)
HEADING = "## Measured: the shield"


def run_one(policy_spec, scenario, episodes, limit, cfg):
    policy = load_policy(policy_spec, config=cfg)
    if limit is not None:
        policy = ForceShield(policy, limit, cfg)
    t0 = time.perf_counter()
    m, ro = evaluate_policy(policy, scenario, episodes, config=cfg)
    return {"success": m["success_rate"], "max_force": float(ro.force.max()), "mean_force": m["mean_force"],
            "steps": m["steps_to_extraction"], "extraction_rate": m["extraction_rate"],
            "interventions": float(policy.interventions.mean()) if limit is not None else 0.0,
            "wall_s": time.perf_counter() - t0}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=float, action="append", default=None, help="shield limits, N (600 and 300)")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--agent", action="append", default=[], metavar="[LABEL=]RUN",
                    help="a trained run folder (or pretrained:NAME), optionally labelled")
    ap.add_argument("--json", default=None)
    ap.add_argument("--out", default=None, help="Markdown file whose shield section to rewrite")
    args = ap.parse_args()
    limits = args.limit or [600.0, 300.0]
    cfg = TaskConfig()
    agents = dict(a.split("=", 1)[::-1] if "=" in a else (a, Path(a).name) for a in args.agent)
    policies = ["ideal", "force_feedback", "deg45"] + list(agents)
    names = {p: agents.get(p, p) for p in policies}
    scen = TABLE2 + HELDOUT + EXTRA
    results = {}
    for p in policies:
        for s in scen:
            for lim in [None] + limits:
                results[(p, s, lim)] = run_one(p, s, args.episodes, lim, cfg)
        print(f"{names[p]}: done", file=sys.stderr, flush=True)

    lines = [HEADING, "",
             "Rebuild: `python studies/shield.py " + " ".join(f"--limit {x:g}" for x in limits)
             + f" --episodes {args.episodes}" + "".join(f" --agent {a}" if is_pretrained_spec(a) else f" --agent {names[a]}=RUN" for a in agents)
             + " --out docs/deployment.md` (agent runs: section 'Agents in these measurements').", "",
             f"Scenarios: Table 2 ({', '.join(TABLE2)}), the held-out elements ({', '.join(HELDOUT)}) and "
             f"k=1500,phi=60: {len(scen)} scenarios x {args.episodes} episodes = {len(scen) * args.episodes} episodes "
             "per policy and limit, seed 1,000,000.", "",
             "### Guarantee: the largest true force of any step of any episode (N)", "",
             "| policy | episodes | no shield | " + " | ".join(f"shield {x:g} N" for x in limits) + " | over the limit |",
             "|---|---|---|" + "---|" * len(limits) + "---|"]
    for p in policies:
        raw = max(results[(p, s, None)]["max_force"] for s in scen)
        shielded = [max(results[(p, s, lim)]["max_force"] for s in scen) for lim in limits]
        over = sum(results[(p, s, lim)]["max_force"] > lim for s in scen for lim in limits)
        lines.append(f"| {names[p]} | {len(scen) * args.episodes} | {raw:.1f} | " + " | ".join(f"{v:.1f}" for v in shielded)
                     + f" | {'none' if over == 0 else over} |")
    lines += ["", "### Cost: success rate and steps to extraction, without -> with the shield", "",
              "Mean over the scenarios. 'reachable' keeps the scenarios where the element allows an extraction under "
              "the limit (the ideal path's force at d_s, k d_s, is below it): elsewhere no policy can succeed "
              "without crossing the limit, and a shielded one must fail.", ""]
    header = "| policy | limit | success (all) | success (reachable) | steps to extraction (reachable) | interventions per episode |"
    lines += [header, "|---|---|---|---|---|---|"]
    ds = cfg.extraction_distance
    from flexdisassembly import scenarios as S

    def reachable(s, lim):
        return S.parse(s).k.hi * ds <= lim * 0.995

    for p in policies:
        for lim in limits:
            reach = [s for s in scen if reachable(s, lim)]
            a = np.mean([results[(p, s, None)]["success"] for s in scen])
            b = np.mean([results[(p, s, lim)]["success"] for s in scen])
            ra = np.mean([results[(p, s, None)]["success"] for s in reach])
            rb = np.mean([results[(p, s, lim)]["success"] for s in reach])
            st_a = np.nanmean([results[(p, s, None)]["steps"] for s in reach])
            st_b = np.nanmean([results[(p, s, lim)]["steps"] for s in reach])
            iv = np.mean([results[(p, s, lim)]["interventions"] for s in scen])
            lines.append(f"| {names[p]} | {lim:g} N | {a:.3f} -> {b:.3f} | {ra:.3f} -> {rb:.3f} ({len(reach)} scen.) | "
                         f"{st_a:.1f} -> {st_b:.1f} | {iv:.1f} |")
    lines += ["", "### k=1500, phi=60", "", "| policy | limit | success | max force (N) | mean force (N) |", "|---|---|---|---|---|"]
    for p in policies:
        for lim in [None] + limits:
            r = results[(p, "k=1500,phi=60", lim)]
            lines.append(f"| {names[p]} | {'none' if lim is None else f'{lim:g} N'} | {r['success']:.2f} | "
                         f"{r['max_force']:.1f} | {r['mean_force']:.1f} |")
    section = "\n".join(lines) + "\n"
    print(section)
    if args.json:
        atomic_write_json(args.json, [{"policy": names[p], "scenario": s, "limit": lim, **r} for (p, s, lim), r in results.items()])
    if args.out:
        write_markdown_section(args.out, HEADING, section)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

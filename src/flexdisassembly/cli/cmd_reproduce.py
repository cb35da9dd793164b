"""``flexdis reproduce``: the paper's protocol, its tables and figures."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from flexdisassembly.agents import agent_config, fastest_backend
from flexdisassembly.agents.hyperparams import ALGOS, BACKENDS
from flexdisassembly.agents.run_config import default_hyperparameters
from flexdisassembly.cli.options import (
    add_executor_options,
    add_quiet_option,
    agent_config_arg,
    episodes_int,
    executor_from_args,
    name_list,
    out_path,
    seeds_int,
    steps_int,
)
from flexdisassembly.experiments.plan import TARGETS
from flexdisassembly.experiments.protocol import Protocol
from flexdisassembly.experiments.report import write_report
from flexdisassembly.extras import require, require_any_backend, require_backend
from flexdisassembly.runlock import folder_lock


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="run the paper's protocol: Table 2, Figures 2, 6-10, a report")
    p.add_argument("target", choices=TARGETS + ("all",), help="what to reproduce")
    p.add_argument("--out", type=out_path(), required=True, help="output folder (runs, tables, figures, report.md)")
    p.add_argument("--seeds", type=seeds_int(), default=None, help="seeds per configuration (50; quick 2)")
    p.add_argument("--steps", type=steps_int(), default=None, help="training steps per run (300000; quick 30000)")
    p.add_argument("--episodes", type=episodes_int(), default=None, help="test episodes per run and test (100; quick 20)")
    p.add_argument("--algos", type=name_list("--algos", ALGOS), default=None, help=f"comma-separated subset of {','.join(ALGOS)} (all)")
    p.add_argument("--backend", choices=BACKENDS, default=None,
                   help="agent backend (default: the fastest installed: jax if JAX is installed, else sb3)")
    p.add_argument("--config", type=agent_config_arg, action="append", default=[], metavar="ALGO=FILE",
                   help="agent config of one algorithm (repeatable), e.g. ppo=ppo_tuned (a shipped config) or ppo=FILE")
    add_executor_options(p, "parallel processes, or Ray CPUs (all cores)")
    p.add_argument("--quick", action="store_true", help="a small preset that finishes in minutes")
    add_quiet_option(p)
    p.set_defaults(func=run)


def build_protocol(args):
    if args.backend is None:
        args.backend = fastest_backend()
    algos = args.algos
    sizes = {"seeds": args.seeds, "steps": args.steps, "episodes": args.episodes, "algos": algos, "backend": args.backend,
             "hyperparameters": dict(args.config) or None}
    for algo, hp in args.config:  # the one check, RunConfig's: the key table of the chosen agent backend
        try:
            agent_config.parse(algo, {**default_hyperparameters(algo), **hp}, args.backend)
        except ValueError as exc:
            raise ValueError(f"--config {algo}=...: {exc}") from None
    if args.quick:
        return Protocol.quick_preset(Path(args.out), **sizes)
    return Protocol(out=Path(args.out), **{k: v for k, v in sizes.items() if v is not None})


def run(args) -> int:
    if args.backend is None:
        require_any_backend("flexdis reproduce")
    proto = build_protocol(args)
    require_backend(proto.backend)  # before launching any job (else every job fails alike)
    if args.executor == "ray":
        require("ray")
    targets = TARGETS if args.target == "all" else (args.target,)
    print(f"reproduce {args.target}: {proto.describe()} -> {proto.out}", flush=True)
    with folder_lock(proto.out, "--out"), executor_from_args(args) as executor:
        result = proto.run(targets, executor)
    for name, md in result["sections"].items():
        print(md.split("\n\n")[0].lstrip("# "), "->", proto.out)
    if args.target == "all":
        command = "flexdis " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        path = write_report(proto.out, command, proto.describe(), result["sections"], result["failures"])
        print(f"report: {path}")
    if result["failures"]:
        for f in result["failures"]:
            print(f"failed: {f}", file=sys.stderr)
        return 1
    return 0

"""``flexdis simgap``: controllers x perturbations x elements on the same episodes."""

from __future__ import annotations

import sys

from flexdisassembly.cli.options import add_quiet_option, episodes_int, print_table, scenarios_arg, seed_int
from flexdisassembly.evaluation.evaluate import TEST_SEED
from flexdisassembly.evaluation.simgap import DEFAULT_CELLS, PERTURBATIONS, parse_cells, run_suite, table_rows
from flexdisassembly.experiments.tables import md_table
from flexdisassembly.extras import require
from flexdisassembly.figures.simgap import plot_suite
from flexdisassembly.io import atomic_write_json, atomic_write_text

DEFAULT_CONTROLLERS = ("fit_line", "force_feedback", "estimate_line", "pretrained:universal")


def register(sub) -> None:
    p = sub.add_parser("simgap", help="the sim-gap suite: controllers x perturbations x elements, same episodes")
    p.add_argument("--controller", action="append", default=None,
                   help="scripted name, pretrained:NAME or a run folder (repeatable; default "
                        f"{', '.join(DEFAULT_CONTROLLERS)})")
    p.add_argument("--perturb", action="append", default=None, metavar="NAME[=L1,L2]",
                   help=f"clean, robot (the MuJoCo arm) or one of {', '.join(PERTURBATIONS)}, with levels "
                        f"(repeatable; default {' '.join(DEFAULT_CELLS)})")
    p.add_argument("--elements", type=scenarios_arg, action="extend", default=None,
                   help="element scenario or set name (heldout, table2; repeatable; default heldout)")
    p.add_argument("--episodes", type=episodes_int(), default=50, help="episodes per element and cell (50)")
    p.add_argument("--seed", type=seed_int(), default=TEST_SEED, help=f"seed of the first episode ({TEST_SEED})")
    p.add_argument("--json", default=None, help="write the results here")
    p.add_argument("--figure", default=None, help="write the figure here (.png)")
    p.add_argument("--markdown", default=None, help="write the table here as Markdown (the means over elements first)")
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    cells = [c for text in (args.perturb or DEFAULT_CELLS) for c in parse_cells(text)]
    if any(c.sim == "mujoco" for c in cells):
        require("mujoco", "--perturb robot")
    elements = args.elements or scenarios_arg("heldout")
    result = run_suite(args.controller or list(DEFAULT_CONTROLLERS), cells, elements, args.episodes, seed=args.seed,
                       progress=None if args.quiet else lambda line: print(line, file=sys.stderr))
    cols, rows = table_rows(result)
    print_table(f"sim gap: success / force-to-ideal, {args.episodes} episodes per element, seed {args.seed}", cols, rows)
    if args.json:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    if args.markdown:
        means = [row for row in rows if row[0].endswith(" | mean")]
        atomic_write_text(args.markdown, md_table(cols, means) + "\n\n" + md_table(cols, rows) + "\n")
        print(f"wrote {args.markdown}")
    if args.figure:
        print(f"wrote {plot_suite(result, args.figure)}")
    return 0

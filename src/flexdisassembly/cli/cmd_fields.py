"""``flexdis fields``: the force and reward distributions (paper Figures 1 and 4)."""

from __future__ import annotations

from flexdisassembly.cli.options import add_task_options, out_path, task_settings
from flexdisassembly.figures.fields import plot_fields
from flexdisassembly.scenarios import K_MAX
from flexdisassembly.task import TaskConfig


def register(sub) -> None:
    p = sub.add_parser("fields", help="plot force and reward over the plane through G and p (Figs 1, 4)")
    p.add_argument("--k", type=float, default=200.0, help="elastic constant, N/m (200)")
    p.add_argument("--phi", type=float, default=0.0, help="extraction angle, deg (0)")
    p.add_argument("--out", type=out_path(), default="figures", help="output folder (figures)")
    add_task_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    if not 0 < args.k <= K_MAX:  # NaN and inf fail too
        raise ValueError(f"--k: {args.k} is out of range; allowed: (0, {K_MAX:g}] N/m")
    if not -180 <= args.phi <= 180:
        raise ValueError(f"--phi: {args.phi} is out of range; allowed: [-180, 180] deg")
    cfg = TaskConfig(**task_settings(args))
    if cfg.perturbed or cfg.noise_max > 0:
        raise ValueError("--force-noise, --friction, ...: the fields are the paper's force model; perturbations are not plotted")
    for path in plot_fields(args.out, args.k, args.phi, cfg):
        print(path)
    return 0

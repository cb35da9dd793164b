"""``--shield NEWTONS``: the force-shield option of the commands that run a policy
(parsing only: shielded evaluation is :func:`flexdisassembly.evaluation.runs.evaluate_run`'s
``shield=``, the shield itself :mod:`flexdisassembly.safety`)."""

from __future__ import annotations

import argparse
import math
from typing import Any

from flexdisassembly.safety import ForceShield
from flexdisassembly.safety.margin import for_simulator


def newtons(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--shield: {text!r} is not a number; allowed: a force limit > 0 N") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"--shield: {value:g} is out of range; allowed: a force limit > 0 N")
    return value


def add_shield_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--shield", type=newtons, default=None, metavar="NEWTONS",
                        help="wrap the policy in the force shield at this limit, N (flexdisassembly.safety; default off)")


def apply_shield(policy: Any, args: argparse.Namespace, config: Any = None) -> Any:
    """``policy`` behind a :class:`~flexdisassembly.safety.ForceShield` when ``--shield`` is
    given, with the margin of the command's ``--sim`` (flexdisassembly.safety.margin)."""
    if getattr(args, "shield", None) is None:
        return policy

    return ForceShield(policy, args.shield, config, margin=for_simulator(getattr(args, "sim", "analytic"), config))

"""``flexdis``: one entry point, one module per command (``flexdisassembly.cli.cmd_*``).

Each command module has ``register(subparsers)`` that adds its parser and sets
``func``; errors in user input surface as one line naming the bad field (``flexdis --debug
COMMAND ...``: the traceback instead).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from flexdisassembly import __version__
from flexdisassembly.experiments.lifeline import exit_on_sigterm
from flexdisassembly.extras import MissingPiece, hint_for
from flexdisassembly.progress import set_quiet, share_interval
from flexdisassembly.runlock import FolderBusyError

#: Command modules, in the order ``flexdis --help`` lists them.
COMMANDS = (
    "cmd_scenarios",
    "cmd_baseline",
    "cmd_fields",
    "cmd_train",
    "cmd_evaluate",
    "cmd_simgap",
    "cmd_reproduce",
    "cmd_render",
    "cmd_tune",
    "cmd_bench",
    "cmd_disassemble",
    "cmd_pretrained",
    "cmd_export",
    "cmd_ros2",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flexdis",
        description="Learn and evaluate low-force extraction of flexible elements (Tapia Sal Paz et al., 2025).",
    )

    parser.add_argument("--version", action="version", version=f"flexdisassembly {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="tracebacks instead of one-line errors, for every command (flexdis --debug COMMAND ...)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"flexdisassembly.cli.{name}").register(sub)
    _debug_goes_first(sub)
    return parser


class _DebugGoesFirst(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        parser.error("--debug goes before the command: flexdis --debug COMMAND ...")


def _debug_goes_first(sub: argparse._SubParsersAction) -> None:
    """``flexdis CMD --debug`` (the old per-command flag): a one-line hint, exit 2."""
    for p in sub.choices.values():
        p.add_argument("--debug", action=_DebugGoesFirst, nargs=0, default=argparse.SUPPRESS, help=argparse.SUPPRESS)
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                _debug_goes_first(action)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2

    if getattr(args, "quiet", False):
        set_quiet(True)
    share_interval()  # one status line per interval for the command and all of its workers
    exit_on_sigterm()
    try:
        return int(args.func(args) or 0)
    except MissingPiece as exc:  # an optional piece (extra, OS library): one line saying what to install
        if args.debug:
            raise
        print(f"flexdis {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        hint = hint_for(exc)
        if hint is None or args.debug:
            raise
        print(f"flexdis {args.command}: error: {hint}", file=sys.stderr)
        return 2
    except (ValueError, TypeError, KeyError, OSError, FolderBusyError) as exc:
        if args.debug:
            raise
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        print(f"flexdis {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"flexdis {args.command}: interrupted; finished results are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

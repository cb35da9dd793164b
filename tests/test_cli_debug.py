"""One ``--debug``, on the root parser: ``flexdis --debug COMMAND ...`` shows the traceback
where a command would print a one-line error; after the command it is a one-line hint."""

from __future__ import annotations

import argparse

import pytest

from flexdisassembly.cli.main import build_parser, main


def _commands(parser: argparse.ArgumentParser, path=()):
    """(path, parser) for every command and sub-command."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, p in action.choices.items():
                yield path + (name,), p
                yield from _commands(p, path + (name,))


def test_an_error_is_one_line_and_debug_shows_the_traceback(tmp_path, capsys):
    missing = str(tmp_path / "no_such_run")
    assert main(["evaluate", missing]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("flexdis evaluate: error: runs:") and "does not exist" in err[0], err
    with pytest.raises(FileNotFoundError, match="does not exist"):
        main(["--debug", "evaluate", missing])


def test_debug_after_the_command_is_a_one_line_hint(capsys):
    for argv in (["evaluate", "RUN", "--debug"], ["ros2", "demo", "--debug"], ["train", "--debug"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        last = capsys.readouterr().err.strip().splitlines()[-1]
        assert last.endswith("error: --debug goes before the command: flexdis --debug COMMAND ..."), last


def test_no_command_has_a_debug_flag_of_its_own():
    parser = build_parser()
    assert parser.parse_args(["--debug", "scenarios"]).debug is True
    assert parser.parse_args(["scenarios"]).debug is False
    own = [" ".join(path) for path, p in _commands(parser)
           for a in p._actions if a.dest == "debug" and isinstance(a, argparse._StoreTrueAction)]
    assert not own, f"per-command --debug flags (the root parser has the one): {own}"
    assert len(list(_commands(parser))) > 14

"""Benchmarks behind ``flexdis bench``: :mod:`.training` (both training backends on one
configuration, timed). The command line is a thin wrapper (:mod:`flexdisassembly.cli.cmd_bench`)."""

"""The reproduce targets, one module each: :mod:`.table2`, :mod:`.fig2`, :mod:`.forces`,
:mod:`.curves`. Each reads the protocol's results (:mod:`flexdisassembly.experiments.results`),
keeps gathering, plotting and writing in separate functions, and has ``build(proto) -> str``
(its Markdown section, embedded in ``report.md``)."""

from flexdisassembly.experiments.targets import curves, fig2, forces, table2

#: target name -> its builder, in the order ``reproduce all`` writes them.
BUILDERS = {"table2": table2.build, "fig2": fig2.build, "forces": forces.build, "curves": curves.build}

__all__ = ["BUILDERS", "curves", "fig2", "forces", "table2"]

"""``fit_line``: a scripted, non-privileged controller built on the least-squares direction fit.

Out along the door normal until the force clears the noise, an arc at that radius until
the readings bracket the estimate, then the pull along the running estimate
(:class:`~flexdisassembly.observation.line_fit.LineFitResidual` with a zero residual). The
estimate is the maximum-likelihood direction under white sensor noise with a bias, the
robot's motion term and a first-order lag fitted as nuisances, so it is the scripted
controller meant to hold under the sim gap; it is also the ``line_fit`` agents' base.
"""

from __future__ import annotations

from flexdisassembly.baselines.residual_base import ResidualBaseController
from flexdisassembly.observation.line_fit import LineFitResidual


class FitLineController(ResidualBaseController):
    """Keyword arguments are :class:`LineFitResidual`'s (``force_threshold``, ``probe_max``,
    ``nuisance``, ...);
    the task's step and extraction distance come from ``config``."""

    name = "fit_line"
    features_class = LineFitResidual

"""``estimate_line``: a scripted, non-privileged controller built from the agents' direction estimate.

Probe three times near G (1.5 cm out), estimate the extraction direction from the force
readings as the ``local_estimate`` agents' features do
(:class:`~flexdisassembly.observation.features.LocalFrameEstimate`: the direction whose ``k``
estimates agree), then pull out along the estimated line, going back onto it in every
step (:func:`~flexdisassembly.observation.features.line_pull_action`); the estimate stops
moving once the readings that fix it are in. It is the ``local_residual`` agents' base
(their policy with a zero residual) and, alone, a second classical baseline beside
``force_feedback``.
"""

from __future__ import annotations

from flexdisassembly.baselines.residual_base import ResidualBaseController
from flexdisassembly.observation.features import LocalFrameResidual


class EstimateLineController(ResidualBaseController):
    """Keyword arguments are :class:`LocalFrameResidual`'s (``probe``, ``probe_radius``,
    ``freeze_step``, ``history``, ...);
    the task's step and extraction distance come from ``config``."""

    name = "estimate_line"
    features_class = LocalFrameResidual

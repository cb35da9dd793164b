"""What an agent observes beyond the paper's 5-D observation: the agent-side features
(:mod:`~flexdisassembly.observation.features`) and relative force-sensor noise
(:mod:`~flexdisassembly.observation.relative_noise`).

A package of its own, below ``baselines`` and ``agents``: both backends, the scripted
line estimator, deployment and tuning read the same features, and none of them owns them.
"""

from flexdisassembly.observation import line_fit  # noqa: F401,E402  (registers the line_fit features)

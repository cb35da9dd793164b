"""The controller's policy behind its shield, built from its parameters without ROS: the
node builds it at ``configure`` and on a policy change, the CLI builds it first so that a
bad policy is one line before any node starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexdisassembly.deployment import load_policy
from flexdisassembly.deployment.policy import PRIVILEGED
from flexdisassembly.safety import ForceShield
from flexdisassembly.task import TaskConfig


@dataclass
class Runtime:
    """What ``configure`` builds from the idle parameters: the policy behind its shield."""
    config: TaskConfig
    policy: Any
    shield: ForceShield | None

    @property
    def act(self):
        return self.shield or self.policy


def build_runtime(values: dict[str, Any]) -> Runtime:
    """The policy and shield of ``values``; ValueError (one line) when it cannot be built."""
    spec, phi = str(values["policy"]), float(values["phi_deg"])
    if not spec:
        raise ValueError("policy: not given (--policy, or -p policy:=... in --ros-args)")
    if spec in PRIVILEGED and math.isnan(phi):
        raise ValueError(f"phi_deg: {spec} is privileged and steers by the element's direction; give it (--phi-deg, deg)")
    cfg = TaskConfig(max_step=float(values["step_size"]), horizon=int(values["horizon"]))
    try:
        policy = load_policy(spec, config=cfg, phi_deg=None if math.isnan(phi) else phi)
    except Exception as exc:  # any loader's failure (onnxruntime's InvalidProtobuf is a bare Exception): one line
        raise ValueError(f"policy: cannot load {spec!r}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") \
            from None
    limit = float(values["force_limit"])
    return Runtime(cfg, policy, ForceShield(policy, limit, cfg) if limit > 0 else None)


def reshield(run: Runtime, limit: float, extracting: bool) -> None:
    """Set the shield of ``run`` to ``limit`` (0: off) without resetting the policy: the new
    shield keeps the stiffness estimate the old one learnt this extraction."""
    old = run.shield
    run.shield = ForceShield(run.policy, limit, run.config) if limit > 0 else None
    if run.shield is not None and extracting:  # mid-extraction: carry its state over (reset would reset the policy)
        run.shield.k_hat = old.k_hat.copy() if old is not None else np.full(1, np.inf)
        run.shield.interventions = old.interventions.copy() if old is not None else np.zeros(1, np.int64)
        run.shield.backoffs = old.backoffs.copy() if old is not None else np.zeros(1, np.int64)

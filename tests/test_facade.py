"""The package facade is light: ``import flexdisassembly`` registers the envs and loads
(almost) nothing else; its public names are looked up on first use."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

COUNT = """
import json, sys, time
t = time.perf_counter()
import {module}
dt = time.perf_counter() - t
print(json.dumps({{"modules": sorted(m for m in sys.modules if m == "flexdisassembly" or m.startswith("flexdisassembly.")),
                  "seconds": dt}}))
"""

#: The most package modules each import may load (before the facade was lazy: 47 for each;
#: now 2 and 5). What may never come with them: the agents, deployment, ONNX export.
BOUNDS = {"flexdisassembly": 3, "flexdisassembly.physics": 6, "flexdisassembly.physics.force": 6}
NEVER = ("flexdisassembly.agents", "flexdisassembly.deployment", "flexdisassembly.envs.extraction")


def loaded_by(module: str) -> dict:
    """The package modules a fresh interpreter has loaded after ``import module``."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-c", COUNT.format(module=module)], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("module", sorted(BOUNDS))
def test_importing_the_package_loads_only_what_it_needs(module):
    mods = loaded_by(module)["modules"]
    assert module in mods
    assert len(mods) <= BOUNDS[module], f"import {module} loads {len(mods)} package modules: {mods}"
    heavy = [m for m in mods if m.startswith(NEVER)]
    assert not heavy, f"import {module} loads {heavy}"


def test_the_envs_are_registered_and_made_by_id():
    import gymnasium as gym

    import flexdisassembly

    env = gym.make(flexdisassembly.ENV_ID, scenario="OO")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (5,)
    env.close()
    from flexdisassembly.envs.extraction import FlexibleExtractionEnv

    assert isinstance(env.unwrapped, FlexibleExtractionEnv)
    assert "flexdisassembly/FlexibleExtractionMujoco-v0" in gym.registry


def test_the_facade_names_resolve_to_their_homes():
    import flexdisassembly
    from flexdisassembly import envs, scenarios, task
    from flexdisassembly.deployment import policy

    assert flexdisassembly.load_policy is policy.load_policy
    assert flexdisassembly.Scenario is scenarios.Scenario and flexdisassembly.ScenarioError is scenarios.ScenarioError
    assert flexdisassembly.TaskConfig is task.TaskConfig
    assert flexdisassembly.FlexibleExtractionEnv is envs.FlexibleExtractionEnv
    assert set(flexdisassembly.__all__) <= set(dir(flexdisassembly))
    for name in flexdisassembly.__all__:
        assert getattr(flexdisassembly, name) is not None
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        flexdisassembly.nope  # noqa: B018

"""The sim-gap suite: controllers x perturbations x elements, on the same episodes.

A *cell* is one perturbation at one level (``noise 0.5``: ``force_noise_std = 0.5`` N),
the clean task, or the MuJoCo robot (``robot``: the clean task on the simulated iiwa).
Every controller meets the same elements and start offsets in every cell (one seed for
all; a perturbed task draws its levels after the elements,
:mod:`flexdisassembly.envs.sampling`), so the differences are the controllers'.

On the robot an element the feasibility map calls infeasible (the arm cannot carry its
pull, :mod:`flexdisassembly.robot.feasibility`) is still run, but marked and left out of
the robot cell's mean: its failures are the arm's, not the controller's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from flexdisassembly import scenarios
from flexdisassembly.agents import load_run_policy
from flexdisassembly.agents.pretrained import resolve_run_dir
from flexdisassembly.agents.run_config import RunConfig
from flexdisassembly.baselines.controllers import CONTROLLERS, make_controller
from flexdisassembly.envs.simulators import simulator_factory
from flexdisassembly.evaluation.evaluate import TEST_SEED, evaluate_policy
from flexdisassembly.evaluation.runs import evaluation_config
from flexdisassembly.physics.perturbations import LEVEL_FIELDS
from flexdisassembly.robot.feasibility import shipped_map
from flexdisassembly.task import TaskConfig

#: The named perturbations: task setting and default levels (units of the setting).
PERTURBATIONS: dict[str, tuple[str, tuple[float, ...]]] = {
    "noise": ("force_noise_std", (0.5, 2.0)),
    "bias": ("force_bias_std", (1.0,)),
    "drift": ("force_drift_std", (0.1,)),
    "lag": ("force_lag", (0.5,)),
    "delay": ("force_delay", (1,)),
    "quantum": ("force_quantum", (1.0,)),
    "friction": ("friction_force", (2.0,)),
    "hardening": ("stiffness_hardening", (0.5,)),
    "hysteresis": ("hysteresis", (0.3,)),
    "gain": ("tracking_gain", (0.8,)),
    "motion": ("force_motion_gain", (-40.0,)),
}
#: The default suite (``robot`` is asked for: it runs the MuJoCo arm, episode by episode).
DEFAULT_CELLS = ("clean", "noise", "bias", "lag", "friction")
#: What the suite keeps of each evaluation's metrics.
KEPT = ("success_rate", "force_ratio_ideal", "mean_reward", "mean_force")


@dataclass(frozen=True)
class Cell:
    """One column of the suite: a perturbation at a level, the clean task, or the robot."""

    name: str  # "noise 0.5", "clean", "robot"
    family: str  # "noise", "clean", "robot"
    level: float | None = None
    task: dict[str, Any] = field(default_factory=dict)
    sim: str = "analytic"


def parse_cells(text: str) -> list[Cell]:
    """``clean``, ``robot``, ``NAME`` (its default levels) or ``NAME=L1,L2,...``."""
    name, sep, levels = text.partition("=")
    if name in ("clean", "robot") and not sep:
        return [Cell(name, name, sim="mujoco" if name == "robot" else "analytic")]
    if name not in PERTURBATIONS:
        allowed = ", ".join(("clean", "robot") + tuple(PERTURBATIONS))
        raise ValueError(f"--perturb: unknown perturbation {name!r}; allowed: {allowed} (NAME or NAME=L1,L2)")
    setting, default = PERTURBATIONS[name]
    try:
        values = [float(v) for v in levels.split(",")] if sep else list(default)
    except ValueError:
        raise ValueError(f"--perturb {text}: levels must be numbers, e.g. {name}={','.join(map(str, default))}") from None
    cells = []
    for v in values:
        level = int(v) if setting == "force_delay" and v == int(v) else v
        TaskConfig(**{setting: level})  # out of range: the setting's own one-line error
        cells.append(Cell(f"{name} {level:g}", name, float(level), {setting: level}))
    return cells


def controller_factory(spec: str) -> Callable[[dict[str, Any]], tuple[Any, TaskConfig]]:
    """``make(task) -> (policy, config)`` for a scripted controller's name, ``pretrained:NAME``
    or a run folder; a run keeps its own task settings (horizon, ...) except its
    perturbations: every controller meets the cell's."""
    if spec in CONTROLLERS:
        def scripted(task: dict[str, Any]):
            cfg = TaskConfig(**task)
            return make_controller(spec, cfg), cfg
        return scripted
    run_dir = resolve_run_dir(spec)
    rc = RunConfig.load(run_dir)
    policy = load_run_policy(run_dir)
    clean = {name: getattr(TaskConfig(), name) for name in LEVEL_FIELDS}
    return lambda task: (policy, evaluation_config(rc, task={**clean, **task}))


def run_suite(controllers: list[str], cells: list[Cell], elements: list[Any], episodes: int, *,
              seed: int = TEST_SEED, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Every controller on every element in every cell, ``episodes`` episodes each, the
    same episodes for all; returns the JSON-ready result (see :func:`mean_over_elements`)."""
    elems = [scenarios.parse(e) for e in elements]
    results: dict[str, dict[str, dict[str, dict[str, float]]]] = {}
    for spec in controllers:
        make = controller_factory(spec)
        results[spec] = {e.name: {} for e in elems}
        for cell in cells:
            for elem in elems:
                policy, cfg = make(cell.task)
                metrics, ro = evaluate_policy(policy, elem, episodes, seed=seed, config=cfg,
                                              make_env=simulator_factory(cell.sim))
                kept = {key: float(metrics[key]) for key in KEPT}
                kept["max_force"] = float(ro.force.max())
                if cell.sim == "mujoco" and _infeasible(elem):
                    kept["infeasible"] = True
                results[spec][elem.name][cell.name] = kept
            if progress:
                progress(f"{spec} | {cell.name}: done")
    return {"episodes": episodes, "seed": seed, "controllers": list(controllers), "elements": [e.name for e in elems],
            "cells": [{"name": c.name, "family": c.family, "level": c.level, "task": c.task, "sim": c.sim} for c in cells],
            "results": results, "mean": mean_over_elements(results)}


def _infeasible(elem: scenarios.Scenario) -> bool:
    """Whether the robot's feasibility map calls the element (wholly) infeasible."""
    return shipped_map().label(elem).startswith("infeasible")


def mean_over_elements(results: dict[str, Any]) -> dict[str, dict[str, dict[str, float]]]:
    """Per controller and cell, each kept metric averaged over the elements (on the robot,
    over the feasible ones)."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for spec, by_elem in results.items():
        per_cell: dict[str, list[dict[str, float]]] = {}
        for cells in by_elem.values():
            for cell, m in cells.items():
                per_cell.setdefault(cell, [])
                if not m.get("infeasible"):
                    per_cell[cell].append(m)
        out[spec] = {cell: {key: sum(m[key] for m in ms) / len(ms) for key in KEPT + ("max_force",)} if ms else {}
                     for cell, ms in per_cell.items()}
    return out


def table_rows(result: dict[str, Any]) -> tuple[list[str], list[list[Any]]]:
    """Columns and rows of the printed table: ``success / force/ideal`` per cell, one row
    per controller and element, and each controller's mean over the elements."""
    cells = [c["name"] for c in result["cells"]]
    rows = []
    for spec in result["controllers"]:
        by_elem = dict(result["results"][spec], mean=result["mean"][spec])
        for elem, ms in by_elem.items():
            rows.append([f"{spec} | {elem}"] + [_entry(ms.get(c, {})) for c in cells])
    return ["controller | element"] + cells, rows


def _entry(m: dict[str, Any]) -> str:
    """``success / force-to-ideal``; ``(infeasible)`` marks an element the arm cannot extract."""
    if not m:
        return "-"
    text = f"{m['success_rate']:.2f} / {m['force_ratio_ideal']:.2f}"
    return text + " (infeasible)" if m.get("infeasible") else text

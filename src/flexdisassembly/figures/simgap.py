"""The sim-gap suite's figure: success and force / ideal against each perturbation's
level, one curve per controller (means over the suite's elements)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from flexdisassembly.figures.style import save_figure, setup_matplotlib

METRICS = (("success_rate", "success rate"), ("force_ratio_ideal", "force / ideal"))


def _panels(result: dict[str, Any]) -> list[tuple[str, list[tuple[float, str]]]]:
    """Per family: ``(x, cell name)`` points; the clean task is level 0 of each
    perturbation (1 for the tracking gain) and the first point of ``robot``."""
    cells = result["cells"]
    clean = next((c["name"] for c in cells if c["family"] == "clean"), None)
    panels: dict[str, list[tuple[float, str]]] = {}
    for c in cells:
        if c["family"] == "clean":
            continue
        points = panels.setdefault(c["family"], [])
        if not points and clean is not None:
            points.append((1.0 if c["family"] == "gain" else 0.0, clean))
        points.append((1.0 if c["family"] == "robot" else c["level"], c["name"]))
    if not panels and clean is not None:
        panels["clean"] = [(0.0, clean)]
    return list(panels.items())


def plot_suite(result: dict[str, Any], path: str | Path) -> Path:
    """A 2 x families grid; the robot panel has two points, analytic (clean) and robot."""
    plt = setup_matplotlib()
    panels = _panels(result)
    fig, axes = plt.subplots(2, len(panels), figsize=(2.6 * len(panels) + 1.0, 4.6), squeeze=False)
    for j, (family, points) in enumerate(panels):
        points = sorted(points) if family != "robot" else points
        xs = [x for x, _ in points]
        for i, (key, label) in enumerate(METRICS):
            ax = axes[i, j]
            for spec in result["controllers"]:
                ax.plot(xs, [result["mean"][spec][name][key] for _, name in points], marker="o", label=spec)
            if family == "robot":
                ax.set_xticks(xs, ["analytic" if name != "robot" else "robot" for _, name in points])
            if i == 0:
                ax.set_title(family)
                ax.set_ylim(-0.03, 1.03)
            else:
                ax.set_xlabel(_unit(family, result))
            if j == 0:
                ax.set_ylabel(label)
    # One legend under the grid, never over a panel's lines.
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize=7, frameon=False)
    fig._flexdis_bottom = 0.07  # the legend's strip, kept free by save_figure's layout
    fig.suptitle(f"sim gap: {len(result['elements'])} elements x {result['episodes']} episodes, "
                 f"mean over elements", fontsize=9)
    return save_figure(fig, path)


def _unit(family: str, result: dict[str, Any]) -> str:
    for c in result["cells"]:
        if c["family"] == family and c["task"]:
            return next(iter(c["task"]))
    return ""

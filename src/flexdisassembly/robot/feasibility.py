"""Which elements the simulated iiwa 14 can extract at all: the robot's feasibility map.

An element (``k``, ``phi``) is feasible when the arm, in the posture its controller holds,
can carry the element's pull ``F = k d`` at every point of the ideal line from G out to
the extraction distance ``d_s``, with every joint torque within ``margin`` of its limit
(the rest is headroom for the motion's dynamics), and the line is reachable at the fixed
tool orientation. Beyond that a joint saturates, the pull drags the arm back toward G
and no controller of the task can hold the element at ``d_s``: a failure there is the
robot's, not the policy's. The map is the static capacity of
:mod:`flexdisassembly.robot.capacity` over a ``phi x d`` grid, shipped as package data
(``data/robot/feasibility.json``, rebuilt by ``studies/robot_feasibility.py``), so
looking an element up needs neither MuJoCo nor time.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from flexdisassembly.io import read_json

SCHEMA = "flexdisassembly.robot_feasibility/1"
MAP_FILE = ("data", "robot", "feasibility.json")
_GRIDS = ("capacity_N", "limit", "best_capacity_N", "best_limit")


def limit_name(code: int) -> str:
    """``torque J6``, ``reach`` or ``joint limit`` for a binding-limit code of the map."""
    code = int(code)
    if code >= 1:
        return f"torque J{code}"
    return "reach" if code == 0 else "joint limit"


@dataclass(frozen=True)
class Verdict:
    """The map's answer for one element."""

    feasible: bool
    reason: str
    """What binds first along the line (``torque J6``, ``reach``, ``joint limit``)."""
    k_max: float
    """Stiffest element holdable out to ``d_s`` at this ``phi`` (N/m)."""
    k_max_success: float
    """Stiffest element holdable out to the near edge of the success band, ``d_s - tol``."""

    @property
    def label(self) -> str:
        return "feasible" if self.feasible else f"infeasible ({self.reason})"


def _checked(doc: dict, source: str) -> dict:
    """The map document with its fields checked; one-line errors naming the field."""
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise ValueError(f"{source}: schema: must be {SCHEMA!r}, got {doc.get('schema') if isinstance(doc, dict) else doc!r}")
    phi = np.asarray(doc.get("phi_deg"), dtype=np.float64)
    dist = np.asarray(doc.get("distance"), dtype=np.float64)
    if phi.ndim != 1 or phi.size < 2 or np.any(np.diff(phi) <= 0) or phi[0] > -90 or phi[-1] < 90:
        raise ValueError(f"{source}: phi_deg: must be increasing and cover [-90, 90] deg")
    if dist.ndim != 1 or dist.size < 2 or np.any(np.diff(dist) <= 0) or dist[0] <= 0:
        raise ValueError(f"{source}: distance: must be increasing and > 0 m")
    ds, tol, margin = (doc.get(k) for k in ("extraction_distance", "success_distance_tol", "margin"))
    if not (isinstance(ds, (int, float)) and 0 < ds <= dist[-1] + 1e-9):
        raise ValueError(f"{source}: extraction_distance: must be in (0, {dist[-1]:g}] m (the grid's reach), got {ds!r}")
    if not (isinstance(tol, (int, float)) and 0 <= tol < ds):
        raise ValueError(f"{source}: success_distance_tol: must be in [0, {ds:g}) m, got {tol!r}")
    if not (isinstance(margin, (int, float)) and 0 < margin <= 1):
        raise ValueError(f"{source}: margin: must be in (0, 1], got {margin!r}")
    out = {"phi_deg": phi, "distance": dist, "extraction_distance": float(ds), "success_distance_tol": float(tol),
           "margin": float(margin)}
    for name in _GRIDS:
        grid = np.asarray(doc.get(name), dtype=np.float64)
        if grid.shape != (phi.size, dist.size) or not np.all(np.isfinite(grid)):
            raise ValueError(f"{source}: {name}: must be a finite {phi.size} x {dist.size} grid (phi_deg x distance)")
        if name.endswith("capacity_N") and np.any(grid < 0):
            raise ValueError(f"{source}: {name}: capacities must be >= 0 N")
        if name.endswith("limit") and (np.any(grid != np.round(grid)) or np.any(grid < -1) or np.any(grid > 7)):
            raise ValueError(f"{source}: {name}: limit codes must be integers in [-1, 7]")
        out[name] = grid
    return out


class FeasibilityMap:
    """The map: :meth:`verdict` (``feasible(k, phi)`` with its reason) and ``k_max(phi)``."""

    def __init__(self, doc: dict, source: str = "feasibility map"):
        g = _checked(doc, source)
        self.phi_deg, self.distance = g["phi_deg"], g["distance"]
        self.extraction_distance, self.tol, self.margin = g["extraction_distance"], g["success_distance_tol"], g["margin"]
        self.capacity, self.limit = g["capacity_N"], g["limit"].astype(np.int64)
        self.best_capacity, self.best_limit = g["best_capacity_N"], g["best_limit"].astype(np.int64)

    @classmethod
    def load(cls, path: str | Path | None = None) -> "FeasibilityMap":
        """The shipped map, or the one at ``path``."""
        if path is None:
            path = Path(str(resources.files("flexdisassembly").joinpath(*MAP_FILE)))
        return cls(read_json(path), source=str(Path(path).name))

    def row_limits(self, upto: float, best: bool = False) -> tuple[np.ndarray, list[str]]:
        """Per grid ``phi``: the stiffest holdable element out to ``upto`` m and what binds."""
        cap = self.best_capacity if best else self.capacity
        lim = self.best_limit if best else self.limit
        usable = self.distance <= upto + 1e-9
        k = self.margin * cap[:, usable] / self.distance[usable]
        j = np.argmin(k, axis=1)
        rows = np.arange(len(self.phi_deg))
        return k[rows, j], [limit_name(c) for c in lim[:, usable][rows, j]]

    def k_max(self, phi_deg: float, upto: float | None = None) -> tuple[float, str]:
        """Stiffest holdable element at ``phi_deg`` out to ``upto`` (default ``d_s``), linear
        in ``phi`` between grid rows; the reason is the weaker neighbour's."""
        phi = float(phi_deg)
        if not (math.isfinite(phi) and -90.0 <= phi <= 90.0):
            raise ValueError(f"phi: must be in [-90, 90] deg, got {phi_deg!r}")
        ks, reasons = self.row_limits(self.extraction_distance if upto is None else upto)
        i = int(np.clip(np.searchsorted(self.phi_deg, phi, side="right") - 1, 0, len(self.phi_deg) - 2))
        w = (phi - self.phi_deg[i]) / (self.phi_deg[i + 1] - self.phi_deg[i])
        weak = i if ks[i] <= ks[i + 1] else i + 1
        return float((1 - w) * ks[i] + w * ks[i + 1]), reasons[weak]

    def verdict(self, k: float, phi_deg: float) -> Verdict:
        """Can the arm extract the element (``k`` N/m, ``phi_deg``)? With the binding limit."""
        if isinstance(k, bool) or not (isinstance(k, numbers.Real) and math.isfinite(k) and k > 0):
            raise ValueError(f"k: must be a finite number > 0 N/m, got {k!r}")
        k_max, reason = self.k_max(phi_deg)
        k_succ, _ = self.k_max(phi_deg, upto=self.extraction_distance - self.tol)
        return Verdict(bool(k <= k_max), reason, k_max, k_succ)

    def infeasible_fraction(self, scenario, n: int = 25) -> tuple[float, str]:
        """Share of a scenario's elements (its k and phi ranges on an ``n x n`` grid) the arm
        cannot extract, and the most common reason."""
        ks = np.linspace(scenario.k.lo, scenario.k.hi, 1 if scenario.k.fixed else n)
        phis = np.linspace(scenario.phi_deg.lo, scenario.phi_deg.hi, 1 if scenario.phi_deg.fixed else n)
        bad = [self.verdict(float(k), float(p)) for k in ks for p in phis]
        reasons = [v.reason for v in bad if not v.feasible]
        share = len(reasons) / len(bad)
        return share, (max(set(reasons), key=reasons.count) if reasons else "")

    def label(self, scenario) -> str:
        """Table text for a scenario: ``feasible``, ``infeasible (torque J6)``, or ``40% infeasible (torque J6)``."""
        share, reason = self.infeasible_fraction(scenario)
        if share == 0:
            return "feasible"
        return f"infeasible ({reason})" if share == 1 else f"{share:.0%} infeasible ({reason})"

    def scored(self, scenario, k, phi_deg, success) -> dict:
        """What an evaluation on the robot scores: the scenario's label, how many of the
        episodes' elements (arrays ``k``, ``phi_deg``) are infeasible, and the success rate
        over the feasible ones only (None when there are none)."""
        ok = np.array([self.verdict(float(a), float(b)).feasible for a, b in zip(np.ravel(k), np.ravel(phi_deg))])
        wins = np.asarray(success, dtype=bool).ravel()
        return {"robot": self.label(scenario), "infeasible_episodes": int((~ok).sum()),
                "success_rate_feasible": float(wins[ok].mean()) if ok.any() else None}


@lru_cache(maxsize=1)
def shipped_map() -> FeasibilityMap:
    """The map shipped with the package (read once)."""
    return FeasibilityMap.load()


def feasible(k: float, phi_deg: float) -> Verdict:
    """The shipped map's :class:`Verdict` for the element (``k`` N/m, ``phi_deg``)."""
    return shipped_map().verdict(k, phi_deg)

"""The cell-layout study behind ``CellConfig.standoff`` and ``base_height``: how much of a
straight seal run one base pose serves.

    python studies/door_reach.py [--door refrigerator]

The base faces a long edge of the door (at the middle grasp point of that edge), at each
``standoff`` (base axis to the seal, horizontal) and ``base_height`` (base above the seal
plane). The grasp point is slid along the edge by ``y`` and given the reach check of the
global planner (IK at fixed tool orientation for the grasp pose, the approach pose and the
extraction envelope, all inside the joint limits and without touching door or table). For
preferred directions phi = -30, 0, 30 deg, the table gives the length of edge (m) around
the base over which every point passes: the contiguous run of passing ``y`` containing
``y = 0``, in 5 cm steps out to +-0.5 m.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--door", default="refrigerator")
    ap.add_argument("--standoffs", default="0.4,0.45,0.5,0.55,0.6")
    ap.add_argument("--heights", default="0.0,0.15,0.3")
    args = ap.parse_args()

    from flexdisassembly.planning.door_config import Element
    from flexdisassembly.planning.door_files import load_door
    from flexdisassembly.planning.grasp import grasp_points
    from flexdisassembly.planning.global_planner import GlobalPlanner

    base = load_door(args.door)
    ys = np.round(np.arange(-0.5, 0.501, 0.05), 3)
    t0 = time.time()
    print(f"edge length served (m), {args.door} door, long edge; phi -30 / 0 / +30 deg")
    print("base_height \\ standoff | " + " | ".join(args.standoffs.split(",")))
    for h in map(float, args.heights.split(",")):
        cells = []
        for s in map(float, args.standoffs.split(",")):
            cfg = base.replace(cell={"standoff": s, "base_height": h})
            planner = GlobalPlanner(cfg)
            pts = grasp_points(cfg)
            mid = [p for p in pts if p.edge == 1][len([p for p in pts if p.edge == 1]) // 2]
            pos, yaw = planner.station_pose([mid.index])
            served = []
            for phi in (-30.0, 0.0, 30.0):
                ok = {}
                for y in ys:
                    p = dataclasses.replace(mid, position=mid.position + y * mid.tangent, element=Element(300.0, phi))
                    ok[y] = planner.reach(p, pos, yaw) is not None
                if not ok[0.0]:
                    served.append(0.0)
                    continue
                i0 = int(np.argmin(np.abs(ys)))
                lo = i0
                while lo > 0 and ok[ys[lo - 1]]:
                    lo -= 1
                hi = i0
                while hi < len(ys) - 1 and ok[ys[hi + 1]]:
                    hi += 1
                served.append(float(ys[hi] - ys[lo]))
            cells.append(" / ".join(f"{v:.2f}" for v in served))
        print(f"{h:.2f} | " + " | ".join(cells), flush=True)
    print(f"({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()

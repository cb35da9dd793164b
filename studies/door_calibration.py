"""Calibrate the deformable seal of a door and report, per grasp point, the element the
pull test recovers against the configured one.

    python studies/door_calibration.py --door refrigerator [--write] [--out docs/planning.md]

1. Starting from an uncalibrated seal (``k_scale`` 1, ``phi_offset_deg`` 0), the fixed-point
   calibration of :func:`flexdisassembly.planning.seal.calibrate` pull-tests one reference
   point per kind (straight run, corner) and corrects the attachment's stiffness and axis.
2. With the calibrated values, every grasp point is pull-tested (5 directions, -30..30 deg
   around the configured direction, 8 stops out to 95 % of the release distance) and the
   effective ``k`` and preferred direction are compared with the configured ones; also the
   task's force model fitted to all the pulls, and the linearity of the on-axis pull.

``--write`` puts the calibrated values into the door's YAML (its ``k_scale`` and
``phi_offset_deg`` lines); ``--out`` (re)writes the calibration section of a Markdown file.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

BEGIN, END = "<!-- door_calibration:begin -->", "<!-- door_calibration:end -->"


def table(config, rows, log, command: str, wall: float) -> str:
    lines = [BEGIN, f"`{command}` ({wall:.0f} s)", "",
             f"Door `{config.name}`; calibrated `k_scale` = {config.seal.k_scale}, `phi_offset_deg` = "
             f"{config.seal.phi_offset_deg}. Calibration log (reference points, from an uncalibrated seal):", ""]
    lines += [f"- {line}" for line in log]
    lines += ["", "Effective k: force / distance along the configured direction (least squares through 0); "
              "effective phi: direction of least force (parabola through the 5 pull directions). Model fit: "
              "`F = k d (1 + sin theta)` fitted to all 40 stops. Linearity: slope of the second half of the "
              "on-axis pull over the first half.", "",
              "| point | kind | configured k (N/m) | effective k (N/m) | error | configured phi (deg) | effective phi (deg) "
              "| model fit k | model fit phi | model fit rel. RMS | linearity |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for p, f in rows:
        lines.append(f"| {p.index} | {p.kind} | {p.element.k:g} | {f.k:.1f} | {100 * (f.k / p.element.k - 1):+.1f} % | "
                     f"{p.element.phi_deg:+g} | {f.phi_deg:+.1f} | {f.spec_k:.1f} | {f.spec_phi_deg:+.1f} | "
                     f"{f.spec_rel_rms:.3f} | {f.linearity:.2f} |")
    errs = [abs(f.k / p.element.k - 1) for p, f in rows]
    dphi = [abs(f.phi_deg - p.element.phi_deg) for p, f in rows]
    lines += ["", f"Largest |k error| {100 * max(errs):.1f} % (point {rows[errs.index(max(errs))][0].index}); "
              f"largest |phi error| {max(dphi):.1f} deg (point {rows[dphi.index(max(dphi))][0].index}).", END]
    return "\n".join(lines)


def write_yaml(path: Path, config) -> None:
    text = path.read_text()
    ks = ", ".join(f"{k}: {v:g}" for k, v in config.seal.k_scale.items())
    po = ", ".join(f"{k}: {v:g}" for k, v in config.seal.phi_offset_deg.items())
    new, n1 = re.subn(r"^(\s*)k_scale:\s*\{[^}]*\}", rf"\g<1>k_scale: {{{ks}}}", text, flags=re.M)
    new, n2 = re.subn(r"^(\s*)phi_offset_deg:\s*\{[^}]*\}", rf"\g<1>phi_offset_deg: {{{po}}}", new, flags=re.M)
    if n1 != 1 or n2 != 1:
        raise SystemExit(f"--write: {path} needs exactly one 'k_scale: {{...}}' and one 'phi_offset_deg: {{...}}' line")
    path.write_text(new)


def write_section(path: Path, section: str) -> None:
    """Replace the block between the markers (or a ``CALIBRATION_TABLE`` placeholder line)."""
    text = path.read_text() if path.exists() else ""
    pattern = re.compile(rf"{re.escape(BEGIN)}.*?{re.escape(END)}", re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _: section, text)
    elif "CALIBRATION_TABLE" in text:
        text = text.replace("CALIBRATION_TABLE", section, 1)
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text.rstrip("\n") + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--door", default="refrigerator", help="door YAML or shipped name")
    ap.add_argument("--iterations", type=int, default=2)
    ap.add_argument("--write", action="store_true", help="write the calibrated values into the door's YAML")
    ap.add_argument("--out", default=None, help="Markdown file whose calibration section is (re)written")
    args = ap.parse_args()

    from flexdisassembly.planning.door_files import door_config_dir, load_door
    from flexdisassembly.planning.grasp import grasp_points
    from flexdisassembly.planning.calibration import calibrate, fit_element, pull_test

    t0 = time.time()
    config = load_door(args.door)
    fresh = config.replace(seal={"k_scale": {"straight": 1.0, "corner": 1.0},
                                 "phi_offset_deg": {"straight": 0.0, "corner": 0.0}})
    log: list[str] = []
    calibrated = calibrate(fresh, iterations=args.iterations, log=lambda s: (log.append(s), print(s, flush=True)))
    rows = []
    for p in grasp_points(calibrated):
        fit = fit_element(pull_test(calibrated, p.index), p.element.phi_deg)
        rows.append((p, fit))
        print(f"point {p.index:2d} {p.kind:8s} k {p.element.k:g} -> {fit.k:.1f} N/m ({100 * (fit.k / p.element.k - 1):+.1f} %), "
              f"phi {p.element.phi_deg:+g} -> {fit.phi_deg:+.1f} deg", flush=True)
    command = "python studies/door_calibration.py " + " ".join(sys.argv[1:])
    section = table(calibrated, rows, log, command.strip(), time.time() - t0)
    print(section)
    if args.write:
        path = Path(args.door) if Path(args.door).is_file() else door_config_dir() / f"{args.door}.yaml"
        write_yaml(path, calibrated)
        print(f"wrote k_scale/phi_offset_deg into {path}", file=sys.stderr)
    if args.out:
        write_section(Path(args.out), section)
        print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()

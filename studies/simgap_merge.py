"""Merge ``flexdis simgap --json`` results of the same suite run in several processes
(the same elements, cells, episodes and seed, so the same episodes for every controller)
into one result: its table as Markdown (means first, as ``simgap --markdown`` writes it),
its JSON and, optionally, its figure.

    python studies/simgap_merge.py A.json B.json --json ALL.json --markdown ALL.md [--figure F.png]
"""

from __future__ import annotations

import argparse
import json

from flexdisassembly.evaluation.simgap import mean_over_elements, table_rows
from flexdisassembly.experiments.tables import md_table
from flexdisassembly.io import atomic_write_json, atomic_write_text


def merge(parts: list[dict]) -> dict:
    """One result with every part's controllers; refuses parts of different suites."""
    first = parts[0]
    for p in parts[1:]:
        for key in ("episodes", "seed", "elements"):
            if p[key] != first[key]:
                raise SystemExit(f"{key}: differs between the parts ({p[key]!r} vs {first[key]!r})")
        if [c["name"] for c in p["cells"]] != [c["name"] for c in first["cells"]]:
            raise SystemExit("cells: differ between the parts")
    results = {spec: r for p in parts for spec, r in p["results"].items()}
    controllers = [spec for p in parts for spec in p["controllers"]]
    return dict(first, controllers=controllers, results=results, mean=mean_over_elements(results))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts", nargs="+")
    ap.add_argument("--json", required=True)
    ap.add_argument("--markdown", required=True)
    ap.add_argument("--figure")
    args = ap.parse_args()
    result = merge([json.load(open(p)) for p in args.parts])
    atomic_write_json(args.json, result)
    cols, rows = table_rows(result)
    means = [row for row in rows if row[0].endswith(" | mean")]
    atomic_write_text(args.markdown, md_table(cols, means) + "\n\n" + md_table(cols, rows) + "\n")
    if args.figure:
        from flexdisassembly.figures.simgap import plot_suite  # lazy: matplotlib only for the figure

        plot_suite(result, args.figure)
    print(f"wrote {args.json}, {args.markdown}")


if __name__ == "__main__":
    main()

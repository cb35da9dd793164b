"""``flexdis scenarios``: the presets, the named scenario sets and the scenario text form."""

from __future__ import annotations

from flexdisassembly import scenarios
from flexdisassembly.cli.options import print_table


def register(sub) -> None:
    p = sub.add_parser("scenarios", help="list scenario presets, named scenario sets and the text form")
    p.set_defaults(func=run)


def run(args) -> int:
    rows = []
    for s in scenarios.presets():
        where = "train" if s.name in scenarios.TABLE2_TRAIN else ""
        if s.name in scenarios.TABLE2_TEST:
            where = (where + ", test").strip(", ")
        label = f"k {scenarios.PRESET_NAMES[s.name[0]]}, direction {scenarios.PRESET_NAMES[s.name[1]]}"
        rows.append([s.name, s.k.text(), s.phi_deg.text(), label, where])
    print_table("Scenario presets (k-letter then direction-letter; S = SS)", ["name", "k (N/m)", "phi (deg)", "meaning", "Table 2"], rows)
    print_table("Named scenario sets (flexdis evaluate --test NAME, flexdis baseline CONTROLLER --scenario NAME)",
                ["set", "scenarios"], [[name, "  ".join(texts)] for name, texts in scenarios.SCENARIO_SETS.items()])
    print(f"Directions admitted: phi in [-{scenarios.PHI_LIMIT_DEG:g}, {scenarios.PHI_LIMIT_DEG:g}] deg (in front of the door)")
    print("Custom: k=450,phi=-20 | k=200:700,phi=-30:30 | k=U,phi=O | a .yaml/.toml file with keys k, phi")
    return 0

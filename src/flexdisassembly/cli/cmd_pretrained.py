"""``flexdis pretrained``: the policies shipped inside the package (``pretrained:NAME``)."""

from __future__ import annotations

from flexdisassembly.agents.pretrained import card_summary, list_pretrained
from flexdisassembly.cli.options import print_table


def register(sub) -> None:
    p = sub.add_parser("pretrained", help="list the shipped pretrained policies (use them as pretrained:NAME)")
    p.set_defaults(func=run)


def run(args) -> int:
    names = list_pretrained()
    if not names:
        print("no pretrained policies in this install")
        return 0
    print_table("Pretrained policies (use as pretrained:NAME wherever a run folder is accepted; card: NAME/card.md)",
                ["name", "card"], [[f"pretrained:{n}", card_summary(n)] for n in names])
    return 0

"""`dfsu`: the functional-area detector's command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def get_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dfsu", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("categories", help="print the ontology: ids, names, hierarchy, colours")
    return parser


def cmd_categories() -> str:
    from kitchen_sim.ontology import CATEGORIES

    rows = [f"{'id':>2}  {'name':<24} {'hierarchy':<58} colour"]
    for c in CATEGORIES:
        path = f"{c.location} > {c.function}"
        rows.append(f"{c.id:>2}  {c.name:<24} {path:<58} #{bytes(c.colour).hex()}")
    return "\n".join(rows)


def main(argv: Sequence[str] | None = None) -> int:
    args = get_parser().parse_args(argv)
    if args.command == "categories":
        print(cmd_categories())
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Command line: ``python -m pipeline <command>``.

Every user-facing failure is one line on stderr and a non-zero exit code: 2 for bad input
(a malformed study, a parameter outside the domain), 1 for a failed run.  No tracebacks.
"""

from __future__ import annotations

import argparse
import sys

from .domain import DomainError, InfeasibleError

__all__ = ["main"]


def _paper(args) -> int:
    from .paper import format_table, reproduction_table

    df = reproduction_table()
    print(format_table(df))
    n_ok = int((df["reproduced"] == "reproduced").sum())
    print(f"\n{n_ok} of {len(df)} claims reproduced")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m pipeline",
        description="IOSTV-HF via-point trajectories: reproduce the article, run studies, "
        "record and report.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    p = sub.add_parser("paper", help="print the reproduction table of the article's claims")
    p.set_defaults(func=_paper)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (DomainError, InfeasibleError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130

"""`cross` command line (SPEC section 4): train, eval, experiment, report."""

from __future__ import annotations

import argparse
import sys

SUBCOMMANDS = {
    "train": "train CROSS: cross train CONFIG --data DATASET --out RUN [--resume] [--max-steps N]",
    "eval": "evaluate a run: cross eval RUN --data DATASET --split SPLIT",
    "experiment": "run a grid of train/eval runs: cross experiment EXPERIMENT --out DIR",
    "report": "write an HTML report: cross report RUN|DIR --out FILE.html",
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cross", description="CROSS cross-view localization.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_text in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, description=help_text)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command is None:
        build_parser().print_help()
        return 0
    print(f"cross {args.command}: not available yet (the training issue adds it). "
          f"Subcommands: {', '.join(SUBCOMMANDS)}.", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())

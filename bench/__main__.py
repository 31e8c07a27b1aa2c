"""`python -m bench` (`make bench`): run every bench/bench_*.py module's `run()` and print
one table. Each row: name, median, p95 (where the benchmark measures one), target, frames,
and whether the target is met. `--markdown PATH` also writes the table as the docs'
Markdown (docs/results/benchmarks.md); `--only NAME` runs just those modules."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from pathlib import Path

import cv2

from bench.report import COMMAND, markdown_table, text_table


def modules() -> list[str]:
    folder = Path(__file__).parent
    return sorted(m.name for m in pkgutil.iter_modules([str(folder)]) if m.name.startswith("bench_"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--markdown", type=Path, default=None, metavar="PATH",
                        help="also write the table as Markdown there (make bench: docs/results/benchmarks.md)")
    parser.add_argument("--only", action="append", default=None, choices=modules(), metavar="NAME",
                        help=f"run only this module (repeatable): {', '.join(modules())}")
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)   # targets are for one core
    rows = []
    for name in args.only or modules():
        print(f"running {name} ...", file=sys.stderr, flush=True)
        rows.extend(importlib.import_module(f"bench.{name}").run())
    print(text_table(rows))
    if args.markdown is not None:
        command = COMMAND if args.only is None else "python -m bench " + " ".join(
            f"--only {n}" for n in args.only) + f" --markdown {args.markdown}"
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(markdown_table(rows, command=command))
        print(f"wrote {args.markdown}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``flatplay view DIR... [--out SITE_DIR] [--title TEXT]``: a static site over run directories.

Writes a self-contained site (``index.html`` plus copied images and local scripts; no server, no
network; it opens from the file system and can be copied anywhere) over any mix of run directories,
``--seeds`` folders, sweeps and compare outputs (:mod:`plan.viewer.site`). Bad input (a folder with
no runs, an ``--out`` that is a file) is one line and exit 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flatplay.errors import ConfigError
from plan.viewer.site import build_site, describe


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flatplay view",
        description="Write a static site (grid of runs, run pages with a step slider, comparison pages) over "
                    "run directories, --seeds folders, sweeps and compare outputs.")
    parser.add_argument("dirs", nargs="*", metavar="DIR",
                        help="run directory, --seeds folder, sweep or compare output (searched recursively)")
    parser.add_argument("--out", default="view", help="site folder to write (default: ./view); replaced whole")
    parser.add_argument("--title", default="flatplay runs", help="heading of the grid page")
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args, unknown = make_parser().parse_known_args(list(argv or []))
    except SystemExit as e:  # --help
        return int(e.code or 0)
    if unknown:
        raise ConfigError(f"unknown argument {unknown[0]!r} (see flatplay view --help)")
    if not args.dirs:
        raise ConfigError("give at least one DIR: a run directory, a --seeds folder, a sweep or a compare output")
    result = build_site(args.dirs, Path(args.out), title=args.title)
    for run, problem in result["problems"]:  # damaged files are shown on the pages, and said here
        print(f"flatplay view: note: run {run}: {problem}", file=sys.stderr)
    print(f"flatplay view: {describe(result)} in {result['index']} (open it in a browser)")
    return 0

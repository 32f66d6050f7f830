"""The ``maglev`` command line: scenario runner, checks, validation and sweeps.

Every user error (bad scenario file, bad option) prints one line naming the file, the
key and the value, and exits with code 2 -- never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__
from .params import ScenarioError, describe, load_scenario, parse_override

EXIT_USAGE = 2

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors on one line with exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _overrides(items: list[str] | None) -> dict:
    out = {}
    for item in items or []:
        key, value = parse_override(item)
        out[key] = value
    return out


def cmd_check(args) -> int:
    params = load_scenario(args.scenario, _overrides(args.set))
    print(describe(params))
    return 0


def cmd_list(args) -> int:
    import tomllib

    directory = Path(args.dir) if args.dir else SCENARIO_DIR
    files = sorted(directory.glob("*.toml"))
    if not files:
        print(f"no scenarios in {directory}")
        return 0
    width = max(len(f.stem) for f in files)
    for f in files:
        try:
            desc = tomllib.loads(f.read_text()).get("scenario", {}).get("description", "")
        except (OSError, tomllib.TOMLDecodeError) as exc:
            desc = f"(unreadable: {exc})"
        print(f"{f.stem:<{width}}  {desc}")
    return 0


def cmd_snapshot(args) -> int:
    from .render import snapshot

    params = load_scenario(args.scenario, _overrides(args.set))
    try:
        out = snapshot(params, args.out, station_m=args.station)
    except Exception as exc:  # no OpenGL on this machine, unwritable path...
        raise ScenarioError(f"{args.out}: cannot render: {exc}") from None
    print(out)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="maglev", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"maglev_mj {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p_check = sub.add_parser("check", help="validate a scenario file and print the resolved parameters")
    p_check.add_argument("scenario", help="scenario TOML file")
    p_check.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                         help="override a parameter (value is a TOML literal); repeatable")
    p_check.set_defaults(func=cmd_check)

    p_snap = sub.add_parser("snapshot", help="render the vehicle on its guideway to a PNG (offscreen)")
    p_snap.add_argument("scenario", help="scenario TOML file")
    p_snap.add_argument("--out", default="runs/snapshot.png", help="PNG file to write")
    p_snap.add_argument("--station", type=float, help="station of the vehicle centre, m (default: start)")
    p_snap.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a parameter")
    p_snap.set_defaults(func=cmd_snapshot)

    p_list = sub.add_parser("list", help="list the shipped scenarios with their descriptions")
    p_list.add_argument("--dir", help="scenario directory (default: the shipped scenarios/)")
    p_list.set_defaults(func=cmd_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except ScenarioError as exc:
        print(f"maglev: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())

"""The `cdpr-drake` command line.

Bad input (a ConfigError) becomes one line on stderr and exit status 2.
"""

import argparse
import sys

from cdpr_drake.errors import ConfigError


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cdpr-drake",
        description="Visual servoing of cable-driven parallel robots, in Drake.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    from cdpr_drake import commands

    commands.add_all(sub)
    return parser


class _Parser(argparse.ArgumentParser):
    pass


def main(argv=None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        print(f"cdpr-drake: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cdpr-drake: interrupted", file=sys.stderr)
        return 130

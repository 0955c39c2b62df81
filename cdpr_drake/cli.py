"""The `cdpr-drake` command line.

Bad input (a ConfigError) becomes one line on stderr and exit status 2.
"""

import argparse
import sys

from cdpr_drake.common.errors import ConfigError


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit status 2."""

    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="cdpr-drake",
        description="Visual servoing of cable-driven parallel robots, in Drake.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    from cdpr_drake import commands

    commands.add_all(sub)
    return parser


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

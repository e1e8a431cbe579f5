"""The ``softraster`` command. Each subcommand lives in softraster/commands/<name>.py and
provides ``add_parser(subparsers)``; errors of the softraster hierarchy print one line and
exit with status 2."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from .errors import SoftrasterError

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS = ("render", "depth", "figures", "demo", "golden", "compare", "stages", "view", "explain")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="softraster",
        description="A pure-numpy reference rasterizer that computes what OpenGL computes.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"softraster {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in COMMANDS:
        importlib.import_module(f".commands.{name}", __package__).add_parser(subparsers)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    arguments = parser.parse_args(argv)
    try:
        return int(arguments.func(arguments) or 0)
    except SoftrasterError as error:
        print(f"softraster {arguments.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"softraster {arguments.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a command that stopped reading (| head)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The ``softraster`` command. Each subcommand lives in softraster/commands/<name>.py and
provides ``add_parser(subparsers)``; errors of the softraster hierarchy print one line and
exit with status 2.

The conventions every subcommand inherits from here (its parser is a :class:`Parser`, made by
``subparsers.add_parser``): one help style (:class:`HelpFormatter`: a default is shown only
where there is one and the help does not state it), one prefix for errors and warnings naming
the whole subcommand (``softraster golden generate: error: ...``, :func:`command_name`), and
warnings as one line without a source line (:func:`format_warning`).
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import warnings

from .errors import SoftrasterError, SoftrasterWarning
from .version import __version__

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS = ("render", "depth", "figures", "demo", "golden", "compare", "meshes", "stages", "view", "explain")


class HelpFormatter(argparse.HelpFormatter):
    """Help with the defaults that mean something: ``(default: X)`` is added to an option's help
    unless its default is None, False or empty, or the help already speaks of its default."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if ("default" in text.lower() or not action.option_strings or default is argparse.SUPPRESS
                or default is None or default is False or default == [] or default == ""):
            return text
        shown = " ".join(str(v) for v in default) if isinstance(default, (list, tuple)) else "%(default)s"
        return f"{text} (default: {shown})"


#: What a negative number looks like on the command line: -5, -.5, -5., -1e3, -2.5E-7, -inf, -nan.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class Parser(argparse.ArgumentParser):
    """The parser of softraster and of each subcommand: :class:`HelpFormatter` always (a
    subcommand's own formatter_class is replaced, so all help reads alike), and the innermost
    subcommand's prog recorded as ``command_prog`` for :func:`command_name`."""

    def __init__(self, *args, **kwargs):
        kwargs["formatter_class"] = HelpFormatter
        super().__init__(*args, **kwargs)
        # a value that starts with '-' is a negative number, not an option, in scientific notation
        # too ('--eye -1e1 0 5', '--scale -1e308'): argparse's own pattern knows only -5 and -.5
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message):
        """One line, as every softraster error: '<prog>: error: <message>' and exit status 2
        (argparse would print the whole usage block first)."""
        self.exit(2, f"{self.prog}: error: {message}\n")

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        if getattr(namespace, "command_prog", None) is None:  # the innermost parser finishes first
            namespace.command_prog = self.prog
        return namespace, extras


def command_name(arguments: argparse.Namespace) -> str:
    """The whole subcommand, as errors and warnings name it: 'softraster golden generate'."""
    return getattr(arguments, "command_prog", None) or f"softraster {getattr(arguments, 'command', '')}".strip()


def format_warning(prefix: str):
    """A ``warnings.formatwarning`` that writes '<prefix>: warning: <message>' (and the category
    for warnings not of softraster's), without Python's source line."""

    def formatted(message, category, filename, lineno, line=None):
        kind = "" if issubclass(category, SoftrasterWarning) else f" ({category.__name__})"
        return f"{prefix}: warning: {message}{kind}\n"

    return formatted


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="softraster",
        description="A pure-numpy reference rasterizer that computes what OpenGL computes.",
    )
    parser.add_argument("--version", action="version", version=f"softraster {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in COMMANDS:
        importlib.import_module(f".commands.{name}", __package__).add_parser(subparsers)
    return parser


#: A list of numbers separated by commas or an "x" that starts with a minus ("-1,10", "-0.5,2,3",
#: "-5x10"): a value, not an option, although argparse would read any token that starts with "-"
#: and is not one plain negative number as an option.
NEGATIVE_LIST = re.compile(r"^-\d*\.?\d+(?:[eE][-+]?\d+)?(?:[,x]-?\d*\.?\d+(?:[eE][-+]?\d+)?)+$")


def join_negative_lists(argv: list[str]) -> list[str]:
    """``["--pixel", "-1,10"]`` -> ``["--pixel=-1,10"]``: a negative list of numbers after a long
    option is that option's value (so ``--pixel -1,10`` and ``--size -5x10`` get the range
    message, as ``--pixel=-1,10`` does, not argparse's "expected one argument")."""
    joined: list[str] = []
    for token in argv:
        previous = joined[-1] if joined else ""
        if NEGATIVE_LIST.match(token) and previous.startswith("--") and "=" not in previous and previous != "--":
            joined[-1] = f"{previous}={token}"
        else:
            joined.append(token)
    return joined


def main(argv=None) -> int:
    parser = build_parser()
    arguments, extras = parser.parse_known_args(join_negative_lists(list(sys.argv[1:] if argv is None else argv)))
    if extras:  # named by the subcommand that was given them, not by the top parser
        print(f"{command_name(arguments)}: error: unrecognized arguments: {' '.join(extras)}", file=sys.stderr)
        return 2
    prefix = command_name(arguments)
    previous_format = warnings.formatwarning
    warnings.formatwarning = format_warning(prefix)
    try:
        return int(arguments.func(arguments) or 0)
    except SoftrasterError as error:
        print(f"{prefix}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return 130
    except MemoryError as error:  # numpy's "Unable to allocate 1.12 GiB for an array with shape ..."
        detail = f" ({str(error).strip()})" if str(error).strip() else ""
        print(f"{prefix}: error: out of memory{detail}: the input needs more memory than this machine gives; "
              f"use a smaller --size or a mesh with fewer faces", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into a command that stopped reading (| head)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 141
    finally:
        warnings.formatwarning = previous_format


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

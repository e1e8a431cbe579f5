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
import contextlib
import importlib
import os
import re
import signal
import sys
import threading
import warnings

from .errors import SoftrasterError, SoftrasterWarning, did_you_mean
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
        (argparse would print the whole usage block first), with the closest choice of an invalid
        one (a subcommand, a --cull mode)."""
        self.exit(2, f"{self.prog}: error: {message}{closest_choice(message)}\n")

    def parse_known_args(self, args=None, namespace=None):
        if args is not None:  # a subcommand's parser gets its own arguments: its runs of numbers joined
            args = join_number_runs(list(args), self.number_run_spellings())
        namespace, extras = super().parse_known_args(args, namespace)
        if getattr(namespace, "command_prog", None) is None:  # the innermost parser finishes first
            namespace.command_prog = self.prog
            # its options, for the closest one to an unrecognized option (argparse keeps no public list)
            namespace.command_options = tuple(s for action in self._actions for s in action.option_strings)
        return namespace, extras

    def number_run_spellings(self) -> dict:
        """{spelling: option} of this parser's options marked ``number_run`` (``--background R G B
        [A]``): the option and each prefix of it that names no other option (argparse's
        abbreviations; '--back' of render, which has --backend too, stays ambiguous)."""
        options = [s for action in self._actions for s in action.option_strings if s.startswith("--")]
        marked = [s for action in self._actions if getattr(action, "number_run", False) for s in action.option_strings]
        spellings = {}
        for option in marked:
            for end in range(3, len(option) + 1):
                prefix = option[:end]
                if prefix == option or [o for o in options if o.startswith(prefix)] == [option]:
                    spellings[prefix] = option
        return spellings


#: argparse's message for a value outside an argument's choices (Python 3.11 to 3.13 quote them).
INVALID_CHOICE = re.compile(r"invalid choice: '(?P<given>[^']*)' \(choose from (?P<choices>.*)\)$")


def closest_choice(message: str) -> str:
    """"; did you mean 'X'?" for argparse's invalid-choice ``message`` when one choice is close to
    the value given (letter case ignored), else ""."""
    match = INVALID_CHOICE.search(message)
    if not match:
        return ""
    choices = re.findall(r"'([^']*)'", match["choices"]) or [c.strip() for c in match["choices"].split(",")]
    return did_you_mean(match["given"], choices)


def closest_option(extras: list[str], options) -> str:
    """"; did you mean '--shading'?" for the first unrecognized token that looks like an option
    ('--shadng', '--shadng=phong') when one of ``options`` is close, else ""."""
    for token in extras:
        if token.startswith("--") and token.partition("=")[0] not in options:  # (an option itself: after '--')
            hint = did_you_mean(token.partition("=")[0], [o for o in options if o.startswith("--")])
            if hint:
                return hint
    return ""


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


def join_number_runs(argv: list[str], options: dict) -> list[str]:
    """``["--background", "1", "0", "0", "cube"]`` -> ``["--background=1 0 0", "cube"]``: the
    run of numbers after an option whose value is 3 or 4 of them (``options``: each spelling the
    parser takes, its unique prefixes included, -> the option) is its one value, so that the source
    after the run is not taken for one more (argparse's nargs='+' would take it, and nargs=4
    refuses R G B). No number after it, or after '--': the tokens as they are."""
    joined: list[str] = []
    index = 0
    while index < len(argv):
        token = argv[index]
        if token == "--":  # the rest is positional
            return joined + argv[index:]
        run = index + 1
        if token in options:
            while run < len(argv) and _is_number(argv[run]):
                run += 1
        if run > index + 1:
            joined.append(f"{options[token]}={' '.join(argv[index + 1:run])}")
        else:
            joined.append(token)
        index = max(run, index + 1)
    return joined


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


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


class _StdoutFailed(Exception):
    """A write to standard output failed (other than a closed pipe): ``args[0]`` the OSError."""


class _GuardedStdout:
    """Standard output while a command runs: what a failing write raises is told apart from the
    command's other errors (a full disk under ``> /dev/full`` is standard output's, not a file's)."""

    def __init__(self, stream):
        self._stream = stream

    def _guarded(self, call, *args):
        try:
            return call(*args)
        except BrokenPipeError:
            raise
        except OSError as error:
            raise _StdoutFailed(error) from None

    def write(self, text):
        return self._guarded(self._stream.write, text)

    def writelines(self, lines):
        return self._guarded(self._stream.writelines, lines)

    def flush(self):
        return self._guarded(self._stream.flush)

    def __getattr__(self, name):  # fileno, encoding, isatty, buffer, ...: the stream's own
        return getattr(self._stream, name)


def _silence(stream) -> None:
    """Point ``stream``'s file descriptor at the null device, so that what is still buffered in it
    fails nowhere when Python exits (a full disk, a reader that stopped: said once already)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        descriptor = stream.fileno()
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, descriptor)
        os.close(null)


#: Signals that stop a command as Ctrl-C does (SIGINT): what ``timeout``, ``kill``, a CI job's
#: cancel or ``docker stop`` send (SIGTERM), and a closed terminal (SIGHUP). Each is handed to the
#: SIGINT handler of the moment, so that every clean-up of a Ctrl-C runs (outputs not yet complete
#: removed, worker pools stopped); the exit status is 128 + the signal's number. A signal the
#: command inherited ignored (``nohup``, ``trap '' HUP``) stays ignored.
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))


class _Stopped:
    """The stop signals as Ctrl-C while a command runs (main thread only), and which one came."""

    def __init__(self):
        self.previous, self.received = {}, None

    def __enter__(self) -> "_Stopped":
        if threading.current_thread() is threading.main_thread():
            for number in STOP_SIGNALS:
                if signal.getsignal(number) is signal.SIG_IGN:  # nohup, trap '' HUP: it keeps ignoring it
                    continue
                self.previous[number] = signal.signal(number, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for number, handler in self.previous.items():
            signal.signal(number, handler)

    def _handler(self, number, frame) -> None:
        self.received = number
        handler = signal.getsignal(signal.SIGINT)  # softraster.golden_tasks defers it inside a pool's calls
        if callable(handler):
            handler(signal.SIGINT, frame)
        else:
            raise KeyboardInterrupt


def main(argv=None) -> int:
    parser = build_parser()
    arguments, extras = parser.parse_known_args(join_negative_lists(list(sys.argv[1:] if argv is None else argv)))
    if extras:  # named by the subcommand that was given them, not by the top parser
        print(f"{command_name(arguments)}: error: unrecognized arguments: {' '.join(extras)}"
              f"{closest_option(extras, getattr(arguments, 'command_options', ()))}", file=sys.stderr)
        return 2
    prefix = command_name(arguments)
    previous_format = warnings.formatwarning
    warnings.formatwarning = format_warning(prefix)
    stdout = sys.stdout
    if stdout is not None:  # (None when standard output is closed: print() then writes nothing, as before)
        sys.stdout = _GuardedStdout(stdout)
    stopped = _Stopped()
    try:
        with stopped:
            status = int(arguments.func(arguments) or 0)
        if sys.stdout is not None:
            sys.stdout.flush()  # a full disk is said here, not as an error at exit
        return status
    except _StdoutFailed as failed:
        error = failed.args[0]
        _silence(stdout)
        print(f"{prefix}: error: cannot write to standard output ({error.strerror or error})", file=sys.stderr)
        return 2
    except SoftrasterError as error:
        print(f"{prefix}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if stopped.received is not None:
            print(f"{prefix}: stopped by {signal.Signals(stopped.received).name}", file=sys.stderr)
            return 128 + int(stopped.received)
        print(f"{prefix}: interrupted", file=sys.stderr)
        return 130
    except MemoryError as error:  # numpy's "Unable to allocate 1.12 GiB for an array with shape ..."
        detail = f" ({str(error).strip()})" if str(error).strip() else ""
        print(f"{prefix}: error: out of memory{detail}: the input needs more memory than this machine gives; "
              f"use a smaller --size or a mesh with fewer faces", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into a command that stopped reading (| head)
        _silence(stdout)
        return 141
    finally:
        sys.stdout = stdout
        warnings.formatwarning = previous_format


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

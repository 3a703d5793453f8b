"""piezo-openloop: the user command (docs/interfaces.md "CLI contract").

Exit status 0 on success; on bad input a one-line error naming the file, field or
parameter at fault and exit status 2, never a traceback for a user error.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable

from piezo_openloop import __version__
from piezo_openloop.cli import commands
from piezo_openloop.errors import Interrupted, UserError

# Every error type of the package derives from UserError (piezo_openloop.errors).
USER_ERRORS: tuple[type[BaseException], ...] = (UserError, FileNotFoundError)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand; given ``command``, the others are listed (name
    and help) without their arguments, so that their modules are not imported: compare,
    diagnose and the studies import scipy.signal and matplotlib, about 1.4 s of CPU
    that a ``run`` (a test, a lab script) would otherwise spend before it starts."""
    parser = argparse.ArgumentParser(
        prog="piezo-openloop",
        description="Sensorless open-loop positioning of piezo actuators: run, simulate, "
        "identify, compare.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (register, _) in commands.COMMANDS.items():
        p = sub.add_parser(
            name, help=commands.HELP[name].replace("%", "%%"), description=commands.HELP[name]
        )
        if command is None or name == command:
            register(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # the subcommand is the first word that is not an option (the top-level options
    # take no value); an unknown one gets the full parser and its error
    command = next((a for a in argv if not a.startswith("-")), None)
    args = build_parser(command if command in commands.COMMANDS else None).parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = commands.COMMANDS[args.command][1]
    from piezo_openloop.graph.procs import signals_interrupt

    try:
        with signals_interrupt():  # SIGTERM and SIGHUP act as Ctrl-C
            return handler(args)
    except USER_ERRORS as exc:
        print(f"piezo-openloop {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else int(signal.SIGINT)
        name = signal.Signals(signum).name
        print(f"piezo-openloop {args.command}: interrupted ({name})", file=sys.stderr)
        return 128 + signum


if __name__ == "__main__":
    raise SystemExit(main())

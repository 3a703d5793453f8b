"""piezo-openloop: the user command (subcommands per INTERFACES.md)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    print("piezo-openloop: not implemented yet", file=sys.stderr)
    return 2

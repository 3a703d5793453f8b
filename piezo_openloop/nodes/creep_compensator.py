"""creep_compensator: not implemented yet (issue 5, the node graph)."""

import sys


def main() -> None:
    print("creep_compensator: not implemented yet (issue 5)", file=sys.stderr)
    raise SystemExit(2)

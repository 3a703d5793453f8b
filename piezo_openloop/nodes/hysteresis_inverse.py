"""hysteresis_inverse: not implemented yet (issue 5, the node graph)."""

import sys


def main() -> None:
    print("hysteresis_inverse: not implemented yet (issue 5)", file=sys.stderr)
    raise SystemExit(2)

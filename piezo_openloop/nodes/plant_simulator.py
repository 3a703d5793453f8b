"""plant_simulator: not implemented yet (issue 5, the node graph)."""

import sys


def main() -> None:
    print("plant_simulator: not implemented yet (issue 5)", file=sys.stderr)
    raise SystemExit(2)

"""Judge one ``ros2 launch piezo_openloop openloop.launch.py`` run from its bag and its
launch log (tools/launch_tally.sh runs it after each launch); prints one line, exit
status 0 when the run is as documented, 1 otherwise.

    python tools/check_launch_bag.py BAG LOG [--graph open_loop|closed_loop] [--stopped]

A completed run (default): every node's process "finished cleanly" (status 0), the
generator logged ``done: N published``, and the bag holds those N reference samples and,
on every chain topic of the graph (the registry's signals its nodes publish), a sample
at each of their stamps (the driver's end-of-run ramp after the ``end_of_run`` event is
not the run's: ``load_run`` cuts it).  ``--stopped`` (SIGINT to the launch mid-run): the
generator exits 1 (a run stopped early) after ``stopped before the end: P of N samples
published``, every other node 0, and the bag holds those P reference samples and each of
their stamps on every chain topic.  Without a ROS install: the bag part alone works on
any bag (LOG ``-``).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

#: a launch log line of a process's end (launch's ExecuteProcess)
EXIT_LINE = re.compile(
    r"\[(?P<node>[a-z_]+)-\d+\]: process (?:has finished cleanly|has died \[pid \d+, "
    r"exit code (?P<code>-?\d+))"
)
DONE = re.compile(r"done: (\d+) published")
STOPPED = re.compile(r"stopped before the end: (\d+) of (\d+) samples published")


def exit_codes(log: str) -> dict[str, int]:
    """Node name -> its exit status, from launch's process lines."""
    return {m["node"]: int(m["code"] or 0) for m in EXIT_LINE.finditer(log)}


def chain_signals(graph: str) -> list[str]:
    """The signals the nodes of ``graph`` publish (what its bag must hold)."""
    from piezo_openloop import registry

    nodes = [registry.NODES[n] for n in registry.graph_nodes(graph)]
    return sorted({s for n in nodes for s in n.publishes})


def check(bag: Path, log: str | None, graph: str, stopped: bool) -> tuple[bool, str]:
    """(as documented?, one line saying what was found)."""
    from piezo_openloop import registry
    from piezo_openloop.errors import RunDataError
    from piezo_openloop.io import load_run

    problems: list[str] = []
    expected = None
    words = []
    if log is not None:
        codes = exit_codes(log)
        want = {n: 0 for n in registry.graph_nodes(graph)}
        if stopped:
            want["reference_generator"] = 1
        if codes != want:
            problems.append(f"exit codes {codes} (expected {want})")
        found = (STOPPED if stopped else DONE).search(log)
        if found is None:
            problems.append("no " + ("'stopped before the end'" if stopped else "'done'") + " line")
        else:
            expected = int(found[1])
            words.append(f"published {expected}")
        words.append("codes " + ",".join(f"{n}={c}" for n, c in sorted(codes.items())))
        if stopped and "stopping the run: displacement is" in log:
            problems.append("the max_lag_s bound stopped the run before the SIGINT")
    try:
        data = load_run(bag)
    except RunDataError as exc:
        return False, f"{bag.name}: {exc}; " + "; ".join(words + problems)
    present = {s for s in chain_signals(graph) if getattr(data, s, None) is not None}
    absent = sorted(set(chain_signals(graph)) - present)
    if absent:
        problems.append(f"no samples on {absent}")
    reference = data.reference
    n_ref = 0 if reference is None else int((reference == reference).sum())
    if expected is not None and n_ref != expected:
        problems.append(f"reference has {n_ref} samples, the generator published {expected}")
    missing = {k: v for k, v in data.missing_samples.items() if k in present}
    if missing:
        problems.append(f"missing samples {missing}")
    if data.duplicate_samples:
        problems.append(f"duplicate samples {data.duplicate_samples}")
    words.insert(0, f"reference {n_ref}, grid {data.time.size}, end ramp {data.end_of_run_samples}")
    ok = not problems
    return ok, f"{bag.name}: {'OK' if ok else 'FAIL'}: " + "; ".join(words + problems)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path)
    parser.add_argument("log", help="the launch's output ('-': check the bag only)")
    parser.add_argument("--graph", default="open_loop", choices=("open_loop", "closed_loop"))
    parser.add_argument("--stopped", action="store_true", help="SIGINT mid-run")
    opts = parser.parse_args()
    log = None if opts.log == "-" else Path(opts.log).read_text(errors="replace")
    ok, line = check(opts.bag, log, opts.graph, opts.stopped)
    print(line)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

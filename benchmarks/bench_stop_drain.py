"""Stops drain (issue 26 item 4): a signal to ``piezo-openloop run`` in the middle of a
realtime run, repeated; each time, how many of the samples the generator published are
missing from the bag on any chain topic (0 expected).

Run:  .venv-jazzy/bin/python benchmarks/bench_stop_drain.py [--runs 10] [--signal TERM]
      [--rate 1000] [--after-s 2]

Each run: ``run --pacing realtime`` of a 300 s scenario at ``--rate`` Hz (the default
samples per message), the signal ``--after-s`` after the generator's first sample; then
the generator's "stopped before the end: X of N samples published" against
``load_run`` of the bag (its samples and the missing ones per signal).  Prints one line
per run and the count of runs with 0 lost, with the machine's load.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as in the nodes and the tests

import argparse
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def one_run(folder: Path, sig: signal.Signals, rate: float, after_s: float) -> tuple[int, int]:
    """(published, lost) of one stopped run."""
    from piezo_openloop.io import load_run

    bag = folder / "bag"
    cmd = [sys.executable, "-m", "piezo_openloop.cli.main", "run", "--bag", str(bag)]
    cmd += ["--pacing", "realtime", "--set", f"*:sample_rate_hz={rate:g}"]
    cmd += ["--set", "reference_generator:scenario.duration_s=300"]
    with open(folder / "cli.log", "wb") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    gen_log = folder / "bag_logs" / "reference_generator.log"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if gen_log.is_file() and "publishing from" in gen_log.read_text():
            break
        time.sleep(0.2)
    time.sleep(after_s)
    proc.send_signal(sig)
    proc.wait(timeout=300)
    found = re.findall(r"(\d+) of \d+ samples published", gen_log.read_text())
    published = int(found[-1]) if found else -1
    data = load_run(bag)
    lost = published - data.time.size + sum(data.missing_samples.values())
    return published, lost


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--signal", default="TERM", choices=["INT", "TERM", "HUP"])
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--after-s", type=float, default=2.0)
    args = parser.parse_args()
    sig = signal.Signals[f"SIG{args.signal}"]
    clean = 0
    for k in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            published, lost = one_run(Path(tmp), sig, args.rate, args.after_s)
        clean += lost == 0 and published > 0
        load = os.getloadavg()[0]
        print(
            f"run {k + 1}: SIG{args.signal} at {args.rate:g} Hz: {published} published, "
            f"{lost} lost (load {load:.1f})",
            flush=True,
        )
    print(f"{clean} of {args.runs} runs with 0 samples lost")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

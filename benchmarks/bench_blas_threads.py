"""CPU and wall time of one identification fit with OpenBLAS's default threads and with one.

Run:  OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_blas_threads.py
      .venv/bin/python benchmarks/bench_blas_threads.py

The fit is test/identify/test_preset_targets.py's model fixture: the bimorph preset's
identification runs (120 s creep hold), the hysteresis triangles at 250 Hz (every 4th
sample), shaped PI, 5 creep elements.  The thread count must be set before numpy is
imported, hence one process per setting (test/conftest.py sets it to 1 for the tests).
Printed: the setting, the machine's load, process CPU time (all threads) and wall time.
"""

from __future__ import annotations

import dataclasses
import os
import time


def main() -> None:
    from piezo_openloop.identify import identify_model
    from piezo_openloop.workflows.experiments import IDENTIFY_OPTIONS, identification_runs

    runs = identification_runs(preset="bimorph", creep_hold_s=120.0)
    runs = [
        (
            part,
            dataclasses.replace(r.select(slice(None, None, 4)), sample_rate_hz=r.sample_rate_hz / 4)
            if part == "hysteresis"
            else r,
        )
        for part, r in runs
    ]
    cpu, wall = time.process_time(), time.monotonic()
    identify_model(runs, options={**IDENTIFY_OPTIONS["bimorph"], "creep_elements": 5})
    cpu, wall = time.process_time() - cpu, time.monotonic() - wall
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    print(
        f"OPENBLAS_NUM_THREADS={threads}  load {os.getloadavg()[0]:.1f}  "
        f"cpu {cpu:.1f} s  wall {wall:.1f} s"
    )


if __name__ == "__main__":
    main()

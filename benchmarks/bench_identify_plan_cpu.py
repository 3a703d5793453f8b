"""CPU of ``identify`` on a five-record plan at 5 kHz (issue 23: <= 60 s), and the class.

Run:  .venv-jazzy/bin/python benchmarks/bench_identify_plan_cpu.py [--actuators 3]

For each of N foreign actuators drawn at 5 kHz
(:class:`~piezo_openloop.workflows.studies.foreign_actuators.ForeignActuator`, development
seed 1000, actuators 100 + i), the lab's calibration plan for its range and rate is
recorded through it (five records: hysteresis, rates, small signal, step train, creep
hold) and identified with the CLI's defaults (``identify_model`` as ``identify --plan``
calls it, the CSV reading aside).  Printed per actuator: its structure, the number of
records, the process CPU time (s) of ``identify_model`` and the class held-out
selection chose.  The CPU depends on the machine's load: it is printed with them.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse

import numpy as np

from piezo_openloop.workflows.studies.foreign_actuators import ForeignActuator
from piezo_openloop.workflows.studies.identification_benchmark import (
    DEV_SEED,
    calibration_records,
    project_params,
)

FS_HZ = 5000.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--actuators", type=int, default=3)
    args = ap.parse_args()
    print(f"load average: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    for i in range(args.actuators):
        act = ForeignActuator.random(np.random.default_rng([DEV_SEED, 100 + i]), (FS_HZ, FS_HZ))
        records = calibration_records(act, 77 + i)
        proj = project_params(records)
        chosen = proj["details"].get("hysteresis", {}).get("joint", {}).get("chosen", "-")
        print(f"actuator {i}: {act.kind}, {len(records)} records, identify_model CPU "
              f"{proj['cpu_s']:.1f} s, chose {chosen}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()

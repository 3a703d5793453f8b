"""Identification on foreign actuators (issue 23): baseline, peer and project side by side.

Run:  .venv-jazzy/bin/python benchmarks/bench_identify.py [--cases 20] [--seed 2027] [--jobs 1]
      .venv-jazzy/bin/python benchmarks/bench_identify.py --from-json RESULT.json

N random foreign actuators (:mod:`piezo_openloop.workflows.studies.foreign_actuators`),
each recorded on the lab's calibration plan and identified three ways (V = y/k, the
peer of :mod:`piezo_openloop.identify.peer`, ``identify_model`` with the CLI's defaults),
scored out of sample on references not in the plan
(:mod:`piezo_openloop.workflows.studies.identification_benchmark`).  Prints the summary
table (median / worst per metric), the peer beside the project per actuator, and the CPU
time (process time) of every ``identify_model`` call.  The CPU figures depend on the
machine's load: it is printed with them.  ``--json`` keeps the result; ``--from-json``
renders a kept one without computing it again.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from piezo_openloop.workflows.studies import identification_benchmark as bench
from piezo_openloop.workflows.studies.identification_scoring import METRICS


def peer_beside_project(result: dict) -> str:
    """Per actuator and metric: peer -> project, and whether the project is better."""
    lines = ["| # | " + " | ".join(METRICS) + " | project better everywhere |",
             "|---|" + "---|" * (len(METRICS) + 1)]  # fmt: skip
    for i, case in enumerate(result["cases"]):
        peer, proj = (case["methods"][m]["metrics"] for m in ("peer", "project"))
        cells = [f"{peer[m]:.3g} -> {proj[m]:.3g}" for m in METRICS]
        lines.append(f"| {i} | " + " | ".join(cells) + f" | {bench.better_everywhere(case)} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--seed", type=int, default=bench.REPORT_SEED)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--project-parts", default=",".join(bench.PROJECT_PARTS))
    ap.add_argument("--json", default="", help="write the result here")
    ap.add_argument("--from-json", default="", help="render this result instead of computing")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}")
    if args.from_json:
        result = json.loads(Path(args.from_json).read_text("utf-8"))
    else:
        tell = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
        parts = [p.strip() for p in args.project_parts.split(",") if p.strip()]
        result = bench.compute(
            args.cases, args.seed, jobs=args.jobs, progress=tell, project_parts=parts
        )
        if args.json:
            Path(args.json).write_text(json.dumps(result, default=bench._jsonable), "utf-8")
    print(bench.render(result))
    print("Peer -> project per actuator (periodic: max error % of ref. stroke; overshoot %;")
    print("residual um; drift um):\n")
    print(peer_beside_project(result))
    cpu = np.array([c["cpu_identify_s"] for c in result["cases"]])
    print(f"\nCPU s per identify_model: {', '.join(f'{x:.1f}' for x in cpu)}")
    print(f"median {np.median(cpu):.1f} s, max {cpu.max():.1f} s, total {cpu.sum():.0f} s; "
          f"the whole benchmark {result['cpu_total_s']:.0f} s of CPU")  # fmt: skip


if __name__ == "__main__":
    main()

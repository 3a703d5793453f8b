"""The project's seven-process graph against its peer (benchmarks/peer.py), back to back.

Run:  .venv/bin/python benchmarks/bench_peer.py [--rounds 3] [--what cpu,lockstep]
      [--blocks 100,1000] [--peer-qos keep_all]

Each round runs, one after the other:

1. ``cpu``: CPU per real-time second of all seven processes at 10 kHz, B = 100, realtime
   pacing: the project's graph (``run`` with its defaults: the default configuration and
   scenario) and the peer in both forms (``chain``: a relay chain; ``all``: its sink
   takes every topic, as the recorder does), each for ``--short`` and ``--long`` s; the
   difference in user + system CPU of the child processes over the difference in
   duration (start-up, imports, discovery and drain cancel out);
2. ``qos``: the peer alone (sink on every topic, B = 100, lockstep) with each QoS of
   ``peer.QOS``: what TRANSIENT_LOCAL and the history cost, as ratios to KEEP_LAST
   VOLATILE (the project's contract);
3. ``lockstep``: samples/s of ``--samples`` samples at 10 kHz through ``run`` with its
   defaults (lockstep pacing, ``samples_per_message`` B, the default window of 10
   messages) and through the peer with the same window: N over the span of the receive
   times of the last signal (the recorder's ``displacement``; the peer sink's ``p5``).

Printed per round with the load average, then the medians of the per-round ratios
project / peer (CPU: lower is better; lockstep: higher is better).  The machine is
shared: absolute figures are noisy, the ratios of runs back to back are what counts.
Both graphs run each process in its own session (with the kernel's autogroup
scheduling, seven processes in one session would share one CPU share under load).

Measured (branch perf, 2026-12-24, 2 cores shared with six other developers), one round
``bench_peer.py --rounds 1`` at load 8.5-9.6, the project with TRANSIENT_LOCAL:

    cpu 10 kHz B=100: project 0.513 core, peer chain 0.465 (1.10x), peer all 0.493 (1.04x)
    lockstep B=100:   project 19 014 samples/s, peer chain 36 909 (0.52x), all 51 623 (0.37x)
    lockstep B=1000:  project 86 810 samples/s, peer chain 405 569 (0.21x), all 280 794 (0.31x)

and at load 23 (round 1 of ``--rounds 2``, the project VOLATILE then): cpu 1.81x / 1.36x,
lockstep B=100 0.52x / 0.49x, B=1000 0.38x / 0.50x (chain / all); ``--what qos
--samples 100000 --rounds 1`` at load 8: the peer (all) KEEP_ALL 1.05, TRANSIENT_LOCAL
0.88 of KEEP_LAST VOLATILE.  Targets (issue 26): cpu <= 1.0x, lockstep >= 1.0x at
B = 100 and >= 0.5x at B = 1000 against the peer whose sink takes every topic: missed.

Again on branch perf (2026-12-24, after the driver's inlined steps and the nodes'
layout check without rosbags), ``bench_peer.py --rounds 1`` at load 19.8-20.2:

    cpu 10 kHz B=100: project 0.680 core, peer chain 0.488 (1.39x), peer all 0.426 (1.59x)
    lockstep B=100:   project 10 348 samples/s, peer chain 26 751 (0.39x), all 28 417 (0.36x)
    lockstep B=1000:  project 46 936 samples/s, peer chain 164 067 (0.29x), all 147 563 (0.32x)

and an earlier round that day at load 18.5-19.5 (with a 0.1 s Fast DDS heartbeat
profile, since dropped): cpu 1.66x / 1.43x, lockstep B=100 0.52x / 0.73x, B=1000
0.26x / 0.33x (chain / all).  Targets: still missed; at load 20 one round's ratios
move by 2x from round to round (B=100 against the peer all: 0.36x and 0.73x).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from common import receive_times  # benchmarks/ is the script's folder
from peer import QOS

from piezo_openloop.graph.launcher import ros_child_env, run_graph
from piezo_openloop.graph.rosenv import reserve_domain_id
from piezo_openloop.graph.runconfig import resolve_run

PEER = Path(__file__).with_name("peer.py")
FS = 10000.0


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def project_run(tmp: Path, pacing: str, b: int, n: int) -> tuple[float, Path]:
    """(CPU s of the node processes, bag) of ``n`` samples at 10 kHz through the default
    graph with ``b`` samples per message."""
    overrides = {
        "*": {"sample_rate_hz": FS, "samples_per_message": b},
        "reference_generator": {"pacing": pacing, "scenario": {"duration_s": n / FS}},
    }
    run = resolve_run("default", None, overrides)
    bag = Path(tempfile.mkdtemp(dir=tmp)) / "bag"
    before = children_cpu()
    run_graph(run, bag)
    return children_cpu() - before, bag


def peer_run(tmp: Path, form: str, pacing: str, b: int, n: int, qos: str) -> tuple[float, dict]:
    """(CPU s of the seven peer processes, the sink's JSON) of ``n`` samples."""
    out = Path(tempfile.mkdtemp(dir=tmp)) / "sink.json"
    common = [
        f"--form={form}",
        f"--pacing={pacing}",
        f"--qos={qos}",
        f"--fs={FS}",
        f"--b={b}",
        f"--n={n}",
        f"--window={10 * b}",
    ]
    roles = [["sink", "0", f"--out={out}"], *(["relay", str(i)] for i in range(1, 6))]
    roles.append(["source", "0"])
    lease = reserve_domain_id()
    env = ros_child_env(lease)
    before = children_cpu()
    procs = []
    try:
        for role in roles:
            with open(out.with_name(f"{role[0]}{role[1]}.log"), "w") as log:
                procs.append(
                    subprocess.Popen(
                        [sys.executable, str(PEER), *role, *common],
                        env=env,
                        stdout=log,
                        stderr=subprocess.STDOUT,
                        start_new_session=True,  # as graph/procs.py starts the nodes
                    )
                )
        deadline = time.monotonic() + 120.0 + (n / FS if pacing == "realtime" else 0.0)
        for p in procs:
            p.wait(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        lease.release()
    cpu = children_cpu() - before
    return cpu, json.loads(out.read_text())


def lockstep_project(tmp: Path, b: int, n: int) -> float:
    _, bag = project_run(tmp, "lockstep", b, n)
    disp = np.array(sorted(receive_times(bag)["displacement"].values()), dtype=np.int64)
    return n / ((disp[-1] - disp[0]) * 1e-9)


def lockstep_peer(tmp: Path, form: str, b: int, n: int, qos: str) -> float:
    _, res = peer_run(tmp, form, "lockstep", b, n, qos)
    lost = n * (len(res["counts"])) - sum(res["counts"].values())
    if lost:
        print(f"    peer {form}: {lost} samples lost")
    return n / ((res["last_ns"] - res["first_ns"]) * 1e-9)


def cpu_per_s(run_cpu, short_s: float, long_s: float) -> float:
    """CPU s per real-time second from a short and a long realtime run."""
    return (run_cpu(long_s) - run_cpu(short_s)) / (long_s - short_s)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--what", default="cpu,lockstep")
    ap.add_argument("--blocks", default="100,1000", help="lockstep: samples per message B")
    ap.add_argument("--samples", type=int, default=300_000, help="lockstep: samples per run")
    ap.add_argument("--short", type=float, default=5.0, help="cpu: short realtime run (s)")
    ap.add_argument("--long", type=float, default=20.0, help="cpu: long realtime run (s)")
    ap.add_argument("--peer-qos", default="keep_all", help="the peer's QoS (peer.py QOS)")
    ap.add_argument("--forms", default="chain,all", help="the peer's forms")
    a = ap.parse_args()
    what = a.what.split(",")
    forms = a.forms.split(",")
    ratios: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for r in range(a.rounds):
            print(f"round {r + 1}, load {os.getloadavg()[0]:.1f} (2 cores)", flush=True)
            if "cpu" in what:
                mine = cpu_per_s(
                    lambda s: project_run(tmp, "realtime", 100, round(s * FS))[0], a.short, a.long
                )
                print(f"  cpu 10 kHz B=100: project {mine:.3f} core", flush=True)
                for form in forms:
                    peer = cpu_per_s(
                        lambda s, f=form: peer_run(
                            tmp, f, "realtime", 100, round(s * FS), a.peer_qos
                        )[0],
                        a.short,
                        a.long,
                    )
                    ratios.setdefault(f"cpu vs peer {form}", []).append(mine / peer)
                    print(
                        f"  cpu peer {form}: {peer:.3f} core, ratio {mine / peer:.2f}", flush=True
                    )
            if "qos" in what:  # the peer alone, its sink on every topic, per QoS
                rates = {q: lockstep_peer(tmp, "all", 100, a.samples, q) for q in QOS}
                for qos, rate in rates.items():
                    ratios.setdefault(f"peer {qos} / keep_last", []).append(
                        rate / rates["keep_last"]
                    )
                    print(f"  qos {qos}: peer all, B=100, {rate:.0f} samples/s", flush=True)
            if "lockstep" in what:
                for b in (int(x) for x in a.blocks.split(",")):
                    mine = lockstep_project(tmp, b, a.samples)
                    print(f"  lockstep B={b}: project {mine:.0f} samples/s", flush=True)
                    for form in forms:
                        try:
                            peer = lockstep_peer(tmp, form, b, a.samples, a.peer_qos)
                        except subprocess.TimeoutExpired:  # VOLATILE: a late match at start
                            print(f"  lockstep B={b} peer {form}: hung (not counted)")
                            continue
                        ratios.setdefault(f"lockstep B={b} vs peer {form}", []).append(mine / peer)
                        print(
                            f"  lockstep B={b} peer {form}: {peer:.0f} samples/s, "
                            f"ratio {mine / peer:.2f}",
                            flush=True,
                        )
    print(f"medians of {a.rounds} rounds (project / peer), load {os.getloadavg()[0]:.1f}:")
    for key, values in ratios.items():
        print(f"  {key:32s} {statistics.median(values):.2f}x")


if __name__ == "__main__":
    main()

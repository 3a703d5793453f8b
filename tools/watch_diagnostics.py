"""Run ``piezo-openloop run ARGS`` in a private ROS_DOMAIN_ID and print the /diagnostics
statuses of one node while it runs (a plain rclpy subscriber; rqt_robot_monitor is not in
the PyPI wheels), then the run's exit status and last stderr line.

    .venv-jazzy/bin/python tools/watch_diagnostics.py [--node reference_generator] -- RUN_ARGS

Each line: seconds since the first status, level (0 OK, 1 WARN, 2 ERROR), the status's
``state`` and ``chain_lag_s`` (or ``behind_real_time_s``), and its message.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time


def main() -> int:
    argv = sys.argv[1:]
    split = argv.index("--") if "--" in argv else len(argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--node", default="reference_generator")
    opts = parser.parse_args(argv[:split])
    run_args = argv[split + 1 :]

    from piezo_openloop.graph.rosenv import apply_to_environ, reserve_domain_id

    lease = reserve_domain_id()
    apply_to_environ(lease)
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    rclpy.init()
    node = rclpy.create_node("watch_diagnostics", namespace="/tools")
    rows: list[tuple[float, int, dict[str, str], str]] = []

    def on_array(msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.split(":")[0] == opts.node:
                values = {kv.key: kv.value for kv in s.values}
                rows.append((time.monotonic(), s.level[0], values, s.message))

    node.create_subscription(DiagnosticArray, "/diagnostics", on_array, 100)
    cmd = [sys.executable, "-m", "piezo_openloop.cli.main", "run", *run_args]
    err_file = tempfile.TemporaryFile()
    proc = subprocess.Popen(cmd, env=dict(os.environ), stdout=subprocess.DEVNULL, stderr=err_file)
    try:
        while proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        err_file.seek(0)
        err = err_file.read()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        lease.release()
    t0 = rows[0][0] if rows else 0.0
    for t, level, values, message in rows:
        lag = values.get("chain_lag_s", values.get("behind_real_time_s", "-"))
        print(
            f"{t - t0:6.1f} s  level {level}  {values.get('state', '-')!r}  lag {lag}  | {message}"
        )
    lines = err.decode(errors="replace").strip().splitlines()
    print(f"run status {proc.returncode}" + (f": {lines[-1]}" if lines else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

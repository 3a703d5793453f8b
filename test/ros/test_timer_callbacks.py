"""Node timers on every distribution: PiezoNode.create_timer wraps the callback (a
StopNode it raises is handed to NodeLoop), and the wrapper must take no argument, because
rclpy from Kilted on passes a TimerInfo to a callback whose signature accepts one (with
a ``*args`` wrapper every timer callback of every node failed there).  Run in a child
process: the nodes use rclpy's global context."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros

CHILD = """
import inspect
import rclpy
from piezo_openloop.nodes.common import NodeLoop, PiezoNode, StopNode

rclpy.init()
node = PiezoNode("recorder")  # a registry name: its schema, no subscriptions
ticks = []

def tick():  # a node callback: no argument
    ticks.append(1)
    if len(ticks) == 3:
        raise StopNode(7)

timer = node.create_timer(0.01, tick)
assert not inspect.signature(timer.callback).parameters, inspect.signature(timer.callback)
loop = NodeLoop([node])
try:
    while True:
        loop.spin_once(0.5)
except StopNode as stop:
    raise SystemExit(stop.status if len(ticks) == 3 else 1)
"""


def test_timer_callbacks_run_and_stop_the_node(ros_env):
    proc = subprocess.run(
        [sys.executable, "-c", CHILD], env=ros_env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 7, proc.stderr[-2000:]

"""lifecycle_manager: brings the managed actuator driver up and down over its lifecycle
services, as a ROS 2 lifecycle manager does; ``piezo-openloop run`` starts it beside the
driver (docs/interfaces.md "Actuator driver: lifecycle").

``python -m piezo_openloop.nodes.lifecycle_manager [--timeout S] [--ros-args ...]``:
waits (at most ``--timeout`` s) for ``<namespace>/actuator_driver/change_state``, asks
``configure`` then ``activate`` and keeps running; on SIGINT/SIGTERM/SIGHUP it asks
``deactivate`` (the driver ramps to its safe state) and ``shutdown``, and exits 0.  A
transition that fails, or no driver within the timeout, is one error line and exit
status 1 (the driver's log says why a transition failed).  The namespace is the
package's (``PIEZO_NAMESPACE``, default ``/piezo``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from piezo_openloop.nodes.common import StopFlag, ros_environment_defaults
from piezo_openloop.nodes.graph_watch import DRIVER

#: how long one request waits for its answer before the state is asked (s)
ANSWER_WAIT_S = 10.0
#: at the stop, how long the driver's services may be missing before it counts as
#: gone (stopped with the rest, as launch's Ctrl-C does) (s)
GONE_WAIT_S = 2.0


class Interrupted(Exception):
    """A stop signal came while waiting."""


class LifecycleClient:
    """The lifecycle services of one managed node, called from a plain rclpy node."""

    def __init__(self, node: Node, executor: SingleThreadedExecutor, target: str, stop) -> None:
        from lifecycle_msgs.srv import ChangeState, GetState

        self.node, self.executor, self.target, self.stop = node, executor, target, stop
        self.change = node.create_client(ChangeState, f"{target}/change_state")
        self.get = node.create_client(GetState, f"{target}/get_state")

    def _answer(self, client, request, wait_s: float, interruptible: bool = True):
        """The answer to one request, or None after ``wait_s``."""
        future = client.call_async(request)
        deadline = time.monotonic() + wait_s
        while not future.done() and time.monotonic() < deadline:
            if interruptible and self.stop.set:
                raise Interrupted
            self.executor.spin_once(timeout_sec=0.05)
        if not future.done():
            client.remove_pending_request(future)
            return None
        return future.result()

    def wait_for_services(self, timeout_s: float, interruptible: bool = True) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if interruptible and self.stop.set:
                raise Interrupted
            if self.change.service_is_ready() and self.get.service_is_ready():
                return True
            self.executor.spin_once(timeout_sec=0.1)
        return False

    def state(self, timeout_s: float, interruptible: bool = True) -> str:
        """The state label ('' without an answer within ``timeout_s``); asked again while
        no answer comes (a request sent before the reply path matched is lost)."""
        from lifecycle_msgs.srv import GetState

        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            answer = self._answer(self.get, GetState.Request(), 2.0, interruptible)
            if answer is not None:
                return answer.current_state.label
        return ""

    def transition(self, label: str, goal: str, timeout_s: float, interruptible: bool = True):
        """Ask for transition ``label`` until the node is in ``goal`` (True), the node
        refused it (False) or ``timeout_s`` passed (False).  Sent again only when no
        answer came and the state shows the request was lost."""
        from lifecycle_msgs.srv import ChangeState

        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            now = self.state(deadline - time.monotonic(), interruptible)
            if now == goal:
                return True
            request = ChangeState.Request()
            request.transition.label = label
            answer = self._answer(self.change, request, ANSWER_WAIT_S, interruptible)
            if answer is not None:
                return bool(answer.success)
        return False


def manage(client: LifecycleClient, stop: StopFlag, timeout_s: float) -> int:
    """Configure and activate, hold until a stop signal, deactivate and shut down."""
    log = client.node.get_logger()
    try:
        if not client.wait_for_services(timeout_s):
            log.error(f"no lifecycle services of {client.target} within {timeout_s:g} s")
            return 1
        for label, goal in (("configure", "inactive"), ("activate", "active")):
            if not client.transition(label, goal, timeout_s):
                log.error(f"{client.target}: {label} failed (the driver's log says why)")
                return 1
        log.info(f"{client.target} is active")
        while not stop.set:
            client.executor.spin_once(timeout_sec=0.1)
    except Interrupted:
        log.info("stopped while bringing the driver up")
    # stopping: the safe state, then finalized (not interruptible: the alarm bounds it)
    gone = not client.wait_for_services(GONE_WAIT_S, interruptible=False)
    state = "" if gone else client.state(ANSWER_WAIT_S, interruptible=False)
    if state == "":
        log.warning(f"{client.target} did not answer: not deactivated")
        return 0
    if state == "active" and not client.transition(
        "deactivate", "inactive", ANSWER_WAIT_S, interruptible=False
    ):
        log.error(f"{client.target}: deactivate failed")
        return 1
    if state != "finalized" and not client.transition(
        "shutdown", "finalized", ANSWER_WAIT_S, interruptible=False
    ):
        log.error(f"{client.target}: shutdown failed")
        return 1
    log.info(f"{client.target} is deactivated and finalized")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    parser = argparse.ArgumentParser(prog="python -m piezo_openloop.nodes.lifecycle_manager")
    parser.add_argument("--timeout", type=float, default=120.0, help="s, to bring it up")
    args = parser.parse_args(argv[: len(argv) - len(ros_args)])
    ros_environment_defaults()
    rclpy.init(
        args=["lifecycle_manager", *ros_args], signal_handler_options=SignalHandlerOptions.NO
    )
    stop = StopFlag()
    namespace = os.environ.get("PIEZO_NAMESPACE", "/piezo")
    node = rclpy.create_node("lifecycle_manager", namespace=namespace)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        target = f"{namespace.rstrip('/')}/{DRIVER}"
        return manage(LifecycleClient(node, executor, target, stop), stop, args.timeout)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())

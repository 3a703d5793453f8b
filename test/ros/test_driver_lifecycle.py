"""The actuator_driver as a managed (lifecycle) node, in its own process over real DDS,
driven over its lifecycle services (``change_state``, ``get_state``) by plain rclpy
clients: nothing reaches ``drive_voltage`` before ``activate``; ``deactivate`` mid-stream
ramps to the safe state at the slew limit and then the output is silent; ``cleanup``,
``configure`` again, ``shutdown`` from active (the ramp again); an invalid limit fails
``configure`` (the reason logged) and the node stays unconfigured.  No assertion waits
for wall time: the deadlines are hang guards only; the barriers are DDS acknowledgements
and service round trips through the driver's one executor thread."""

from __future__ import annotations

import itertools
import re
import sys
import time

import pytest

from piezo_openloop.graph.procs import start_process, stop_process, wait_until
from piezo_openloop.nodes.common import SAMPLE_QOS, set_stamp

pytestmark = pytest.mark.ros

V_MAX, SLEW, FS = 60.0, 2000.0, 500.0  # V, V/s, Hz: 4 V per sample
STEP = SLEW / FS
PERIOD = round(1e9 / FS)
DRIVER = "/piezo/actuator_driver"
HANG_GUARD_S = 120.0


def driver_cmd(*params: str) -> list[str]:
    cmd = [sys.executable, "-m", "piezo_openloop.nodes", "actuator_driver", "--ros-args"]
    # JointState per sample; managed; the watchdog off (a loaded machine must not trip it);
    # the test's probe feeds voltage_command (the foreign-publisher guard accepts it)
    fixed = ("samples_per_message:=1", "autostart:=false", "watchdog_timeout_s:=0.0")
    for p in (*fixed, "upstream_node:=/test/test_probe", *params):
        cmd += ["-p", p]
    return cmd


class Lifecycle:
    """Plain rclpy clients of the driver's lifecycle services."""

    def __init__(self, node, executor) -> None:
        from lifecycle_msgs.srv import ChangeState, GetState

        self.node, self.executor = node, executor
        self.change = node.create_client(ChangeState, f"{DRIVER}/change_state")
        self.get = node.create_client(GetState, f"{DRIVER}/get_state")

    def _call(self, client, request, wait_s: float = 15.0):
        future = client.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=wait_s)
        if not future.done():
            client.remove_pending_request(future)
            return None
        return future.result()

    def state(self) -> str:
        """The driver's state label; asked again while no answer comes (a request sent
        before the reply path matched is lost; get_state is idempotent)."""
        from lifecycle_msgs.srv import GetState

        assert self.get.wait_for_service(timeout_sec=HANG_GUARD_S), "no get_state service"
        for _ in range(8):
            answer = self._call(self.get, GetState.Request())
            if answer is not None:
                return answer.current_state.label
        raise AssertionError("no answer from get_state")

    def transition(self, label: str, goal: str) -> bool:
        """Request transition ``label``; its success.  Without an answer the request is
        sent again only if the state shows it was lost (not reached ``goal``)."""
        from lifecycle_msgs.srv import ChangeState

        assert self.change.wait_for_service(timeout_sec=HANG_GUARD_S), "no change_state"
        before = self.state()
        for _ in range(4):
            request = ChangeState.Request()
            request.transition.label = label
            answer = self._call(self.change, request, wait_s=30.0)
            if answer is not None:
                return answer.success
            now = self.state()
            if now != before:
                return now == goal
        raise AssertionError(f"no answer to {label}")


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def test_lifecycle_gates_the_output_and_ramps_on_deactivate_and_shutdown(
    ros_env, probe_node, tmp_path
):
    import rclpy
    from sensor_msgs.msg import JointState

    log_path = tmp_path / "driver.log"
    proc = start_process(
        driver_cmd(
            f"limits.v_max:={V_MAX}",
            f"limits.slew_rate_v_per_s:={SLEW}",
            f"sample_rate_hz:={FS}",
            "soft_start_s:=0.0",  # from rest at the slew limit only
        ),
        ros_env,
        log_path,
    )
    received: list[tuple[int, float]] = []
    executor = rclpy.executors.SingleThreadedExecutor(context=probe_node.context)
    executor.add_node(probe_node)
    sub = probe_node.create_subscription(
        JointState,
        "/piezo/drive_voltage",
        lambda m: received.append((_stamp(m), m.effort[0])),
        SAMPLE_QOS,
    )
    pubs = []
    msg = JointState(name=["tip"])

    def publish(pub, first: int, values: list[float]) -> list[int]:
        stamps = []
        for k, v in enumerate(values):
            stamps.append(10**9 + (first + k) * PERIOD)
            set_stamp(msg.header.stamp, stamps[-1])
            msg.effort = [v]
            pub.publish(msg)
        return stamps

    def spin_until(predicate) -> None:
        deadline = time.monotonic() + HANG_GUARD_S  # hang guard only
        while not predicate() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert predicate(), log_path.read_text()

    def new_publisher():
        # a fresh publisher per configure: the driver's new subscription must not get
        # an earlier publisher's (transient-local) history
        pub = probe_node.create_publisher(JointState, "/piezo/voltage_command", SAMPLE_QOS)
        pubs.append(pub)
        assert wait_until(lambda: pub.get_subscription_count() > 0, HANG_GUARD_S), (
            log_path.read_text()
        )
        return pub

    try:
        lc = Lifecycle(probe_node, executor)
        assert lc.state() == "unconfigured"
        # unconfigured: no drive_voltage publisher, no voltage_command subscription
        assert probe_node.get_publishers_info_by_topic("/piezo/drive_voltage") == []
        assert probe_node.get_subscriptions_info_by_topic("/piezo/voltage_command") == []
        assert lc.transition("configure", "inactive")
        assert lc.state() == "inactive"
        pub = new_publisher()
        # inactive: commands are taken and dropped
        inactive = publish(pub, 0, [30.0] * 5)
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=HANG_GUARD_S))
        assert lc.transition("activate", "active")
        active = publish(pub, 5, [V_MAX] * 20)
        spin_until(lambda: len(received) >= len(active))
        assert [s for s, _ in received[: len(active)]] == active  # not one inactive stamp
        assert received[len(active) - 1][1] == V_MAX
        # deactivate mid-stream: the ramp V_MAX -> 0 V at the slew limit, published
        assert lc.transition("deactivate", "inactive")
        ramp_n = round(V_MAX / STEP)
        spin_until(lambda: len(received) >= len(active) + ramp_n)
        ramp = received[len(active) :]
        assert [v for _, v in ramp] == [V_MAX - STEP * (k + 1) for k in range(ramp_n)]
        # then silent: commands after deactivate are dropped (barrier: acknowledged,
        # then a service round trip through the driver's executor)
        after = publish(pub, 25 + ramp_n, [50.0] * 7)
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=HANG_GUARD_S))
        assert lc.state() == "inactive"
        assert lc.transition("cleanup", "unconfigured")
        assert lc.state() == "unconfigured"
        assert len(received) == len(active) + ramp_n
        # configure again, activate, and shut down from active: the ramp again
        probe_node.destroy_publisher(pub)
        assert lc.transition("configure", "inactive")
        pub = new_publisher()
        assert lc.transition("activate", "active")
        second = publish(pub, 40 + ramp_n, [20.0] * 5)
        spin_until(lambda: len(received) >= len(active) + ramp_n + len(second))
        assert [s for s, _ in received[-len(second) :]] == second
        assert lc.transition("shutdown", "finalized")
        assert lc.state() == "finalized"
        spin_until(lambda: received[-1][1] == 0.0)
    finally:
        probe_node.destroy_subscription(sub)
        for pub in pubs:
            probe_node.destroy_publisher(pub)
        executor.remove_node(probe_node)
        status = stop_process(proc)
    log = log_path.read_text()
    assert status == 0, log
    values = [v for _, v in received]
    assert all(0.0 <= v <= V_MAX for v in values)
    steps = [abs(b - a) for a, b in zip([0.0, *values], values, strict=False)]
    assert max(steps) <= STEP + 1e-9
    stamps = [s for s, _ in received]
    assert not set(stamps) & set(inactive + after)
    assert all(b > a for a, b in itertools.pairwise(stamps))
    assert "deactivate: ramped to the safe state (0 V) at the slew limit in 15 sample(s)" in log
    assert "shutdown: ramped to the safe state (0 V) at the slew limit in 5 sample(s)" in log
    dropped = re.search(r"(\d+) command\(s\) dropped while not active", log)
    assert dropped is not None and int(dropped.group(1)) == len(inactive) + len(after), log


def test_invalid_limit_fails_configure_and_the_node_stays_unconfigured(
    ros_env, probe_node, tmp_path
):
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    log_path = tmp_path / "driver.log"
    proc = start_process(
        driver_cmd("limits.v_min:=70.0", "limits.v_max:=5000.0"), ros_env, log_path
    )
    executor = rclpy.executors.SingleThreadedExecutor(context=probe_node.context)
    executor.add_node(probe_node)
    params = AsyncParameterClient(probe_node, DRIVER)

    def set_param(name: str, value: float):
        future = params.set_parameters([Parameter(name, value=value)])
        executor.spin_until_future_complete(future, timeout_sec=HANG_GUARD_S)
        return future.result().results[0]

    def failures() -> list[str]:
        return [ln for ln in log_path.read_text().splitlines() if "configure failed" in ln]

    try:
        lc = Lifecycle(probe_node, executor)
        assert lc.state() == "unconfigured"
        # out of its range: configure fails, the node stays unconfigured, without topics
        assert not lc.transition("configure", "inactive")
        assert lc.state() == "unconfigured"
        assert probe_node.get_publishers_info_by_topic("/piezo/drive_voltage") == []
        assert wait_until(lambda: len(failures()) == 1, HANG_GUARD_S)
        assert "limits.v_max" in failures()[0] and "5000" in failures()[0]
        # unconfigured, a limit may still be corrected: now an empty range (the
        # registry's check of the whole) fails configure in turn
        assert params.wait_for_services(timeout_sec=HANG_GUARD_S)
        assert set_param("limits.v_max", V_MAX).successful
        assert not lc.transition("configure", "inactive")
        assert lc.state() == "unconfigured"
        assert wait_until(lambda: len(failures()) == 2, HANG_GUARD_S)
        assert "limits.v_min" in failures()[1] and "below limits.v_max" in failures()[1]
        # corrected, configure succeeds and fixes the limits for the run
        assert set_param("limits.v_min", 0.0).successful
        assert lc.transition("configure", "inactive"), log_path.read_text()
        result = set_param("limits.v_max", 100.0)
        assert not result.successful and "fixed for the run" in result.reason
    finally:
        executor.remove_node(probe_node)
        status = stop_process(proc)
    log = log_path.read_text()
    assert status == 0, log
    assert "configured: limits 0..60 V" in log and "Traceback" not in log


def test_the_generator_does_not_start_before_the_driver_is_active(ros_env, tmp_path):
    """The graph's start-up wait (nodes/graph_watch.py): a driver left unconfigured
    (autostart false, no lifecycle manager) holds the reference back, and the timeout
    names it.  Every node in one process (where `run` does not manage the driver)."""
    from piezo_openloop.errors import GraphError
    from piezo_openloop.graph.launcher import run_graph
    from piezo_openloop.graph.runconfig import resolve_run

    gen = {"pacing": "lockstep", "scenario": {"duration_s": 0.2}, "start_timeout_s": 30.0}
    run = resolve_run("default", "default", {"reference_generator": gen})
    run["actuator_driver"]["autostart"] = False
    with pytest.raises(GraphError) as failed:
        run_graph(run, tmp_path / "bag", single_process=True, storage="sqlite3")
    log = (tmp_path / "bag_logs" / "graph.log").read_text()
    assert "exited with status 1" in str(failed.value), log
    (line,) = [ln for ln in log.splitlines() if "not started" in ln]
    assert "node /piezo/actuator_driver is not active (lifecycle state 'unconfigured')" in line
    assert "publishing from t0" not in log

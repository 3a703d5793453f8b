"""The node processes' Fast DDS profile (nodes/fastdds.xml): taken unless the user set
one, and read by Fast DDS without an error."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

from piezo_openloop.nodes.common import (
    FASTDDS_PROFILE,
    FASTDDS_PROFILE_ENV,
    ros_environment_defaults,
)


def test_the_profile_sets_a_short_heartbeat_and_the_users_own_wins(monkeypatch):
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    writer = ET.parse(FASTDDS_PROFILE).getroot().find("f:profiles/f:data_writer", ns)
    assert writer is not None and writer.get("is_default_profile") == "true"
    period = writer.find("f:times/f:heartbeatPeriod", ns)
    assert (period.find("f:sec", ns).text, period.find("f:nanosec", ns).text) == ("0", "100000000")
    monkeypatch.delenv(FASTDDS_PROFILE_ENV, raising=False)
    ros_environment_defaults()
    assert os.environ[FASTDDS_PROFILE_ENV] == str(FASTDDS_PROFILE)
    monkeypatch.setenv(FASTDDS_PROFILE_ENV, "/lab/own_profile.xml")
    ros_environment_defaults()
    assert os.environ[FASTDDS_PROFILE_ENV] == "/lab/own_profile.xml"


def test_fast_dds_reads_the_profile_without_an_error(ros_env):
    """A node with a reliable publisher, in a process that takes the profile: Fast DDS
    logs an XML error on stderr for a profile it cannot parse."""
    code = (
        "import rclpy\n"
        "from std_msgs.msg import String\n"
        "from piezo_openloop.nodes.common import SAMPLE_QOS, ros_environment_defaults\n"
        "ros_environment_defaults()\n"
        "rclpy.init()\n"
        "node = rclpy.create_node('profile_probe')\n"
        "pub = node.create_publisher(String, 'profile_probe', SAMPLE_QOS)\n"
        "pub.publish(String(data='x'))\n"
        "print('published', flush=True)\n"
        "node.destroy_node()\n"
        "rclpy.shutdown()\n"
    )
    env = {k: v for k, v in ros_env.items() if k != FASTDDS_PROFILE_ENV}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "published"
    assert "XML" not in out.stderr and "rror" not in out.stderr, out.stderr

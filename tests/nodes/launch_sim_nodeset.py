"""launch_testing: sim.launch.py's node set (real time x2, no end) as ``ros2 launch`` starts it.

Run by tests/nodes/test_launch_tools.py as ``launch_test launch_sim_nodeset.py`` (the real
launch_testing; a stock ROS 2 install or tools/bootstrap.sh's .venv/ros2-tools). Checks: odom,
wrench_cmd, /tf and the markers flow; every /tf transform is the odometry's pose of the same
stamp (odom -> base_link); every topic the installed RViz configuration and Foxglove layout
name has a publisher in the running graph; every node exits with 0 when the launch shuts down.
"""

from __future__ import annotations

import json
import time
import unittest
from pathlib import Path
from typing import Any

import launch_testing
import launch_testing.actions
import launch_testing.asserts
import rclpy
import yaml
from ament_index_python.packages import get_package_share_directory
from geometry_msgs.msg import WrenchStamped
from launch.actions import IncludeLaunchDescription
from launch.launch_description import LaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

SHARE = Path(get_package_share_directory("iqv_metrics"))
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def generate_test_description() -> Any:
    sim = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(str(SHARE / "launch" / "sim.launch.py")),
        launch_arguments={"pacing": "realtime", "real_time_factor": "2.0", "duration": "0"}.items(),
    )
    return LaunchDescription([sim, launch_testing.actions.ReadyToTest()])


def viewer_topics() -> set[str]:
    """Every topic the installed RViz configuration and Foxglove layout name."""
    rviz = yaml.safe_load((SHARE / "viewers" / "iqv.rviz").read_text())
    topics = {"/tf"}  # the RViz TF display reads /tf
    for display in rviz["Visualization Manager"]["Displays"]:
        if "Topic" in display:
            topics.add(display["Topic"]["Value"])
    layout = json.loads((SHARE / "viewers" / "iqv_foxglove_layout.json").read_text())
    for panel in layout["configById"].values():
        topics.update(panel.get("topics", {}))
        for path in panel.get("paths", []):
            topics.add(path["value"].split(".", 1)[0])
        if "topicPath" in panel:
            topics.add(panel["topicPath"].split(".", 1)[0])
    return topics


class TestNodeSetRunning(unittest.TestCase):
    node: Any  # the probe's rclpy node (setUpClass)

    @classmethod
    def setUpClass(cls) -> None:
        rclpy.init()
        cls.node = rclpy.create_node("launch_test_probe")

    @classmethod
    def tearDownClass(cls) -> None:
        cls.node.destroy_node()
        rclpy.shutdown()

    def _spin_until(self, cond: Any, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)
            if cond():
                return
        self.fail(f"timed out after {timeout} s waiting for {what}")

    def test_topics_flow_and_tf_is_the_odometry(self) -> None:
        got: dict[str, list[Any]] = {k: [] for k in ("odom", "wrench_cmd", "tf", "vessel", "reference")}
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(Odometry, "/odom", got["odom"].append, reliable)
        self.node.create_subscription(WrenchStamped, "/wrench_cmd", got["wrench_cmd"].append, reliable)
        self.node.create_subscription(TFMessage, "/tf", got["tf"].append, reliable)
        self.node.create_subscription(Marker, "/vessel_marker", got["vessel"].append, LATCHED)
        self.node.create_subscription(Marker, "/reference_marker", got["reference"].append, LATCHED)
        self._spin_until(lambda: all(len(v) >= 20 for k, v in got.items() if k in ("odom", "wrench_cmd", "tf")), 60.0,
                         "20 messages on /odom, /wrench_cmd and /tf")  # fmt: skip
        self._spin_until(lambda: got["vessel"] and got["reference"], 20.0, "the latched markers")
        poses = {(o.header.stamp.sec, o.header.stamp.nanosec): o.pose.pose for o in got["odom"]}
        matched = 0
        for msg in got["tf"]:
            for tf in msg.transforms:
                self.assertEqual((tf.header.frame_id, tf.child_frame_id), ("odom", "base_link"))
                pose = poses.get((tf.header.stamp.sec, tf.header.stamp.nanosec))
                if pose is None:
                    continue  # an odometry message this probe missed (volatile /tf against latched odom)
                matched += 1
                t, q = tf.transform.translation, tf.transform.rotation
                self.assertEqual((t.x, t.y, q.z, q.w), (pose.position.x, pose.position.y, pose.orientation.z,
                                                        pose.orientation.w))  # fmt: skip
        self.assertGreater(matched, 10)
        self.assertEqual(got["vessel"][-1].header.frame_id, "base_link")
        self.assertTrue(got["vessel"][-1].frame_locked)
        self.assertEqual(got["reference"][-1].header.frame_id, "odom")
        self.assertGreater(len(got["reference"][-1].points), 10)
        self.assertEqual(got["wrench_cmd"][-1].header.frame_id, "base_link")

    def test_viewer_topics_are_in_the_running_graph(self) -> None:
        wanted = viewer_topics()
        self.assertIn("/odom", wanted)

        def published() -> bool:  # a publisher each (this probe's own subscriptions put topics in the graph too)
            return all(self.node.count_publishers(topic) > 0 for topic in wanted)

        self._spin_until(published, 30.0, f"a publisher on every viewer topic: {sorted(wanted)}")


@launch_testing.post_shutdown_test()
class TestCleanExit(unittest.TestCase):
    def test_every_node_exits_with_0(self, proc_info: Any) -> None:
        launch_testing.asserts.assertExitCodes(proc_info)

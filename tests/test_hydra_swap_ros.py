"""`dsgnav run --dsg-source hydra|file:PATH` drives a robot from a real Hydra graph."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosutil import peer, spin_until

pytestmark = pytest.mark.ros
BIN = Path(sys.executable).parent


def _a_place(path: Path) -> np.ndarray:
    import spark_dsg

    g = spark_dsg.DynamicSceneGraph.load(str(path))
    places = g.get_layer(spark_dsg.DsgLayers.PLACES)
    best = max(places.nodes, key=lambda n: n.attributes.distance)  # most open place
    return np.asarray(best.attributes.position, float)


@pytest.mark.parametrize("source", ["hydra", "file"])
def test_commands_come_back_from_a_real_dsg(source, hydra_apartment, tmp_path):
    """Stand-in Hydra + odometry at an apartment place: commands and cmd_vel come back."""
    import rclpy
    from dsgnav_msgs.msg import DiscreteCommand
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry

    from dsgnav import topics

    xyz = _a_place(hydra_apartment)
    src = "hydra" if source == "hydra" else f"file:{hydra_apartment}"
    rclpy.init()
    node = rclpy.create_node("test_hydra_swap")
    commands, twists = [], []
    node.create_subscription(
        DiscreteCommand, topics.COMMAND.name, commands.append, topics.qos(topics.COMMAND.qos)
    )
    node.create_subscription(
        Twist, topics.CMD_VEL.name, twists.append, topics.qos(topics.CMD_VEL.qos)
    )
    odom_pub = node.create_publisher(Odometry, topics.ODOM.name, topics.qos(topics.ODOM.qos))
    run = None

    def odom():
        m = Odometry()
        m.header.stamp = node.get_clock().now().to_msg()
        m.header.frame_id, m.child_frame_id = topics.ODOM_FRAME, topics.BASE_FRAME
        m.pose.pose.position.x, m.pose.pose.position.y = float(xyz[0]), float(xyz[1])
        m.pose.pose.orientation.w = 1.0
        odom_pub.publish(m)

    try:
        ctx = peer("hydra", str(hydra_apartment)) if source == "hydra" else _nothing()
        with ctx:
            run = subprocess.Popen(
                [
                    str(BIN / "dsgnav"),
                    "run",
                    "--dsg-source",
                    src,
                    "--policy",
                    "explorer",
                    "--cmd-vel",
                    "--duration",
                    "40",
                    "--logs",
                    str(tmp_path),
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            ok = spin_until(
                node, lambda: len(commands) >= 3 and twists, timeout=60, tick=odom, every=0.3
            )
            run.terminate()  # SIGTERM: quiet stop of every node
            out, err = run.communicate(timeout=60)
        assert ok, f"commands {len(commands)}, twists {len(twists)}; launcher: {err[-1500:]}"
        assert all(c.action in (0, 1, 2) and c.episode_id == 0 for c in commands)
        steps = [c.step for c in commands]
        assert steps == list(range(steps[0], steps[0] + len(steps)))  # one answer per step
        assert any(t.linear.x != 0 or t.angular.z != 0 for t in twists)
    finally:
        if run is not None and run.poll() is None:
            run.kill()
            run.wait()
        node.destroy_node()
        rclpy.shutdown()


class _nothing:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def test_bad_external_source_is_one_line():
    """A missing file source is one clear error line, exit 2."""
    r = subprocess.run(
        [str(BIN / "dsgnav"), "run", "--dsg-source", "file:/nope.json", "--policy", "random"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "/nope.json" in r.stderr and "Traceback" not in r.stderr

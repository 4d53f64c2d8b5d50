"""policy_node loads checkpoints safely and refuses unusable ones with one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from rosutil import spin_until

from dsg_node.observation import ObservationConfig
from policy_node.model import GraphPolicy
from policy_node.policies import save_checkpoint

pytestmark = pytest.mark.ros
BIN = Path(sys.executable).parent


def _policy_node(*params: str) -> subprocess.CompletedProcess:
    args = [str(BIN / "dsgnav-policy"), "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.run(args, capture_output=True, text=True, timeout=120)


def test_corrupt_or_mismatched_checkpoint_is_one_line_exit_2(tmp_path):
    """A corrupt file, or a checkpoint trained on another observation, exits 2 with one line."""
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x80\x04garbage")
    r = _policy_node(f"policy:={bad}")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "not a readable checkpoint" in lines[0]
    ck = tmp_path / "ck.pt"
    save_checkpoint(ck, GraphPolicy(), ObservationConfig())
    r = _policy_node(f"policy:={ck}", "observation.no_memory:=true")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "no_memory: trained False, configured True" in lines[0]


def test_policy_node_answers_an_observation(tmp_path):
    """A GraphObservation from another process comes back as a DiscreteCommand of its step."""
    import numpy as np
    import rclpy
    from dsgnav_msgs.msg import DiscreteCommand, EpisodeInfo, EpisodeStatus, GraphObservation

    from dsg_node.ros_convert import observation_to_msg
    from dsgnav import topics
    from dsgnav_lab.env import EnvConfig, ObjectSearchEnv

    ck = tmp_path / "ck.pt"
    save_checkpoint(ck, GraphPolicy(), ObservationConfig())
    proc = subprocess.Popen(
        [str(BIN / "dsgnav-policy"), "--ros-args", "-p", f"policy:={ck}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    rclpy.init()
    node = rclpy.create_node("test_policy_node")
    try:
        got = []
        node.create_subscription(
            DiscreteCommand, topics.COMMAND.name, got.append, topics.qos(topics.COMMAND.qos)
        )
        info_pub = node.create_publisher(
            EpisodeInfo, topics.EPISODE_INFO.name, topics.qos(topics.EPISODE_INFO.qos)
        )
        status_pub = node.create_publisher(
            EpisodeStatus, topics.EPISODE_STATUS.name, topics.qos(topics.EPISODE_STATUS.qos)
        )
        obs_pub = node.create_publisher(
            GraphObservation,
            topics.GRAPH_OBSERVATION.name,
            topics.qos(topics.GRAPH_OBSERVATION.qos),
        )
        info_pub.publish(EpisodeInfo(episode_id=3, seed=11))
        obs, _ = ObjectSearchEnv(EnvConfig(scenes=("office-1",))).reset(seed=0)
        msg = observation_to_msg(obs, 3, 0, 3)

        def tick():
            status_pub.publish(EpisodeStatus(episode_id=3, step=0))
            obs_pub.publish(msg)

        assert spin_until(node, lambda: bool(got), timeout=60, tick=tick, every=0.5)
        c = got[0]
        assert (c.episode_id, c.step) == (3, 0) and c.action in (0, 1, 2)
        assert len(c.action_probs) == 3 and abs(float(np.sum(c.action_probs)) - 1) < 1e-5
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.terminate()
        proc.wait(20)

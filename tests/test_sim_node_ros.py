"""sim_node over real DDS (a real `dsgnav-sim` process) equals OfficeSim."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_nodes import node_process, run_node
from rosutil import spin_until

pytestmark = pytest.mark.ros

SCENE, SEED = "office-1", 7


@pytest.fixture(scope="module")
def ros():
    import rclpy

    rclpy.init()
    node = rclpy.create_node("test_sim_node")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_reset_command_status_and_odometry_equal_office_sim(ros):
    """Reset via the service, two commands (one stale in between): status, odometry and stamps
    equal an in-process OfficeSim run on the same scene and seed."""
    from dsgnav_msgs.msg import DiscreteCommand, EpisodeStatus
    from dsgnav_msgs.srv import ResetEpisode
    from nav_msgs.msg import Odometry

    from dsg_node.ros_convert import odometry_pose, quaternion_yaw
    from dsgnav import topics
    from dsgnav.actions import Action
    from dsgnav.ros_convert import stamp_ns
    from sim_node.ros_convert import metrics_from_status
    from sim_node.sim import OfficeSim, SimConfig

    q = topics.qos(topics.STEP_QOS)
    statuses, odoms = [], []
    subs = [
        ros.create_subscription(EpisodeStatus, topics.EPISODE_STATUS.name, statuses.append, q),
        ros.create_subscription(Odometry, topics.ODOM.name, odoms.append, q),
    ]
    cmd_pub = ros.create_publisher(DiscreteCommand, topics.COMMAND.name, q)
    client = ros.create_client(ResetEpisode, topics.RESET_EPISODE.name)
    with node_process("sim_node.node", "scene:=office-2", "sensors:=[depth]") as proc:
        assert spin_until(ros, client.service_is_ready, timeout=15), proc.log()
        fut = client.call_async(ResetEpisode.Request(scene_name="office-9", seed=1))
        assert spin_until(ros, fut.done, timeout=10)
        assert not fut.result().success and "office-9" in fut.result().message

        fut = client.call_async(ResetEpisode.Request(scene_name=SCENE, seed=SEED))
        assert spin_until(ros, fut.done, timeout=10), proc.log()
        resp = fut.result()
        assert resp.success, resp.message
        info = resp.info
        ep, t0 = info.episode_id, stamp_ns(info.header.stamp)
        assert ep == 2  # the start-up reset was episode 1

        def mine(step):
            return [s for s in statuses if s.episode_id == ep and s.step == step]

        def sub_q_ready():
            return cmd_pub.get_subscription_count() > 0 and mine(0)

        assert spin_until(ros, sub_q_ready, timeout=10)
        actions = [Action.FORWARD, Action.TURN_LEFT]
        cmd_pub.publish(DiscreteCommand(episode_id=ep, step=0, action=int(actions[0])))
        assert spin_until(ros, lambda: mine(1), timeout=10), proc.log()
        for stale in (0, 5):  # a duplicate and a future step: both ignored
            cmd_pub.publish(DiscreteCommand(episode_id=ep, step=stale, action=2))
        cmd_pub.publish(DiscreteCommand(episode_id=ep - 1, step=1, action=2))
        cmd_pub.publish(DiscreteCommand(episode_id=ep, step=1, action=int(actions[1])))
        assert spin_until(ros, lambda: mine(2), timeout=10), proc.log()
        spin_until(ros, lambda: False, timeout=0.3)  # anything the stale commands caused
    for s in subs:
        ros.destroy_subscription(s)

    sim = OfficeSim(SimConfig())
    start = sim.reset(SCENE, SEED)
    assert info.scene_name == SCENE and info.seed == SEED
    assert (info.start_pose.position.x, info.start_pose.position.y) == (start.x, start.y)
    assert quaternion_yaw(info.start_pose.orientation) == start.yaw
    np.testing.assert_array_equal(
        info.target_positions, start.target_positions.astype(np.float32).ravel()
    )
    dt = round(SimConfig().step_dt_s * 1e9)
    by_stamp = {stamp_ns(o.header.stamp): o for o in odoms}
    assert [s.step for s in statuses if s.episode_id == ep] == [0, 1, 2]
    pose0 = sim.pose
    for step in range(3):
        if step:
            r = sim.step(actions[step - 1])
        st = mine(step)[0]
        assert stamp_ns(st.header.stamp) == t0 + step * dt
        odom = by_stamp[t0 + step * dt]
        assert odometry_pose(odom)[1:] == sim.pose, f"step {step}"
        m = sim.metrics
        assert metrics_from_status(st) == m
        if step:
            assert st.action == actions[step - 1]
            assert st.reward == np.float32(r.reward) and st.collision == r.collision
    moved = math.dist(pose0[:2], odometry_pose(by_stamp[t0 + dt])[1:3])
    assert mine(1)[0].collision or moved == pytest.approx(0.5, abs=1e-9)


def test_bad_parameter_is_one_line_and_exit_code_2():
    """An unknown mode or generator version stops dsgnav-sim with one clear line and exit
    code 2."""
    r = run_node("sim_node.node", "mode:=fast")
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        "dsgnav-sim: error: mode: 'fast' is not one of ['lockstep', 'realtime']"
    ]
    r = run_node("sim_node.node", "generator:=9")
    assert r.returncode == 2, r.stderr
    [line] = r.stderr.strip().splitlines()
    assert "generator version 9 is unknown" in line


def test_realtime_mode_steps_with_latest_command_and_auto_resets(ros):
    """Realtime: steps at `rate` with the latest command on the step clock; at the end the
    next seed starts (auto_reset); EpisodeInfo names the `generator` parameter's version."""
    from dsgnav_msgs.msg import DiscreteCommand, EpisodeInfo, EpisodeStatus

    from dsgnav import topics
    from dsgnav.ros_convert import stamp_ns

    statuses, infos = [], []
    subs = [
        ros.create_subscription(
            EpisodeStatus, topics.EPISODE_STATUS.name, statuses.append, topics.qos(topics.STEP_QOS)
        ),
        ros.create_subscription(
            EpisodeInfo, topics.EPISODE_INFO.name, infos.append, topics.qos(topics.LATCHED_QOS)
        ),
    ]
    pub = ros.create_publisher(DiscreteCommand, topics.COMMAND.name, topics.qos(topics.STEP_QOS))
    with node_process(
        "sim_node.node",
        f"scene:={SCENE}",
        "seed:=3",
        "mode:=realtime",
        "rate:=20.0",
        "max_steps:=4",
        "auto_reset:=true",
        "sensors:=[]",
        "generator:=1",
    ) as proc:
        assert spin_until(ros, lambda: bool(infos), timeout=15), proc.log()
        pub.publish(DiscreteCommand(episode_id=99, step=99, action=1))  # realtime: any command

        def second_episode():
            return any(i.episode_id == 2 for i in infos)

        assert spin_until(
            ros, second_episode, timeout=10, tick=lambda: pub.publish(DiscreteCommand(action=1))
        ), proc.log()
    for s in subs:
        ros.destroy_subscription(s)
    first = [s for s in statuses if s.episode_id == 1 and s.step > 0]
    assert [s.step for s in first] == [1, 2, 3, 4] and first[-1].done
    assert all(s.action == 1 for s in first)
    t0 = stamp_ns(infos[0].header.stamp)
    assert [stamp_ns(s.header.stamp) - t0 for s in first] == [k * 500_000_000 for k in (1, 2, 3, 4)]
    assert {i.generator_version for i in infos} == {1}  # the parameter, not the default
    second = next(i for i in infos if i.episode_id == 2)
    assert second.seed == 4 and stamp_ns(second.header.stamp) > stamp_ns(first[-1].header.stamp)

"""dsg_node over real DDS, fed by a real sim_node (reveal) or by Hydra's
topic / a spark_dsg file, gives exactly the in-process ObservationBuilder's observations."""

from __future__ import annotations

import time

import numpy as np
import pytest
from ros_nodes import node_process, run_node
from rosutil import peer, spin_until

pytestmark = pytest.mark.ros

SCENE, MAX_STEPS = "office-1", 10
EPISODES = ((11, MAX_STEPS), (12, 4))  # (seed, steps driven): the first runs to its end


@pytest.fixture(scope="module")
def ros():
    import rclpy

    rclpy.init()
    node = rclpy.create_node("test_dsg_node")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def _observation(cdr: bytes):
    """The GraphObservation message of what dsg_node publishes (its CDR bytes)."""
    from dsgnav_msgs.msg import GraphObservation
    from rclpy.serialization import deserialize_message

    return deserialize_message(cdr, GraphObservation)


def _check_equal(got, want, where: str) -> None:
    """Two core GraphObservations equal exactly, array by array."""
    for name in ("features", "edge_index", "edge_weight", "node_layer", "node_ids"):
        a, b = getattr(got, name), getattr(want, name)
        assert a.shape == b.shape, f"{where} {name}: {a.shape} != {b.shape}"
        assert np.array_equal(a, b), f"{where} {name} differs"
    assert (got.num_action_nodes, got.step, got.pruned) == (
        want.num_action_nodes,
        want.step,
        want.pruned,
    ), where


def _actions(n: int) -> list[int]:
    """A scripted stand-in policy: mostly forward, some turns (seeded)."""
    return np.random.default_rng(5).choice(3, size=n, p=[0.6, 0.2, 0.2]).tolist()


def test_lockstep_observations_equal_in_process(ros):
    """sim_node + dsg_node processes driven lockstep from the test over two episodes (the
    first to its end): every GraphObservation equals ObservationBuilder on the in-process
    OfficeSim poses (exactly); the loop's steps per second are printed."""
    from dsgnav_msgs.msg import DiscreteCommand, GraphObservation
    from dsgnav_msgs.srv import ResetEpisode
    from hydra_msgs.msg import DsgUpdate
    from visualization_msgs.msg import MarkerArray

    from dsg_node.dsg import SceneGraph
    from dsg_node.free_space import EsdfFreeSpace
    from dsg_node.observation import ObservationBuilder
    from dsg_node.ros_convert import observation_from_msg, scene_graph_from_msg
    from dsgnav import topics
    from dsgnav.ros_convert import stamp_ns
    from sim_node.sim import OfficeSim, SimConfig

    q = topics.qos(topics.STEP_QOS)
    got: dict[tuple[int, int], object] = {}
    plan: dict[int, list[int]] = {}  # episode id -> actions of the stand-in policy

    def policy(msg) -> None:
        key = (msg.episode_id, msg.step)
        if key in got:
            return
        got[key] = msg
        actions = plan.get(msg.episode_id)
        if actions is not None and msg.step < len(actions):
            cmd_pub.publish(
                DiscreteCommand(episode_id=msg.episode_id, step=msg.step, action=actions[msg.step])
            )

    sub = ros.create_subscription(GraphObservation, topics.GRAPH_OBSERVATION.name, policy, q)
    accumulated: list = []
    markers: list = []
    dsg_subs = [
        ros.create_subscription(
            DsgUpdate,
            topics.ACCUMULATED_DSG.name,
            accumulated.append,
            topics.qos(topics.LATCHED_QOS),
        ),
        ros.create_subscription(
            MarkerArray, topics.DSG_MARKERS.name, markers.append, topics.qos(topics.LATCHED_QOS)
        ),
    ]
    cmd_pub = ros.create_publisher(DiscreteCommand, topics.COMMAND.name, q)
    client = ros.create_client(ResetEpisode, topics.RESET_EPISODE.name)
    episodes = []
    with (
        node_process(
            "sim_node.node", "scene:=office-2", "sensors:=[]", f"max_steps:={MAX_STEPS}"
        ) as sim_p,
        node_process("dsg_node.node", "publish_period_s:=0.1") as dsg_p,
    ):
        assert spin_until(ros, client.service_is_ready, timeout=15), sim_p.log()
        assert spin_until(ros, lambda: ros.count_subscribers(topics.ODOM.name) > 0, timeout=15)
        for seed, steps in EPISODES:
            for _ in range(3):  # a reset before dsg_node's readers matched is lost: redo it
                fut = client.call_async(ResetEpisode.Request(scene_name=SCENE, seed=seed))
                assert spin_until(ros, fut.done, timeout=10) and fut.result().success
                ep = fut.result().info.episode_id
                plan[ep] = _actions(steps)
                if spin_until(ros, lambda ep=ep: (ep, 0) in got, timeout=15):
                    break
            else:
                raise AssertionError(f"no observation of step 0:\n{dsg_p.log()}")
            policy(got.pop((ep, 0)))  # step 0 may have come before the plan did
            t0 = time.perf_counter()
            assert spin_until(ros, lambda ep=ep, n=steps: (ep, n) in got, timeout=15), (
                sorted(got),
                dsg_p.log(),
            )
            episodes.append((ep, seed, steps, steps / (time.perf_counter() - t0)))
        last = stamp_ns(got[(ep, steps)].header.stamp)
        assert spin_until(
            ros, lambda: any(stamp_ns(m.header.stamp) == last for m in accumulated), timeout=5
        )
    ros.destroy_subscription(sub)
    for m in dsg_subs:
        ros.destroy_subscription(m)
    assert markers and {m.ns for m in markers[-1].markers} >= {"places", "action_layer"}
    print(
        f"\nlockstep sim_node + dsg_node driven from the test: "
        f"{episodes[0][3]:.1f} steps/s ({episodes[0][2]} steps)"
    )

    sim = OfficeSim(SimConfig(max_steps=MAX_STEPS))
    for ep, seed, steps, _ in episodes:
        sim.reset(SCENE, seed)
        scene = sim.scene
        builder = ObservationBuilder()
        builder.reset(
            SceneGraph.from_binary(scene.gt_dsg_binary()),
            EsdfFreeSpace(scene.esdf, scene.resolution, scene.origin),
            seed,
        )
        for step in range(steps + 1):
            if step:
                sim.step(plan[ep][step - 1])
            want = builder.observe(*sim.pose)
            msg = got[(ep, step)]
            assert msg.header.frame_id == topics.BASE_FRAME
            obs = observation_from_msg(msg)
            obs.check()
            _check_equal(obs, want, f"episode {ep} step {step}")
        assert not any(e == ep and s > steps for e, s in got), "observations after the end"
        assert sim.done == (steps == MAX_STEPS)
    # the throttled accumulated DSG of the last step: the nodes the builder has observed
    final = next(m for m in accumulated if stamp_ns(m.header.stamp) == last)
    seen = builder.source.graph.ids[builder.source.observed]
    np.testing.assert_array_equal(np.sort(scene_graph_from_msg(final).ids), np.sort(seen))


def _apartment_pose(path):
    """A place of the apartment graph with room to spare, and the graph."""
    from dsg_node.dsg import SceneGraph
    from dsgnav.layers import PLACES

    g = SceneGraph.load(path)
    rows = np.flatnonzero(g.layer == PLACES)
    p = rows[np.argmax(g.clearance[rows])]
    return g, (float(g.position[p, 0]), float(g.position[p, 1]), 0.3)


def _observe_apartment(ros, graph, pose, seed: int):
    """Publish stand-in odometry at `pose` until dsg_node answers; check the observation
    against the in-process builder on the same graph with place-ball free space."""
    from dsgnav_msgs.msg import GraphObservation
    from nav_msgs.msg import Odometry

    from dsg_node.free_space import PlaceBallFreeSpace
    from dsg_node.observation import ObservationBuilder
    from dsg_node.ros_convert import observation_from_msg
    from dsg_node.sources import ObservedSource
    from dsgnav import topics
    from dsgnav.layers import PLACES
    from sim_node.ros_convert import odometry_msg
    from sim_node.sim import Odometry as SimOdometry

    q = topics.qos(topics.STEP_QOS)
    got: list = []
    sub = ros.create_subscription(GraphObservation, topics.GRAPH_OBSERVATION.name, got.append, q)
    pub = ros.create_publisher(Odometry, topics.ODOM.name, q)
    odom = odometry_msg(SimOdometry(*pose, 0.0, 0.0, 0.0), 10**9)
    assert spin_until(ros, lambda: bool(got), timeout=15, tick=lambda: pub.publish(odom))
    ros.destroy_subscription(sub)
    ros.destroy_publisher(pub)
    msg = got[0]
    assert msg.episode_id == 0 and msg.step == 0
    obs = observation_from_msg(msg)
    obs.check()
    a = obs.num_action_nodes
    assert a == 8 and obs.num_nodes > a
    src, dst = obs.edge_index
    assert np.any((src < a) & (dst >= a)), "no action-layer edges"
    rows = graph.layer == PLACES
    builder = ObservationBuilder()
    builder.reset(
        ObservedSource(graph), PlaceBallFreeSpace(graph.position[rows], graph.clearance[rows]), seed
    )
    _check_equal(obs, builder.observe(*pose), "apartment")


def test_hydra_topic_source(ros, hydra_apartment):
    """The real Hydra apartment graph from a stand-in Hydra process + stand-in odometry at
    one of its places: a valid GraphObservation with action-layer edges (place balls)."""
    graph, pose = _apartment_pose(hydra_apartment)
    with (
        peer("hydra", str(hydra_apartment)),
        node_process("dsg_node.node", "source:=hydra") as dsg_p,
    ):
        try:
            _observe_apartment(ros, graph, pose, seed=0)
        except AssertionError as e:
            raise AssertionError(f"{e}\n{dsg_p.log()}") from e


def test_file_source(ros, hydra_apartment):
    """The same apartment graph through `source:=file:PATH` (seed parameter given)."""
    graph, pose = _apartment_pose(hydra_apartment)
    with node_process(
        "dsg_node.node", f"source:=file:{hydra_apartment}", "seed:=4", "free_space:=place_balls"
    ) as dsg_p:
        try:
            _observe_apartment(ros, graph, pose, seed=4)
        except AssertionError as e:
            raise AssertionError(f"{e}\n{dsg_p.log()}") from e


def test_bad_source_is_one_line_and_exit_code_2(tmp_path):
    """A missing graph file stops dsgnav-dsg with one clear line and exit code 2."""
    r = run_node("dsg_node.node", f"source:=file:{tmp_path / 'none.json'}")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dsgnav-dsg: error: source: "), lines
    assert "none.json: no such scene graph file" in lines[0], lines


@pytest.mark.parametrize("done_first", [False, True])
def test_reveal_protocol_under_any_arrival_order(ros, done_first):
    """DsgNode fed in adversarial orders (odometry before its EpisodeInfo and ground truth; a
    reset's step 0 before the old episode's end is known, or after): each (episode, step)
    is observed exactly as in-process; with the end known no stray observation is made."""
    from types import SimpleNamespace

    from dsg_node.dsg import SceneGraph
    from dsg_node.free_space import EsdfFreeSpace
    from dsg_node.node import DsgNode
    from dsg_node.observation import ObservationBuilder
    from dsg_node.ros_convert import observation_from_msg
    from dsgnav.ros_convert import dsg_update_msg, esdf_slice_msg
    from sim_node import ros_convert as conv
    from sim_node.scene import PROFILE_Z
    from sim_node.sim import OfficeSim, SimConfig

    dt = round(SimConfig().step_dt_s * 1e9)
    sim = OfficeSim()
    node = DsgNode()
    sent: list = []
    node.obs_pub = SimpleNamespace(publish=lambda cdr: sent.append(_observation(cdr)))
    plan = {1: (21, [0, 1, 0]), 2: (22, [2, 0])}
    want, t = {}, 0
    try:
        for ep, (seed, actions) in plan.items():
            start = sim.reset(SCENE, seed)
            s = sim.scene
            gt = dsg_update_msg(s.gt_dsg_binary(), t)
            esdf = esdf_slice_msg(s.esdf, s.resolution, s.origin, PROFILE_Z, t)
            info = conv.episode_info_msg(start, ep, sim.config, s.floor_area_m2, t)
            b = ObservationBuilder()
            b.reset(
                SceneGraph.from_binary(s.gt_dsg_binary()),
                EsdfFreeSpace(s.esdf, s.resolution, s.origin),
                seed,
            )
            odom0 = conv.odometry_msg(sim.odometry(), t)
            want[(ep, 0)] = b.observe(*sim.pose)
            node.on_odometry(odom0)  # before everything it needs
            node.on_ground_truth(gt)
            if ep == 1:
                node.on_esdf_slice(esdf)
            node.on_episode_info(info)
            for step, a in enumerate(actions, 1):
                r = sim.step(a)
                t += dt
                want[(ep, step)] = b.observe(*sim.pose)
                node.on_odometry(conv.odometry_msg(sim.odometry(), t))
                if done_first and step == len(actions):
                    node.on_episode_status(
                        conv.episode_status_msg(
                            ep, a, r.reward, 0.0, r.collision, True, r.metrics, t
                        )
                    )
            t += dt
    finally:
        node.destroy_node()
    got = {(m.episode_id, m.step): m for m in reversed(sent)}  # the first of each key
    for key, w in want.items():
        _check_equal(observation_from_msg(got[key]), w, f"{key}")
    stray = set(got) - set(want)
    assert stray == (set() if done_first else {(1, 4)})


def test_map_from_odom_offset_and_observation_parameters(ros, hydra_apartment):
    """Odometry in `odom` is moved to `map` by the fixed offset before it is observed, and
    `observation.*` parameters reach the builder (file source, in-process node)."""
    from types import SimpleNamespace

    from rclpy.parameter import Parameter

    from dsg_node.free_space import PlaceBallFreeSpace
    from dsg_node.node import DsgNode
    from dsg_node.observation import ObservationBuilder, ObservationConfig
    from dsg_node.ros_convert import observation_from_msg
    from dsg_node.sources import ObservedSource
    from dsgnav.layers import PLACES
    from sim_node.ros_convert import odometry_msg
    from sim_node.sim import Odometry as SimOdometry

    graph, (x, y, yaw) = _apartment_pose(hydra_apartment)
    ox, oy, oyaw = 1.5, -2.0, 0.7  # pose of odom in map
    c, s = np.cos(-oyaw), np.sin(-oyaw)  # the odometry reading that lands on (x, y, yaw)
    ux, uy = c * (x - ox) - s * (y - oy), s * (x - ox) + c * (y - oy)
    node = DsgNode(
        parameter_overrides=[
            Parameter("source", value=f"file:{hydra_apartment}"),
            Parameter("map_from_odom.x", value=ox),
            Parameter("map_from_odom.y", value=oy),
            Parameter("map_from_odom.yaw", value=oyaw),
            Parameter("observation.num_action_nodes", value=6),
            Parameter("observation.prune", value=False),
        ]
    )
    sent: list = []
    node.obs_pub = SimpleNamespace(publish=lambda cdr: sent.append(_observation(cdr)))
    try:
        node.on_odometry(odometry_msg(SimOdometry(ux, uy, yaw - oyaw, 0.0, 0.0, 0.0), 0))
    finally:
        node.destroy_node()
    obs = observation_from_msg(sent[0])
    assert obs.num_action_nodes == 6 and not obs.pruned
    rows = graph.layer == PLACES
    b = ObservationBuilder(ObservationConfig(num_action_nodes=6, prune=False))
    b.reset(
        ObservedSource(graph), PlaceBallFreeSpace(graph.position[rows], graph.clearance[rows]), 0
    )
    w = b.observe(x, y, yaw)
    np.testing.assert_allclose(obs.features, w.features, atol=1e-5)
    np.testing.assert_array_equal(obs.node_ids, w.node_ids)

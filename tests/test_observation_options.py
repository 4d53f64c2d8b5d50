"""The observation options of issue 27 (reveal_neighbours, frontier_feature, room_memory,
room_links), deeper GCNs, and that the defaults keep the paper's 10-column observation.

The hand-built graph (places 1 m apart on a line, x-y in metres, z = 0):

    p0 - p1 - p2 - p3 - p4 - p5       p6 at (-0.3, 2.6), no place edges
    \\  R0   /    \\ R1 /   R2          R3 = {p6}; o1 on p1, o3 on p3
                                      p7 at (3.5, -2) in R1, no place edges, never seen

so R0-R1 (p2-p3) and R1-R2 (p4-p5) are the doors; R0-R2 and R3-anything are not.
Reveal with a 2.5 m range and a 90 degree field of view over an empty room:

    A: (-0.3, 0.01), heading +x: sees p0 (0.3 m), p1 (1.3 m), p2 (2.3 m)
    B: ( 2.7, 0.01), heading +x: sees p3, p4, p5 (p2 is behind)
    C: (-0.3, 0.5),  heading +y: sees p6 (2.1 m); nearest place p0
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from dsg_node.dsg import SceneGraph
from dsg_node.free_space import EsdfFreeSpace
from dsg_node.observation import (
    F_CATEGORY,
    F_ESDF,
    F_TRAVERSED,
    NULL_VALUE,
    NUM_FEATURES,
    ObservationBuilder,
    ObservationConfig,
    num_features,
)
from dsg_node.prune import gcn_coefficients
from dsg_node.sources import RevealSource
from dsgnav.config import ConfigError, from_ros_parameters, ros_parameters
from dsgnav.labels import OBJECT_CLASS_IDS, ROOM_CLASS_IDS
from dsgnav.layers import OBJECTS, PLACES, ROOMS
from dsgnav_lab.env import EnvConfig, ObjectSearchEnv
from dsgnav_lab.synthetic import prune_k_hop, synthetic_observations
from policy_node.inference import GcnInference
from policy_node.model import GraphPolicy, ModelConfig
from sim_node.sim import SimConfig

PLACE_XY = [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0), (-0.3, 2.6)]
ROOM_OF = [0, 0, 0, 1, 1, 2, 3]
ROOM_XY = [(1, 0), (3.5, 0), (5, 0), (-0.3, 2.6)]
POSE_A, POSE_B, POSE_C = (-0.3, 0.01, 0.0), (2.7, 0.01, 0.0), (-0.3, 0.5, math.pi / 2)
REVEAL = {"max_range": 2.5, "traversal_distance": 0.5}
ALL_ON = {"reveal_neighbours": True, "frontier_feature": True, "room_memory": True}


def hand_graph() -> tuple[SceneGraph, EsdfFreeSpace]:
    """The graph of the module docstring over an empty 10 m x 8 m room."""
    rows: list[tuple[int, tuple[float, float]]] = []  # (layer, xy)
    rows += [(PLACES, xy) for xy in PLACE_XY]  # rows 0..6: p0..p6
    rows += [(ROOMS, xy) for xy in ROOM_XY]  # rows 7..10: R0..R3
    rows += [(OBJECTS, (1, 0.5)), (OBJECTS, (3, 0.5))]  # rows 11, 12: o1, o3
    rows += [(PLACES, (3.5, -2.0))]  # row 13: p7
    edges = [(i, i + 1) for i in range(5)]  # the place line
    edges += [(p, 7 + r) for p, r in enumerate(ROOM_OF)]
    edges += [(1, 11), (3, 12), (8, 13)]
    n = len(rows)
    layer = np.array([lay for lay, _ in rows], np.uint8)
    semantic = np.full(n, -1, np.int16)
    semantic[layer == ROOMS] = ROOM_CLASS_IDS[0]
    semantic[layer == OBJECTS] = OBJECT_CLASS_IDS[0]
    bbox = np.full((n, 3), np.nan, np.float32)
    bbox[layer == OBJECTS] = 0.5
    clearance = np.where(layer == PLACES, 0.8, np.nan).astype(np.float32)
    g = SceneGraph(
        ids=np.arange(100, 100 + n, dtype=np.uint64),
        layer=layer,
        position=np.array([(x, y, 0.0) for _, (x, y) in rows], np.float64),
        bbox=bbox,
        semantic=semantic,
        clearance=clearance,
        edges=np.array(edges, np.int64),
    )
    occ = np.zeros((160, 200), np.int8)  # 0.05 m cells from (-3, -3): x -3..7, y -3..5
    occ[:3, :] = occ[-3:, :] = occ[:, :3] = occ[:, -3:] = 100
    return g, EsdfFreeSpace.from_occupancy(occ, 0.05, (-3.0, -3.0))


def builder_at(poses, **fields) -> tuple[SceneGraph, ObservationBuilder, list]:
    g, fs = hand_graph()
    b = ObservationBuilder(ObservationConfig(**{**REVEAL, **fields}))
    b.reset(g, fs, seed=0)
    return g, b, [b.observe(*p) for p in poses]


def column(obs, g: SceneGraph, row: int, col: int) -> float:
    """Feature `col` of graph row `row` in `obs` (which must hold it)."""
    at = np.flatnonzero(obs.node_ids == g.ids[row])
    assert at.size == 1, f"row {row} not in the observation"
    return float(obs.features[at[0], col])


def present(obs, g: SceneGraph) -> set[int]:
    """Graph rows of the observation's DSG nodes."""
    return {g.index[int(i)] for i in obs.node_ids[obs.num_action_nodes :]}


# ---- defaults: the paper's observation --------------------------------------------------


def test_defaults_are_the_papers_ten_columns() -> None:
    cfg = ObservationConfig()
    assert num_features(cfg) == NUM_FEATURES == 10
    assert not (cfg.reveal_neighbours or cfg.frontier_feature or cfg.room_memory)
    assert not cfg.room_links
    g, b, (obs,) = builder_at([POSE_A], traversal_distance=2.0, prune=False)
    obs.check(10)
    assert obs.features.shape[1] == 10
    assert present(obs, g) == {0, 1, 2, 7, 11}  # p0 p1 p2, their room R0 and object o1
    # p0 from the robot at (-0.3, 0.01) heading +x: 0.3 m ahead, 0.01 m right
    np.testing.assert_allclose(
        obs.features[obs.node_ids == g.ids[0]][0],
        [0.3, -0.01, 0, -1, -1, -1, PLACES, -1, 1, 0.8],
        atol=1e-6,
    )
    assert column(obs, g, 1, F_TRAVERSED) == 1.0  # 1.3 m <= d_t = 2 m
    assert column(obs, g, 2, F_TRAVERSED) == 0.0  # 2.3 m > d_t
    assert column(obs, g, 7, F_ESDF) == NULL_VALUE and column(obs, g, 7, F_CATEGORY) == ROOMS


def test_extra_columns_only_append() -> None:
    """frontier and room memory add columns after the 10, which stay as they were, on the
    same nodes and edges; action nodes have NULL in the new columns."""
    poses = [POSE_A, POSE_B, POSE_C]
    _, _, plain = builder_at(poses)
    _, _, extra = builder_at(poses, frontier_feature=True, room_memory=True)
    for a, b in zip(plain, extra, strict=True):
        b.check(13)
        assert b.features.shape[1] == 13
        np.testing.assert_array_equal(b.features[:, :10], a.features)
        np.testing.assert_array_equal(b.edge_index, a.edge_index)
        np.testing.assert_array_equal(b.edge_weight, a.edge_weight)
        assert (b.features[: b.num_action_nodes, 10:] == NULL_VALUE).all()
    with pytest.raises(ValueError, match="float32"):
        extra[0].check(10)
    plain[0].check()  # any width a config can give
    with pytest.raises(ValueError, match="10..13"):
        dataclasses.replace(plain[0], features=plain[0].features[:, :9]).check()


# ---- reveal_neighbours and the frontier ----------------------------------------------------


def test_reveal_neighbours_reveals_exactly_the_neighbour_places() -> None:
    g, fs = hand_graph()
    plain = RevealSource(g, fs, max_range=2.5)
    nbrs = RevealSource(g, fs, max_range=2.5, reveal_neighbours=True)
    want = {0, 1, 2, 7, 11}  # p0 p1 p2 seen, R0, o1
    assert set(np.flatnonzero(plain.update(*POSE_A))) == want
    # p3 (p2's neighbour) as a node only: not its object o3, not its room R1, not seen
    assert set(np.flatnonzero(nbrs.update(*POSE_A))) == want | {3}
    assert set(np.flatnonzero(nbrs.seen_places())) == {0, 1, 2}
    # from B: p3 p4 p5 seen, p2 behind is their neighbour (already observed), R1, R2, o3
    assert set(np.flatnonzero(nbrs.update(*POSE_B))) == want | {3, 4, 5, 8, 9, 12}
    assert set(np.flatnonzero(nbrs.seen_places())) == {0, 1, 2, 3, 4, 5}
    # without memory: this step's visible places and their neighbours only
    now = RevealSource(g, fs, max_range=2.5, memory=False, reveal_neighbours=True)
    now.update(*POSE_A)
    assert set(np.flatnonzero(now.update(*POSE_B))) == {2, 3, 4, 5, 8, 9, 12}
    assert set(np.flatnonzero(now.seen_places())) == {3, 4, 5}


def test_frontier_marks_places_with_an_unseen_neighbour() -> None:
    g, _, (a,) = builder_at([POSE_A], frontier_feature=True, prune=False)
    f = 10
    assert column(a, g, 0, f) == 0.0  # p0: only p1, seen
    assert column(a, g, 1, f) == 0.0  # p1: p0 and p2, seen
    assert column(a, g, 2, f) == 1.0  # p2: p3 unseen
    assert column(a, g, 7, f) == NULL_VALUE and column(a, g, 11, f) == NULL_VALUE
    # p3 revealed as a neighbour is no seen place: p2 stays a frontier, p3 is one (p4)
    g, _, (a,) = builder_at([POSE_A], reveal_neighbours=True, frontier_feature=True, prune=False)
    assert column(a, g, 2, f) == 1.0 and column(a, g, 3, f) == 1.0
    assert column(a, g, 1, f) == 0.0
    # once p3..p5 are seen too, no place of the line is a frontier (p6 has no neighbours)
    g, _, obs = builder_at([POSE_A, POSE_B, POSE_C], frontier_feature=True, prune=False)
    assert all(column(obs[-1], g, p, f) == 0.0 for p in range(7))


# ---- room memory ----------------------------------------------------------------------------


def test_entered_rooms_and_visited_fraction() -> None:
    g, _, (a, b, c) = builder_at([POSE_A, POSE_B, POSE_C], room_memory=True, prune=False)
    entered, frac = 10, 11
    # A: in R0 (nearest place p0); p0 traversed (0.3 m < d_t 0.5), p1 p2 observed: 1/3
    assert column(a, g, 7, entered) == 1.0
    assert column(a, g, 7, frac) == pytest.approx(1 / 3)
    # B: in R1 (nearest p3), R0 remembered; R1 has p3 traversed of p3 p4 (p7 unseen); R2
    # none of p5
    assert column(b, g, 7, entered) == 1.0 and column(b, g, 8, entered) == 1.0
    assert column(b, g, 8, frac) == pytest.approx(1 / 2) and 13 not in present(b, g)
    assert column(b, g, 9, entered) == 0.0 and column(b, g, 9, frac) == 0.0
    # C: R3 seen (p6) but not entered (nearest place p0, R0); R0 has p0 only traversed
    assert column(c, g, 10, entered) == 0.0 and column(c, g, 10, frac) == 0.0
    assert column(c, g, 7, frac) == pytest.approx(1 / 3)
    for p in range(7):
        assert column(c, g, p, entered) == NULL_VALUE and column(c, g, p, frac) == NULL_VALUE
    # the columns' order: frontier first, then entered, visited fraction
    g, _, (a,) = builder_at([POSE_A], frontier_feature=True, room_memory=True, prune=False)
    assert column(a, g, 2, 10) == 1.0 and column(a, g, 7, 11) == 1.0
    assert column(a, g, 7, 12) == pytest.approx(1 / 3)


def test_no_memory_keeps_only_the_current_room() -> None:
    g, _, (_, b) = builder_at([POSE_A, POSE_B], room_memory=True, no_memory=True, prune=False)
    assert 7 not in present(b, g)  # R0 is out of view without memory
    assert column(b, g, 8, 10) == 1.0
    assert column(b, g, 8, 11) == 0.0  # no traversal flags without memory


# ---- room links -----------------------------------------------------------------------------


def room_room_edges(obs, g: SceneGraph) -> set[tuple[int, int]]:
    rows = np.array([g.index.get(int(i), -1) for i in obs.node_ids])
    rows[: obs.num_action_nodes] = -1
    s, t = rows[obs.edge_index]
    room = (s >= 0) & (t >= 0) & (s != t)
    room &= (g.layer[s] == ROOMS) & (g.layer[t] == ROOMS)
    return {(int(min(i, j)), int(max(i, j))) for i, j in zip(s[room], t[room], strict=True)}


def test_room_links_join_rooms_through_their_doors() -> None:
    poses = [POSE_A, POSE_B, POSE_C]
    g, _, obs = builder_at(poses, room_links=True, prune=False)
    assert {7, 8, 9, 10} <= present(obs[-1], g)  # every room observed
    assert room_room_edges(obs[-1], g) == {(7, 8), (8, 9)}  # R0-R1, R1-R2; none to R3
    assert room_room_edges(obs[0], g) == set()  # R1 not observed yet
    o = obs[-1]
    np.testing.assert_allclose(o.edge_weight, gcn_coefficients(o.edge_index, o.num_nodes))
    _, _, plain = builder_at(poses, prune=False)
    assert room_room_edges(plain[-1], g) == set()
    assert plain[-1].edge_index.shape[1] == o.edge_index.shape[1] - 4  # 2 links, both ways


def test_room_links_take_part_in_pruning() -> None:
    """Pruned with links = the independent K-hop pruning of the full observation; the link
    brings R1 (act -> p0 or R0 -> R1) within 3 hops, which the place line (>= 4) does not."""
    poses = [POSE_A, POSE_B, POSE_C]
    for links in (True, False):
        g, _, full = builder_at(poses, room_links=links, prune=False, hops=3)
        _, _, pruned = builder_at(poses, room_links=links, prune=True, hops=3)
        want, got = prune_k_hop(full[-1], hops=3), pruned[-1]
        np.testing.assert_array_equal(got.node_ids, want.node_ids)
        np.testing.assert_array_equal(got.features, want.features)
        order_got = np.lexsort(got.edge_index[::-1])
        order_want = np.lexsort(want.edge_index[::-1])
        np.testing.assert_array_equal(got.edge_index[:, order_got], want.edge_index[:, order_want])
        np.testing.assert_allclose(got.edge_weight[order_got], want.edge_weight[order_want])
        assert (8 in present(got, g)) is links


# ---- the network on the wider observation, deeper GCNs --------------------------------------

SIM = SimConfig(sensors=(), generator=2)
WIDE = ObservationConfig(**ALL_ON, room_links=True)


def env_batches(obs_cfg: ObservationConfig, steps: int = 16) -> list[list]:
    """Observations of two environments over a few random steps, in batches of 8."""
    out, rng = [], np.random.default_rng(0)
    for scene, seed in (("office-5", 0), ("gen-3000", 1)):
        env = ObjectSearchEnv(EnvConfig(scenes=(scene,), sim=SIM, observation=obs_cfg))
        obs, _ = env.reset(seed=seed)
        for _ in range(steps):
            out.append(obs)
            obs, *_ = env.step(int(rng.integers(3)))
    return [out[i : i + 8] for i in range(0, len(out), 8)]


def torch_forward(model: GraphPolicy, obs: list) -> tuple[np.ndarray, np.ndarray]:
    with torch.inference_mode():
        hidden = model.hidden(model.collate(obs))
        return model.actor(hidden).numpy(), model.critic(hidden).reshape(-1).numpy()


@pytest.mark.parametrize(
    ("obs_cfg", "model_cfg"),
    [
        (WIDE, ModelConfig(in_features=13)),
        (WIDE, ModelConfig(in_features=13, class_encoding="onehot", feature_scaling="unit")),
        (
            ObservationConfig(frontier_feature=True, hops=5),
            ModelConfig(in_features=11, gcn_layers=5),
        ),
    ],
)
def test_fast_path_equals_torch_on_wide_observations(obs_cfg, model_cfg) -> None:
    batches = env_batches(obs_cfg)
    width = num_features(obs_cfg)
    assert all(o.features.shape[1] == width for b in batches for o in b)
    extra = np.concatenate([o.features[:, NUM_FEATURES:] for b in batches for o in b])
    assert (extra == 1).any() and (extra == 0).any()  # the new columns carry information
    torch.manual_seed(0)
    model = GraphPolicy(model_cfg).eval()
    with torch.no_grad():
        model.actor.weight.mul_(100.0)
    fast = GcnInference(model)
    for obs in batches:
        logits, values = fast.decide(obs)
        want_logits, want_values = torch_forward(model, obs)
        np.testing.assert_allclose(logits, want_logits, rtol=0, atol=1e-5)
        np.testing.assert_allclose(values, want_values, rtol=0, atol=1e-5)
    # the extra columns reach the network: zeroing them changes the logits
    blank = [dataclasses.replace(o, features=o.features.copy()) for o in batches[0]]
    for o in blank:
        o.features[:, NUM_FEATURES:] = 0.0
    assert np.abs(fast.decide(blank)[0] - fast.decide(batches[0])[0]).max() > 1e-4


@pytest.mark.parametrize("layers", [4, 5])
def test_deep_gcns_are_exact_on_pruned_observations(layers: int) -> None:
    """K = 4, 5 layers on K-hop pruned synthetic graphs: the full graph's logits."""
    torch.manual_seed(layers)
    model = GraphPolicy(ModelConfig(gcn_layers=layers, gcn_channels=32)).eval()
    full = synthetic_observations(6, seed=layers)
    pruned = [prune_k_hop(o, hops=layers) for o in full]
    assert sum(o.features.shape[0] for o in pruned) < sum(o.features.shape[0] for o in full)
    want, _ = torch_forward(model, full)
    got, _ = torch_forward(model, pruned)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
    np.testing.assert_allclose(GcnInference(model).decide(pruned)[0], want, rtol=0, atol=1e-5)


def test_synthetic_observations_follow_the_config() -> None:
    (o,) = synthetic_observations(1, seed=3, config=WIDE)
    (plain,) = synthetic_observations(1, seed=3)
    assert o.features.shape[1] == 13
    np.testing.assert_array_equal(o.features[:, :10], plain.features)
    rooms, places = o.node_layer == ROOMS, o.node_layer == PLACES
    assert np.isin(o.features[places, 10], (0, 1)).all()
    assert (o.features[~places, 10] == NULL_VALUE).all()
    assert (o.features[rooms, 12] >= 0).all() and (o.features[~rooms, 11:] == NULL_VALUE).all()


# ---- configs: training, the ROS node, checkpoints -------------------------------------------


def test_model_config_checks_the_width() -> None:
    from dsgnav_lab.train_config import TrainConfig, model_config

    wide = EnvConfig(observation=WIDE)
    with pytest.raises(ConfigError, match=r"in_features \(10\) must equal .* width 13"):
        model_config(TrainConfig(env=wide))
    assert model_config(TrainConfig(env=wide, model=ModelConfig(in_features=13))).in_features == 13
    with pytest.raises(ConfigError, match="width 10"):
        model_config(TrainConfig(model=ModelConfig(in_features=13)))
    assert ObjectSearchEnv(wide).observation_space.node_space.shape == (13,)


def test_the_ros_node_parameters_carry_the_options() -> None:
    """dsg_node declares every ObservationConfig field as `observation.<field>`."""
    params = ros_parameters(ObservationConfig(), "observation.")
    for name in ("reveal_neighbours", "frontier_feature", "room_memory", "room_links"):
        assert params[f"observation.{name}"] is False
        back = from_ros_parameters(ObservationConfig, {f"observation.{name}": True}, "observation.")
        assert getattr(back, name) is True
    from policy_node.node import observation_mismatch

    bad = observation_mismatch(ObservationConfig(), ObservationConfig(room_links=True))
    assert bad == ["room_links: trained False, configured True"]


def test_wide_observation_message_round_trip() -> None:
    pytest.importorskip("dsgnav_msgs.msg")
    from dsg_node.ros_convert import (
        graph_observation,
        observation_cdr,
        observation_from_msg,
        observation_to_msg,
    )

    g, _, obs = builder_at([POSE_A, POSE_B], **ALL_ON, room_links=True)
    o = obs[-1]
    for back in (
        observation_from_msg(observation_to_msg(o, 1, 5, hops=3)),
        graph_observation(observation_cdr(o, 1, 5, 3))[2],
    ):
        back.check(13)
        np.testing.assert_array_equal(back.features, o.features)
        np.testing.assert_array_equal(back.edge_index, o.edge_index)


def test_a_version_1_checkpoint_runs_unchanged() -> None:
    """models/dsgnav_gcn_r1 (observation version 1): its stored config has none of the new
    fields, loads with them off, and reads 10-column observations, torch and fast path."""
    from policy_node.policies import load_checkpoint

    ckpt = load_checkpoint("models/dsgnav_gcn_r1/policy.pt")
    stored = ckpt.raw["observation_config"]
    new = ("reveal_neighbours", "frontier_feature", "room_memory", "room_links")
    assert not set(new) & set(stored)
    assert all(getattr(ckpt.observation, k) is False for k in new)
    assert num_features(ckpt.observation) == ckpt.model.config.in_features == 10
    sim = SimConfig(sensors=(), generator=ckpt.generator)
    env = ObjectSearchEnv(EnvConfig(scenes=("office-5",), sim=sim, observation=ckpt.observation))
    fast = GcnInference(ckpt.model)
    obs, _ = env.reset(seed=0)
    for _ in range(6):
        obs.check(10)
        logits, _ = fast.decide([obs])
        want, _ = torch_forward(ckpt.model, [obs])
        np.testing.assert_allclose(logits, want, rtol=0, atol=1e-5)
        obs, *_ = env.step(int(np.argmax(logits[0])))

"""Graph observation: Action layer edges, feature layout, switches, the Hydra apartment."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from dsg_synthetic import office

from dsg_node.dsg import SceneGraph
from dsg_node.free_space import PlaceBallFreeSpace, line_cells
from dsg_node.observation import (
    F_CLASS,
    F_ESDF,
    F_TRAVERSED,
    NULL_VALUE,
    GraphObservation,
    ObservationBuilder,
    ObservationConfig,
)
from dsg_node.sources import ObservedSource
from dsgnav.layers import OBJECTS, PLACES, ROOMS
from dsgnav_lab.coverage_walk import coverage_walk

FULL = ObservationConfig(prune=False)


def run(config, steps=120, seed=0, graph_seed=0, walk_seed=0):
    """Observations along a coverage walk of the synthetic office."""
    g, fs = office(graph_seed)
    b = ObservationBuilder(config)
    b.reset(g, fs, seed=seed)
    poses = coverage_walk(g, steps, seed=walk_seed)
    # jitter off the 1 m place lattice, so that no distance or cell test sits on a tie
    poses = poses + np.random.default_rng(walk_seed).uniform(-1e-3, 1e-3, size=poses.shape)
    return g, fs, poses, [b.observe(*p) for p in poses], b


def rows_of(g: SceneGraph, obs: GraphObservation) -> np.ndarray:
    """Graph rows of the observation's DSG nodes."""
    return np.array([g.index[int(i)] for i in obs.node_ids[obs.num_action_nodes :]], dtype=int)


def action_edges(obs: GraphObservation) -> set[tuple[int, int]]:
    """(action node k, node id) pairs of the action-layer edges, checked symmetric."""
    s, t = obs.edge_index
    a = obs.num_action_nodes
    fwd = {(int(k), int(obs.node_ids[j])) for k, j in zip(s, t, strict=True) if k < a <= j}
    bwd = {(int(k), int(obs.node_ids[j])) for j, k in zip(s, t, strict=True) if k < a <= j}
    assert fwd == bwd
    return fwd


def brute_action_edges(g, fs, pose, obs, cfg):
    """The paper's three rules checked one pair at a time."""
    x, y, yaw = pose
    res, (ox, oy) = fs.resolution, fs.origin
    want = set()
    for k in range(cfg.num_action_nodes):
        th = yaw + 2 * math.pi * k / cfg.num_action_nodes
        ax, ay = x + cfg.action_radius * math.cos(th), y + cfg.action_radius * math.sin(th)
        if fs.distance(np.array([[ax, ay]]))[0] <= np.float32(cfg.free_threshold):
            continue
        for r in rows_of(g, obs):
            px, py = g.position[r, :2]
            if math.hypot(px - ax, py - ay) > cfg.action_edge_distance:
                continue
            cells = line_cells(
                math.floor((ay - oy) / res),
                math.floor((ax - ox) / res),
                math.floor((py - oy) / res),
                math.floor((px - ox) / res),
            )
            if (fs.esdf[cells[:, 0], cells[:, 1]] > np.float32(cfg.free_threshold)).all():
                want.add((k, int(g.ids[r])))
    return want


def test_action_layer_edges_follow_the_three_rules():
    """Every action edge meets free / within d_a / free line, and none that does is missing."""
    g, fs, poses, obs_list, _ = run(FULL, steps=80)
    total = 0
    for pose, obs in zip(poses, obs_list, strict=True):
        got = action_edges(obs)
        assert got == brute_action_edges(g, fs, pose, obs, FULL)
        total += len(got)
    assert total > 50


def test_action_nodes_distinct_on_the_circle():
    """8 distinct action nodes on the 1 m circle, first in the node order."""
    _, _, _, obs_list, _ = run(FULL, steps=2)
    obs = obs_list[-1]
    assert obs.num_action_nodes == 8
    xy = obs.features[:8, 0:2]
    assert np.allclose(np.hypot(*xy.T), 1.0, atol=1e-6)
    assert np.unique(np.round(xy, 4), axis=0).shape[0] == 8
    assert (obs.node_layer[:8] == 0).all() and (obs.node_layer[8:] > 0).all()


def test_feature_layout_index_by_index():
    """Each of the 10 feature columns holds what the docstring says, for every node kind."""
    g, fs, poses, obs_list, b = run(FULL, steps=60)
    x, y, yaw = poses[-1]
    obs = obs_list[-1]
    obs.check()
    f = obs.features
    a = obs.num_action_nodes
    th = 2 * np.pi * np.arange(a) / a
    act_map = np.column_stack([x + np.cos(yaw + th), y + np.sin(yaw + th)])
    d_act = fs.distance(act_map)
    assert np.allclose(f[:a, 0], np.cos(th), atol=1e-6) and np.allclose(f[:a, 1], np.sin(th))
    assert (f[:a, 2] == 0).all() and (f[:a, 3:6] == NULL_VALUE).all() and (f[:a, 6] == 0).all()
    assert (f[:a, F_CLASS] == NULL_VALUE).all()
    assert np.array_equal(f[:a, F_TRAVERSED], (d_act > np.float32(0.1)).astype(np.float32))
    assert np.allclose(f[:a, F_ESDF], d_act)
    rows = rows_of(g, obs)
    rel = g.position[rows] - (x, y, 0.0)
    c, s = math.cos(yaw), math.sin(yaw)
    assert np.allclose(f[a:, 0], c * rel[:, 0] + s * rel[:, 1], atol=1e-4)
    assert np.allclose(f[a:, 1], -s * rel[:, 0] + c * rel[:, 1], atol=1e-4)
    assert np.allclose(f[a:, 2], rel[:, 2], atol=1e-5)
    lay = g.layer[rows]
    assert set(np.unique(lay)) == {OBJECTS, PLACES, ROOMS}
    assert np.array_equal(f[a:, 6], lay.astype(np.float32))
    obj, place, room = lay == OBJECTS, lay == PLACES, lay == ROOMS
    assert np.allclose(f[a:][obj, 3:6], g.bbox[rows[obj]])
    assert (f[a:][~obj, 3:6] == NULL_VALUE).all()
    assert np.array_equal(f[a:][obj | room, F_CLASS], g.semantic[rows[obj | room]])
    assert (f[a:][place, F_CLASS] == NULL_VALUE).all()
    gap = g.position[rows, None, :2] - poses[None, :, :2]
    dmin = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1)
    assert np.array_equal(f[a:, F_TRAVERSED], (dmin <= 2.0).astype(np.float32))
    assert np.allclose(f[a:][place, F_ESDF], g.clearance[rows[place]])
    assert (f[a:][obj, F_ESDF] == 0).all() and (f[a:][room, F_ESDF] == NULL_VALUE).all()


def _by_id(obs):
    a = obs.num_action_nodes
    return {int(i): obs.features[k] for k, i in enumerate(obs.node_ids) if k >= a}


def test_switches_change_only_their_part():
    """no_hierarchy, no_memory, no_occlusion_check, no_action_layer, noise: each its own part."""
    g, _, _, base, _ = run(FULL)
    variants = {
        name: run(dataclasses.replace(FULL, **{name: value}))[3]
        for name, value in [
            ("no_hierarchy", True),
            ("no_memory", True),
            ("no_occlusion_check", True),
            ("no_action_layer", True),
            ("position_noise_sd", 0.5),
            ("label_corruption", 0.5),
            ("delayed_rooms", 0.5),
        ]
    }
    pos_cols, other = slice(0, 3), [3, 4, 5, 6, 7, 8, 9]
    corrupted = moved = delayed = fewer = 0
    for t in range(0, len(base), 7):
        ref = _by_id(base[t])
        hier = _by_id(variants["no_hierarchy"][t])
        assert set(hier) == {i for i in ref if g.layer[g.index[i]] == PLACES}
        assert all(np.array_equal(hier[i], ref[i]) for i in hier)
        mem = _by_id(variants["no_memory"][t])
        assert set(mem) <= set(ref)
        fewer += len(mem) < len(ref)
        assert all(mem[i][F_TRAVERSED] == 0 for i in mem)
        assert all(np.array_equal(mem[i][:8], ref[i][:8]) for i in mem)
        occ = variants["no_occlusion_check"][t]
        assert set(_by_id(occ)) == set(ref) and action_edges(occ) >= action_edges(base[t])
        nal = variants["no_action_layer"][t]
        assert nal.num_action_nodes == 0 and not nal.pruned
        assert _by_id(nal).keys() == ref.keys()
        assert all(np.array_equal(_by_id(nal)[i], ref[i]) for i in ref)
        noisy = _by_id(variants["position_noise_sd"][t])
        assert noisy.keys() == ref.keys()
        assert all(np.array_equal(noisy[i][other[:-2]], ref[i][other[:-2]]) for i in ref)
        moved += sum(not np.allclose(noisy[i][pos_cols], ref[i][pos_cols]) for i in ref)
        lab = _by_id(variants["label_corruption"][t])
        for i in ref:
            diff = np.flatnonzero(lab[i] != ref[i])
            assert set(diff) <= {F_CLASS}
            if diff.size:
                corrupted += 1
                assert g.layer[g.index[i]] in (OBJECTS, ROOMS)
        late = _by_id(variants["delayed_rooms"][t])
        assert set(late) <= set(ref)
        assert all(g.layer[g.index[i]] == ROOMS for i in set(ref) - set(late))
        delayed += len(set(ref) - set(late))
    assert corrupted > 0 and moved > 0 and delayed > 0 and fewer > 0


def test_deterministic_from_inputs():
    """Same graph, free space, seed, config and poses: identical observations."""
    cfg = dataclasses.replace(ObservationConfig(), position_noise_sd=0.3, label_corruption=0.3)
    _, _, _, one, _ = run(cfg, steps=30, seed=5)
    _, _, _, two, _ = run(cfg, steps=30, seed=5)
    _, _, _, other, _ = run(cfg, steps=30, seed=6)
    for a, b in zip(one, two, strict=True):
        assert np.array_equal(a.features, b.features)
        assert np.array_equal(a.edge_index, b.edge_index)
    assert not np.array_equal(one[-1].features, other[-1].features)


def test_apartment_through_the_file_source(hydra_apartment):
    """The real Hydra graph, robot at one of its places: a valid observation with action edges."""
    source = ObservedSource.from_file(hydra_apartment)
    g = source.graph
    places = np.flatnonzero(g.layer == PLACES)
    fs = PlaceBallFreeSpace(g.position[places], g.clearance[places])
    b = ObservationBuilder()
    b.reset(source, fs, seed=0)
    x, y, z = g.position[places[len(places) // 2]]
    obs = b.observe(x, y, 0.3, z=z)
    obs.check()
    assert obs.num_action_nodes == 8 and obs.pruned
    assert len(action_edges(obs)) > 0
    assert set(np.unique(obs.node_layer)) >= {0, 3}
    # a live snapshot replacing the graph is taken as observed at the next step
    source.replace(SceneGraph.from_binary(g.to_binary()))
    obs2 = b.observe(x, y, 0.3, z=z)
    obs2.check()
    assert obs2.num_nodes == obs.num_nodes


def test_config_goes_through_dsgnav_config():
    """ObservationConfig round-trips through dicts and ROS parameters, bad values refused."""
    import pytest

    from dsgnav.config import ConfigError, from_dict, ros_parameters, to_dict

    cfg = ObservationConfig(no_memory=True, position_noise_sd=1.5)
    assert from_dict(ObservationConfig, to_dict(cfg)) == cfg
    params = ros_parameters(cfg, prefix="observation.")
    assert {f"observation.{f.name}" for f in dataclasses.fields(cfg)} <= set(params)
    with pytest.raises(ConfigError):
        from_dict(ObservationConfig, {"delayed_rooms": 2.0})


def test_live_snapshot_keeps_node_noise():
    """A new snapshot (same nodes, other row order) keeps each node's noisy position."""
    g, fs = office(1)
    cfg = ObservationConfig(position_noise_sd=0.5, prune=False)
    source = ObservedSource(g)
    b = ObservationBuilder(cfg)
    b.reset(source, fs, seed=3)
    x, y, _ = g.position[np.flatnonzero(g.layer == PLACES)[5]]
    before = _by_id(b.observe(x, y, 0.0))
    source.replace(SceneGraph.from_binary(g.to_binary()))  # rows reordered by layer
    after = _by_id(b.observe(x, y, 0.0))
    assert before.keys() == after.keys()
    assert all(np.allclose(before[i][:3], after[i][:3]) for i in before)


def test_nothing_observed_is_still_valid():
    """A robot outside the map sees nothing: a valid observation of the action nodes alone."""
    g, fs = office(0)
    b = ObservationBuilder()
    b.reset(g, fs, seed=0)
    obs = b.observe(-50.0, -50.0, 0.0)
    obs.check()
    assert obs.num_nodes == 8 and obs.edge_index.shape[1] == 8
    assert (obs.features[:, F_TRAVERSED] == 0).all()

"""Scenes: names, the paper's areas, determinism and the invariants of generated offices."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from dsgnav.labels import ROOM_CLASSES, TARGET_ROOM_CLASSES
from dsgnav_lab.calibration import TARGET_FLOOR_BAND_M2
from sim_node.layout import GENERATORS, generate_layout
from sim_node.physics import segments_clearance
from sim_node.scene import (
    OFFICE_AREAS_M2,
    ROBOT_RADIUS,
    TEST_SCENES,
    TRAIN_SCENES,
    load_scene,
    parse_scene_name,
)
from sim_node.sim import OfficeSim, target_floor_cells

GEN_SEEDS = [f"gen-{s}" for s in range(50)]


def test_parse_scene_name_accepts_offices_and_gen():
    """The parser knows office-1..7 and gen-<int> and rejects anything else."""
    assert parse_scene_name("office-3").area_m2 == OFFICE_AREAS_M2[3]
    assert parse_scene_name("office-5").split == "test"
    assert parse_scene_name("gen-12").split == "gen"
    assert parse_scene_name("gen--4").name == "gen--4"
    for bad in ("office-0", "office-8", "gen-", "gen-x", "kitchen", ""):
        with pytest.raises(ValueError, match="unknown scene"):
            parse_scene_name(bad)
    assert TRAIN_SCENES == ("office-1", "office-2", "office-3", "office-4")
    assert TEST_SCENES == ("office-5", "office-6", "office-7")


@pytest.mark.parametrize("k", range(1, 8))
def test_office_areas_match_paper(k):
    """office-k's interior floor area is within 5% of the paper's figure."""
    s = load_scene(f"office-{k}")
    assert abs(s.floor_area_m2 / OFFICE_AREAS_M2[k] - 1) < 0.05
    # floor area = non-wall cells inside the building (rooms, corridors, door openings)
    assert abs((~(s.blocks == 1)).sum() * s.resolution**2 - s.floor_area_m2) < 1e-6


def test_generation_is_deterministic():
    """The same seed gives the same rooms and furniture; another seed does not."""
    a, b, c = generate_layout(7, 1000.0), generate_layout(7, 1000.0), generate_layout(8, 1000.0)
    assert a.rooms == b.rooms and a.boxes == b.boxes and a.doors == b.doors
    assert a.rooms != c.rooms


def test_grid_conventions():
    """Cell [r, c] covers x in [ox + c res, ...), y in [oy + r res, ...); ESDF is signed."""
    s = load_scene("office-1")
    assert s.esdf.dtype == np.float32 and s.occupancy.dtype == bool
    assert s.esdf.shape == s.occupancy.shape == s.room_map.shape
    assert np.all(s.esdf[s.occupancy] < 0) and np.all(s.esdf[~s.occupancy] > 0)
    r = s.rooms[0]
    rc = s.world_to_cell(np.array([[r.x0 + 0.05, r.y0 + 0.05]]))[0]
    assert s.room_map[rc[0], rc[1]] == r.index
    assert s.room_map[rc[0] - 1, rc[1]] == -1 and s.room_map[rc[0], rc[1] - 1] == -1
    assert np.allclose(s.cell_centers(rc[None]), [[r.x0 + 0.05, r.y0 + 0.05]])


@pytest.mark.parametrize("generator", [1, 2])
def test_room_mix_is_plausible(generator):
    """Every room type occurs (version 1: offices the most common room; version 2: the
    target rooms one wing of suites); furniture fits the type."""
    s = load_scene("office-6", generator)
    kinds = [r.kind for r in s.rooms]
    assert set(kinds) == set(ROOM_CLASSES)
    if generator == 1:
        assert max(set(kinds), key=kinds.count) == "office"
    else:  # a wing: every target room touches another target room (a suite) or a hallway
        assert 0.1 < len(s.target_room_ids) / len(s.rooms) < 0.4
    by_room: dict[str, set[str]] = {}
    for o in s.objects:
        by_room.setdefault(s.rooms[o.room].kind, set()).add(o.kind)
    assert {"desk", "chair"} <= by_room["office"]
    assert "conference_table" in by_room["conference_room"]
    assert "toilet" in by_room["bathroom"]
    assert "shelf" in by_room["storage_room"]


def _check_scene(name: str) -> None:
    s = load_scene(name)
    assert 800 <= s.floor_area_m2 <= 1900, s.floor_area_m2
    ox, oy = s.origin
    # every place in free space and inside exactly one room; room boxes contain their places
    xy = s.place_xy
    clearance = segments_clearance(s.esdf, ox, oy, s.resolution, xy, xy, 1.0)
    assert np.all(clearance > ROBOT_RADIUS)
    box = np.array([(r.x0, r.y0, r.x1, r.y1) for r in s.rooms])
    inside = (
        (xy[:, :1] >= box[:, 0])
        & (xy[:, :1] < box[:, 2])
        & (xy[:, 1:] >= box[:, 1])
        & (xy[:, 1:] < box[:, 3])
    )  # [P, rooms]
    assert np.all(inside.sum(axis=1) == 1)
    assert np.array_equal(np.argmax(inside, axis=1), s.place_room)
    assert len(np.unique(s.place_room)) == len(s.rooms)  # every room has places
    # every place-place edge is free for the robot; its weight is the min clearance
    a, b = s.place_xy[s.place_edges[:, 0]], s.place_xy[s.place_edges[:, 1]]
    clear = segments_clearance(s.esdf, ox, oy, s.resolution, a, b, 0.02)
    assert np.all(clear > ROBOT_RADIUS - 0.01)
    assert np.allclose(clear, s.place_edge_weight, atol=0.02)
    # objects are linked to a place in their own room
    assert np.all(s.place_room[s.object_place] == [o.room for o in s.objects])
    # every room is reachable by the capsule from the episode's start pose
    sim = OfficeSim()
    ep = sim.reset(name, 3)
    labels, _ = ndimage.label(s.esdf > ROBOT_RADIUS)
    r0, c0 = s.world_to_cell(np.array([[ep.x, ep.y]]))[0]
    comp = labels == labels[r0, c0]
    assert labels[r0, c0] > 0
    reached = np.unique(s.room_map[comp])
    assert set(range(len(s.rooms))) <= set(reached.tolist())
    # targets only in target rooms, in free space
    rooms = s.room_of(ep.target_positions[:, :2])
    assert all(s.rooms[i].kind in TARGET_ROOM_CLASSES for i in rooms)
    txy = ep.target_positions[:, :2]
    assert np.all(segments_clearance(s.esdf, ox, oy, s.resolution, txy, txy, 1.0) > ROBOT_RADIUS)
    # the calibrated task (docs/task-calibration.md): free target-room floor in the band
    floor = len(target_floor_cells(s, ROBOT_RADIUS)) * s.resolution**2
    assert TARGET_FLOOR_BAND_M2[0] <= floor <= TARGET_FLOOR_BAND_M2[1], (name, floor)


def test_generated_scenes_invariants():
    """Over 50 gen-* seeds: reachability, places, edges, room boxes and targets hold."""
    for name in GEN_SEEDS:
        _check_scene(name)


def test_office_scenes_invariants():
    """The paper's seven offices satisfy the same invariants as generated ones."""
    for name in TRAIN_SCENES + TEST_SCENES:
        _check_scene(name)


def _room_row(name: str, generator: int) -> tuple[tuple[str, int], ...]:
    """The (type, width in cells) of every room off the corridors, in generation order."""
    spec = parse_scene_name(name, generator)
    lay = generate_layout(spec.key, spec.area_m2, GENERATORS[generator])
    return tuple((r.kind, r.x1 - r.x0) for r in lay.rooms if r.kind != "hallway")


def _longest_common_run(a: tuple, b: tuple) -> int:
    """Length of the longest run of consecutive rooms that two offices share."""
    best = 0
    prev = [0] * (len(b) + 1)
    for x in a:
        cur = [0] * (len(b) + 1)
        for j, y in enumerate(b):
            if x == y:
                cur[j + 1] = prev[j] + 1
                best = max(best, cur[j + 1])
        prev = cur
    return best


SHARED_RUN = 6  # rooms in a row of the same type and width: the same random stream


def test_no_gen_scene_is_a_twin_of_an_office_under_version_2():
    """Version 2 draws the offices from their own stream: no gen-<seed> repeats a run of
    rooms of office-1..7 (version 1 drew office-N from gen-<1000+N>'s stream, and
    gen-1005 repeats office-5's first rooms: what this test tells apart)."""
    assert _longest_common_run(_room_row("office-5", 1), _room_row("gen-1005", 1)) >= SHARED_RUN
    offices = {k: _room_row(f"office-{k}", 2) for k in range(1, 8)}
    for seed in [*range(100), *range(1000, 1011)]:
        row = _room_row(f"gen-{seed}", 2)
        for k, office in offices.items():
            run = _longest_common_run(office, row)
            assert run < SHARED_RUN, f"gen-{seed} repeats {run} rooms of office-{k}"


def test_scene_names_under_a_generator_version():
    """A bad version is one ValueError; the scene says which version made it."""
    with pytest.raises(ValueError, match="generator version 9 is unknown"):
        parse_scene_name("office-1", 9)
    with pytest.raises(ValueError, match="generator version 9 is unknown"):
        load_scene("office-1", 9)
    assert load_scene("office-1", 1).generator == 1
    assert parse_scene_name("gen-3", 1).key == parse_scene_name("gen-3", 2).key == (3,)


def test_version_1_offices_are_unchanged():
    """Committed version-1 results rerun only if version 1 draws exactly what it drew:
    fingerprints of two offices and a generated one, taken before version 2 existed."""
    import hashlib

    want = {"office-1": "c09dae9334b5", "office-5": "534e7ba795bf", "gen-3": "e2832a7b3e12"}
    for name, digest in want.items():
        s = load_scene(name, 1)
        raw = s.occupancy.tobytes() + s.place_xy.tobytes() + s.room_map.tobytes()
        assert hashlib.sha256(raw).hexdigest()[:12] == digest, name

"""Sensors: camera images from the raycaster, ESDF crop, IMU and odometry."""

from __future__ import annotations

import math

import numpy as np

from dsgnav.actions import Action
from sim_node.semantics import CEILING, CLASS_COLORS, FLOOR, WALL
from sim_node.sim import OfficeSim, SimConfig


def _sim_facing_wall(dist):
    """Robot in office-1's longest hallway, `dist` m from its west end wall, facing it."""
    sim = OfficeSim(SimConfig(sensors=("rgb", "depth", "semantic", "esdf_crop")))
    sim.reset("office-1", 0)
    s = sim.scene
    hall = min((r for r in s.rooms if r.kind == "hallway"), key=lambda r: r.x0)
    sim.set_pose(hall.x0 + dist, 0.5 * (hall.y0 + hall.y1), math.pi)
    return sim


def test_images_shapes_and_wall_depth():
    """120x160 images; the centre pixel sees the end wall at its distance; floor and ceiling."""
    sim = _sim_facing_wall(3.0)
    im = sim.render()
    assert im["rgb"].shape == (120, 160, 3) and im["rgb"].dtype == np.uint8
    assert im["depth"].shape == (120, 160) and im["depth"].dtype == np.float32
    assert im["semantic"].shape == (120, 160) and im["semantic"].dtype == np.uint8
    assert abs(im["depth"][60, 80] - 3.0) < 0.06
    assert im["semantic"][60, 80] == WALL
    assert im["semantic"][-1, 80] == FLOOR and im["semantic"][0, 80] == WALL
    far = _sim_facing_wall(8.0).render()  # the ceiling shows above a wall > 4.6 m away
    assert far["semantic"][0, 80] == CEILING and far["semantic"][60, 80] == WALL
    # floor depth at the bottom row is set by the camera height and the field of view
    f = 80 / math.tan(math.radians(30))
    assert abs(im["depth"][-1, 80] - f * 0.7 / (119.5 - 60)) < 1e-3
    assert np.all(im["depth"] > 0)
    # rgb of the wall pixel is the wall colour shaded by distance
    assert np.all(im["rgb"][60, 80] <= CLASS_COLORS[WALL])
    # nearer wall -> larger on screen
    near = _sim_facing_wall(1.5).render()
    assert (near["semantic"][:, 80] == WALL).sum() > (im["semantic"][:, 80] == WALL).sum()


def test_esdf_crop_is_heading_aligned():
    """The crop's centre holds the robot's clearance; the wall ahead is at the top rows."""
    sim = _sim_facing_wall(2.0)
    crop = sim.render(("esdf_crop",))["esdf_crop"]
    s = sim.scene
    x, y, _ = sim.pose
    assert crop.shape == (64, 64)
    centre = crop[31:33, 31:33].mean()
    rc = s.world_to_cell(np.array([[x, y]]))[0]
    assert abs(centre - s.esdf[rc[0], rc[1]]) < 0.15
    assert crop[0, 32] < 0 < crop[63, 32]  # 3.2 m ahead is inside the wall, behind is free


def test_imu_and_odometry_follow_the_motion():
    """Turning gives yaw rate; starting to move gives forward acceleration and velocity."""
    sim = _sim_facing_wall(8.0)
    sim.step(Action.TURN_LEFT)
    dt = sim.config.step_dt_s
    assert math.isclose(sim.imu().angular_velocity[2], math.radians(8) / dt)
    assert math.isclose(sim.imu().linear_acceleration[2], 9.81)
    sim.step(Action.FORWARD)
    odo = sim.odometry()
    assert math.isclose(odo.vx, 0.5 / dt, rel_tol=1e-6) and abs(odo.vy) < 1e-9
    assert sim.imu().linear_acceleration[0] > 0

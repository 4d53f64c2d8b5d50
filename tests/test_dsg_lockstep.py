"""dsg_node.lockstep without ROS: which odometry is which (episode, step), and when."""

from __future__ import annotations

from dsg_node.lockstep import MAX_PENDING, Episode, Lockstep, Start, Step

DT = 500_000_000  # SimConfig.step_dt_s in ns


def pose(stamp: int) -> tuple[int, float, float, float]:
    """An odometry pose whose x tells which one it is."""
    return (stamp, stamp / DT, 0.0, 0.0)


def steps(todo: list) -> list[tuple[int, int, int]]:
    """(episode id, step, stamp) of every Step, with ("start", id, seed) for every Start."""
    return [
        (t.episode_id, t.step, t.pose[0])
        if isinstance(t, Step)
        else ("start", t.episode.episode_id, t.episode.seed)
        for t in todo
    ]


def started(lock: Lockstep, episode_id: int, stamp: int, seed: int) -> Lockstep:
    """`lock` with one episode's EpisodeInfo, ground truth and free space all here."""
    lock.add_episode(episode_id, stamp, seed)
    lock.add_ground_truth(stamp, f"gt{episode_id}".encode())
    lock.add_free_space(stamp, f"esdf{episode_id}")
    return lock


def test_out_of_order_arrival_waits_for_every_input():
    """Odometry before its EpisodeInfo, ground truth and free space waits for all three, then
    comes out in stamp order after the Start; the Start takes the ground truth stamped like
    the EpisodeInfo and the latest free space not newer than it."""
    lock = Lockstep(DT)
    lock.add_odometry(pose(DT))  # step 1 before step 0, both before anything else
    lock.add_odometry(pose(0))
    assert lock.drain() == []
    lock.add_episode(1, 0, 21)
    assert lock.drain() == []  # no ground truth yet
    lock.add_ground_truth(DT, b"not this episode's")
    lock.add_ground_truth(0, b"gt1")
    assert lock.drain() == []  # no free space yet
    lock.add_free_space(DT, "newer than the episode")
    assert lock.drain() == []
    lock.add_free_space(0, "esdf")
    todo = lock.drain()
    assert todo == [
        Start(Episode(1, 0, 21), b"gt1", "esdf"),
        Step(1, 0, pose(0)),
        Step(1, 1, pose(DT)),
    ]
    lock.add_odometry(pose(2 * DT - 3))  # stamps round to the nearest step
    assert steps(lock.drain()) == [(1, 2, 2 * DT - 3)]
    assert lock.pending == []


def test_late_message_of_the_previous_episode_and_duplicates_are_dropped():
    """After a reset, odometry older than the new episode (also of one never announced), or
    of a step already observed, makes no observation and is not kept."""
    t0 = 10 * DT  # episodes before this one were never announced to this node
    lock = started(Lockstep(DT), 1, t0, 21)
    for k in range(3):
        lock.add_odometry(pose(t0 + k * DT))
    assert steps(lock.drain()) == [
        ("start", 1, 21),
        (1, 0, t0),
        (1, 1, t0 + DT),
        (1, 2, t0 + 2 * DT),
    ]
    started(lock, 2, t0 + 3 * DT, 22)
    lock.add_odometry(pose(t0 + 3 * DT))
    assert steps(lock.drain()) == [("start", 2, 22), (2, 0, t0 + 3 * DT)]
    lock.add_odometry(pose(t0 + 2 * DT))  # the old episode's last step, late
    lock.add_odometry(pose(t0 + 3 * DT))  # step 0 again
    lock.add_odometry(pose(2 * DT))  # of an episode before episode 1
    assert lock.drain() == [] and lock.pending == []
    lock.add_odometry(pose(t0 + 4 * DT))
    assert steps(lock.drain()) == [(2, 1, t0 + 4 * DT)]


def test_reset_restarts_the_steps_and_a_latched_copy_changes_nothing():
    """A new EpisodeInfo starts its episode at step 0 with its seed; the latched copy of a
    known one is no new episode; an episode whose inputs never came is skipped once the
    simulator has moved on."""
    lock = started(Lockstep(DT), 1, 0, 21)
    lock.add_odometry(pose(0))
    lock.add_odometry(pose(DT))
    assert steps(lock.drain()) == [("start", 1, 21), (1, 0, 0), (1, 1, DT)]
    lock.add_episode(1, 0, 21)  # latched copy
    lock.add_odometry(pose(2 * DT))
    assert steps(lock.drain()) == [(1, 2, 2 * DT)]
    assert [e.episode_id for e in lock.episodes] == [1]
    lock.add_episode(2, 3 * DT, 22)  # no ground truth ever comes for episode 2
    lock.add_odometry(pose(3 * DT))
    assert lock.drain() == [] and len(lock.pending) == 1  # waits: episode 2 is the latest
    started(lock, 3, 5 * DT, 23)
    lock.add_odometry(pose(5 * DT))
    todo = lock.drain()
    assert steps(todo) == [("start", 3, 23), (3, 0, 5 * DT)]
    assert todo[0].payload == b"gt3" and todo[0].free_space == "esdf3"
    assert lock.pending == []


def test_a_late_episode_info_redoes_the_odometry_that_began_it():
    """Step 0 of episode 2 taken for step 3 of episode 1 (its EpisodeInfo came later) is
    observed again for episode 2; once the end of episode 1 is known, it waits instead."""
    lock = started(Lockstep(DT), 1, 0, 21)
    for k in range(3):
        lock.add_odometry(pose(k * DT))
    lock.drain()
    lock.end_episode(0, 2 * DT)  # another episode's end: ignored
    lock.add_odometry(pose(3 * DT))
    assert steps(lock.drain()) == [(1, 3, 3 * DT)]
    started(lock, 2, 3 * DT, 22)
    assert steps(lock.drain()) == [("start", 2, 22), (2, 0, 3 * DT)]

    lock = started(Lockstep(DT), 1, 0, 21)
    for k in range(3):
        lock.add_odometry(pose(k * DT))
    lock.drain()
    lock.end_episode(1, 2 * DT)
    lock.add_odometry(pose(3 * DT))
    assert lock.drain() == [] and len(lock.pending) == 1
    started(lock, 2, 3 * DT, 22)
    assert steps(lock.drain()) == [("start", 2, 22), (2, 0, 3 * DT)]


def test_free_space_from_the_graph_and_a_bounded_queue():
    """Without an ESDF (place balls) the ground truth alone starts an episode; odometry of
    unknown episodes is bounded, the oldest dropped first."""
    lock = Lockstep(DT, needs_free_space=False)
    lock.add_episode(1, 0, 21)
    lock.add_ground_truth(0, b"gt1")
    lock.add_odometry(pose(0))
    assert lock.drain() == [Start(Episode(1, 0, 21), b"gt1", None), Step(1, 0, pose(0))]

    lock = Lockstep(DT)
    for k in range(MAX_PENDING + 5):
        lock.add_odometry(pose(k * DT))
    assert len(lock.pending) == MAX_PENDING and lock.pending[0] == pose(5 * DT)

"""`dsgnav bench record`: bag size per episode and recorder throughput at the default profile.

A publisher process plays the node graph's part with realistic payloads: the simulator's
own renders of a random walk in office-5 (rgb8 120x160, 32FC1 depth, mono8 semantic,
32FC1 64x64 ESDF crop; synthetic smooth images if `sim_node` is unavailable), odometry,
IMU, a ~300-node GraphObservation, command and status per step; EpisodeInfo, the ESDF
slice and the ground-truth DSG per episode; the accumulated DSG (a growing share of the
ground-truth binary) and markers every `dsg_every` steps. Everything is serialised before
the clock starts, so the publisher only calls `publish(bytes)`. `dsgnav-record` runs as
its own process; `dropped` = published - recorded.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dsgnav import topics as T

PER_STEP = (
    T.ODOM,
    T.IMU,
    T.RGB,
    T.DEPTH,
    T.SEMANTIC,
    T.ESDF_CROP,
    T.EPISODE_STATUS,
    T.GRAPH_OBSERVATION,
    T.COMMAND,
)


def _stamp(msg, ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def _images(steps: int, seed: int) -> tuple[list[dict[str, np.ndarray]], bytes, np.ndarray]:
    """Per-step rendered sensors, the ground-truth DSG binary and the ESDF of the scene."""
    rng = np.random.default_rng(seed)
    try:
        from sim_node.sim import OfficeSim, SimConfig

        sim = OfficeSim(SimConfig(sensors=("rgb", "depth", "semantic", "esdf_crop")))
        sim.reset("office-5", seed)
        frames = []
        for _ in range(steps):
            if sim.done:
                sim.reset("office-5", seed)
            sim.step(int(rng.choice(3, p=[0.6, 0.2, 0.2])))
            frames.append(sim.render())
        return frames, sim.scene.gt_dsg_binary(), sim.scene.esdf
    except ImportError:  # no simulator in this checkout: smooth synthetic images
        yy, xx = np.mgrid[0:120, 0:160].astype(np.float32)
        frames = []
        for s in range(steps):
            base = np.sin((xx + 3 * s) / 17.0) + np.cos((yy - s) / 11.0)
            frames.append(
                {
                    "rgb": np.clip(np.stack([base * 60 + 120] * 3, -1), 0, 255).astype(np.uint8),
                    "depth": (base + 3.0).astype(np.float32),
                    "semantic": ((base > 0).astype(np.uint8) * 7),
                    "esdf_crop": (base[:64, :64] * 0.5).astype(np.float32),
                }
            )
        return frames, rng.bytes(500_000), rng.normal(size=(300, 300)).astype(np.float32)


def episode_payloads(
    steps: int, episode: int, seed: int, dsg_every: int = 10, nodes: int = 300
) -> list[list[tuple[str, object]]]:
    """Messages per publish round: [reset round, step 0, ..., step steps-1].

    Messages, not pre-serialised bytes: `rclpy.serialization.serialize_message` returns
    Fast CDR's *estimated* size (trailing bytes past the last field when 8-byte sequences
    are empty), which strict readers (rosbags) reject; `publish(msg)` sends the exact size.
    """
    import dsgnav_msgs.msg as M
    from hydra_msgs.msg import DsgUpdate
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Image, Imu
    from visualization_msgs.msg import Marker, MarkerArray

    rng = np.random.default_rng(seed)
    frames, gt, esdf = _images(steps, seed)
    t0 = time.time_ns()
    info = M.EpisodeInfo(
        episode_id=episode,
        scene_name="office-5",
        seed=seed,
        max_steps=400,
        collection_radius=2.0,
        target_ids=list(range(30)),
        target_positions=rng.normal(size=90).astype(np.float32),
        floor_area=float(esdf.size) * 0.01,
    )
    esdf_msg = M.EsdfSlice(
        resolution=0.1,
        width=esdf.shape[1],
        height=esdf.shape[0],
        data=np.ascontiguousarray(esdf, np.float32).ravel(),
    )
    gt_msg = DsgUpdate(layer_contents=gt, full_update=True)
    rounds = [[(T.EPISODE_INFO.name, info), (T.ESDF_SLICE.name, esdf_msg), (T.GT_DSG.name, gt_msg)]]
    enc = {
        "rgb": ("rgb8", 3),
        "depth": ("32FC1", 4),
        "semantic": ("mono8", 1),
        "esdf_crop": ("32FC1", 4),
    }
    topic_of = {"rgb": T.RGB, "depth": T.DEPTH, "semantic": T.SEMANTIC, "esdf_crop": T.ESDF_CROP}
    pos = rng.uniform(-15, 15, size=(nodes, 3)).astype(np.float32)
    for s, frame in enumerate(frames):
        ns = t0 + s * 500_000_000
        out: list[tuple[str, bytes]] = []
        od = Odometry(child_frame_id=T.BASE_FRAME)
        od.header.frame_id = T.ODOM_FRAME
        od.pose.pose.position.x, od.pose.pose.position.y = rng.normal(size=2).tolist()
        _stamp(od, ns)
        out.append((T.ODOM.name, od))
        imu = Imu()
        imu.linear_acceleration.z = 9.81
        _stamp(imu, ns)
        out.append((T.IMU.name, imu))
        for k, img in frame.items():
            e, bpp = enc[k]
            im = Image(
                height=img.shape[0],
                width=img.shape[1],
                encoding=e,
                step=img.shape[1] * bpp,
                data=np.ascontiguousarray(img).tobytes(),
            )
            _stamp(im, ns)
            out.append((topic_of[k].name, im))
        st = M.EpisodeStatus(
            episode_id=episode,
            step=s + 1,
            action=0,
            reward=-0.01,
            targets_total=30,
            done=s == steps - 1,
        )
        _stamp(st, ns)
        out.append((T.EPISODE_STATUS.name, st))
        # ~300 nodes (8 action + objects, places, rooms), ~4 neighbours each, self loops
        n = nodes + int(rng.integers(-20, 20))
        src = rng.integers(0, n, size=2 * n)
        dst = np.clip(src + rng.integers(-6, 7, size=src.size), 0, n - 1)
        ei = np.concatenate(
            [np.stack([src, dst]), np.stack([dst, src]), np.stack([np.arange(n), np.arange(n)])], 1
        ).astype(np.uint32)
        feats = np.zeros((n, 10), np.float32)
        feats[:, :3] = pos[np.arange(n) % nodes] + rng.normal(0, 0.01, size=(n, 3))
        feats[:, 3:] = rng.integers(0, 2, size=(n, 7))
        go = M.GraphObservation(
            episode_id=episode,
            step=s,
            num_nodes=n,
            num_features=10,
            num_action_nodes=8,
            features=feats.ravel(),
            node_layer=rng.choice([2, 3, 4], size=n).astype(np.uint8),
            node_ids=rng.integers(0, 2**62, size=n, dtype=np.uint64),
            num_edges=ei.shape[1],
            edge_index=ei.ravel(),
            edge_weight=rng.uniform(0.05, 1, ei.shape[1]).astype(np.float32),
            full_num_nodes=n,
            full_num_edges=ei.shape[1],
        )
        _stamp(go, ns)
        out.append((T.GRAPH_OBSERVATION.name, go))
        cmd = M.DiscreteCommand(
            episode_id=episode,
            step=s,
            action=int(rng.integers(3)),
            action_probs=[0.5, 0.25, 0.25],
            value=0.1,
        )
        _stamp(cmd, ns)
        out.append((T.COMMAND.name, cmd))
        if s % dsg_every == 0:
            share = gt[: max(1, int(len(gt) * (s + 1) / steps))]
            acc = DsgUpdate(layer_contents=share, full_update=True)
            _stamp(acc, ns)
            out.append((T.ACCUMULATED_DSG.name, acc))
            k = int(n * (s + 1) / steps) + 1
            markers = MarkerArray()
            for layer in range(4):  # one sphere list per layer + the edge line list
                mk = Marker(ns=f"layer{layer}", id=layer, type=Marker.SPHERE_LIST)
                mk.header.frame_id = T.MAP_FRAME
                mk.points = [
                    mk.pose.position.__class__(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                    for p in pos[: k // 4]
                ]
                markers.markers.append(mk)
            out.append((T.DSG_MARKERS.name, markers))
        rounds.append(out)
    return rounds


def publish_main(argv: list[str]) -> int:
    """`python -m dsgnav_lab.bench.record STEPS RATE EPISODES`: publish, then print JSON counts."""
    import rclpy

    steps, rate, episodes = int(argv[0]), float(argv[1]), int(argv[2])
    from dsgnav.dds import ensure_profile

    plans = [episode_payloads(steps, e, seed=e) for e in range(1, episodes + 1)]
    ensure_profile()
    rclpy.init()
    node = rclpy.create_node("bench_record_publisher")
    pubs = {}
    for t in T.RECORD_PROFILES["default"]:
        pkg, _, name = t.type.split("/")
        cls = getattr(__import__(f"{pkg}.msg", fromlist=[name]), name)
        pubs[t.name] = node.create_publisher(cls, t.name, T.qos(t.qos))
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > deadline:
            print("no subscriber", flush=True)
            return 1
        time.sleep(0.05)
    # the publisher sees the match before the recorder's side completes it; samples sent in
    # between are only repaired by the next heartbeat, too late for depth-1 latched topics
    time.sleep(1.0)
    print("READY", flush=True)
    sent: dict[str, int] = {}
    raw: dict[str, int] = {}
    t_start = time.monotonic()
    next_t = t_start
    from rclpy.serialization import serialize_message

    sizes = {id(m): len(serialize_message(m)) for plan in plans for rnd in plan for _, m in rnd}
    for plan in plans:
        for rnd in plan:
            for name, msg in rnd:
                pubs[name].publish(msg)
                sent[name] = sent.get(name, 0) + 1
                raw[name] = raw.get(name, 0) + sizes[id(msg)]
            if rate > 0:
                next_t += 1.0 / rate
                time.sleep(max(0.0, next_t - time.monotonic()))
    elapsed = time.monotonic() - t_start
    # reliable delivery: a sample the transport lost is repaired on the next heartbeat,
    # so stay until the recorder has acknowledged everything (as a live node would)
    from rclpy.duration import Duration

    acked = all([p.wait_for_all_acked(Duration(seconds=10)) for p in pubs.values()])
    print(
        json.dumps({"sent": sent, "raw_bytes": raw, "elapsed_s": elapsed, "acked": acked}),
        flush=True,
    )
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def run_bench(
    steps: int = 400, rate: float = 100.0, episodes: int = 1, out: str | None = None
) -> dict:
    """Recorder + publisher processes; the numbers of one run."""
    from record_node.bag import mcap_path
    from record_node.reader import bag_topics

    tmp = tempfile.TemporaryDirectory(prefix="dsgnav_bench_")
    bag = Path(out) if out else Path(tmp.name) / "bag"
    rec = subprocess.Popen(
        [
            str(Path(sys.executable).with_name("dsgnav-record")),
            "--ros-args",
            "-p",
            f"output:={bag}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    pub = None
    try:
        for line in rec.stdout:
            if line.startswith("RECORDING"):
                break
        pub = subprocess.Popen(
            [sys.executable, "-m", "dsgnav_lab.bench.record", str(steps), str(rate), str(episodes)],
            stdout=subprocess.PIPE,
            text=True,
        )
        last = ""
        for line in pub.stdout:
            last = line
        pub.wait(60)
        time.sleep(0.5)
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=120)
        stats = json.loads(last)
        recorded = {t.name.lstrip("/"): t.count for t in bag_topics(bag)}
        size = mcap_path(bag).stat().st_size
    finally:
        for p in (pub, rec):
            if p is not None and p.poll() is None:
                p.kill()
    n_sent = sum(stats["sent"].values())
    n_rec = sum(recorded.values())
    n_steps = steps * episodes
    raw = sum(stats["raw_bytes"].values())
    result = {
        "bench": "record",
        "profile": "default",
        "steps": n_steps,
        "episodes": episodes,
        "target_steps_per_s": rate,
        "steps_per_s": round(n_steps / stats["elapsed_s"], 1),
        "msgs_per_s": round(n_sent / stats["elapsed_s"], 1),
        "raw_mb_per_s": round(raw / stats["elapsed_s"] / 1e6, 2),
        "sent": n_sent,
        "recorded": n_rec,
        "acked": stats["acked"],
        "dropped": sum(max(0, c - recorded.get(k, 0)) for k, c in stats["sent"].items()),
        "dropped_per_topic": {
            k: c - recorded.get(k, 0) for k, c in stats["sent"].items() if c != recorded.get(k, 0)
        },
        "bag_bytes": size,
        "bag_mb_per_episode": round(size / episodes / 1e6, 2),
        "raw_mb_per_episode": round(raw / episodes / 1e6, 2),
        "compression_ratio": round(raw / max(size, 1), 2),
        "raw_mb_per_topic_per_episode": {
            k: round(v / episodes / 1e6, 3) for k, v in stats["raw_bytes"].items()
        },
    }
    tmp.cleanup()
    return result


if __name__ == "__main__":
    sys.exit(publish_main(sys.argv[1:]))

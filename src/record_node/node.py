"""dsgnav-record: records a profile of the node graph's topics into one rosbag2 (MCAP) bag.

Subscriptions are raw (`raw=True`): the CDR bytes DDS hands over go into the bag as they
are, never deserialised and re-serialised. Each topic is subscribed with its QoS from
`dsgnav.topics` (transient local for latched topics, so a recorder that starts late still
gets the last EpisodeInfo, ground-truth DSG, ...), with a deeper local queue
(`RECORD_DEPTH`) than a live consumer needs. The main thread only takes the bytes
(`dsgnav.spin.TakeLoop`, at most every `take_period_s`, rather than rclpy's executor) and
queues each wake-up's messages; a writer thread appends them to the bag, so chunk
compression never holds up DDS.

Stopping: SIGINT (Ctrl-C) and SIGTERM stop the spin, take what DDS has already
received, write it, then close the bag (MCAP summary, rosbag2 metadata record,
metadata.yaml) and log per-topic counts. SIGKILL cannot be handled: every chunk closed
before it is on disk (a chunk is closed when it holds `chunk_size` bytes or every
`flush_period_s` seconds), and `dsgnav bag recover BAG` completes such a bag.

Parameters (ROS style, `--ros-args -p name:=value`): see `RecorderConfig`.
"""

from __future__ import annotations

import dataclasses
import os
import queue
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from dsgnav import steptime
from dsgnav import topics as T
from dsgnav.spin import TakeLoop
from record_node.bag import BagError, default_bag_name
from record_node.definitions import qos_profiles
from record_node.writer import DEFAULT_CHUNK_SIZE, BagWriter

# History depth of the recorder's own subscriptions: reliability and durability are those
# of dsgnav.topics (so latched topics arrive late and reliable ones are repaired), but the
# depth is the reader's local queue, and a recorder must outlast stalls of its Python
# thread (a busy machine, a chunk being compressed) without DDS overwriting samples that
# are not taken yet; latched topics (depth 1) would otherwise lose back-to-back updates.
RECORD_DEPTH = 1000

EXIT_OK = 0
EXIT_BAD_CONFIG = 2

# glibc malloc: blocks this large and up come from mmap, and the heap is trimmed back to
# the OS past this much free memory at its top (see `keep_freed_memory`)
MMAP_THRESHOLD = 32 << 20  # glibc's largest (HEAP_MAX_SIZE / 2 on 64-bit)
TRIM_THRESHOLD = 256 << 20
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # mallopt parameters (malloc.h)


@dataclass
class RecorderConfig:
    """Parameters of dsgnav-record."""

    profile: str = "default"  # a key of dsgnav.topics.RECORD_PROFILES
    output: str = ""  # bag directory to create; "" -> ./rosbag2_YYYY_MM_DD-HH_MM_SS
    # override the profile: topics.py names, or NAME=pkg/msg/Type for any other topic
    topics: list[str] = field(default_factory=list)
    chunk_size: int = DEFAULT_CHUNK_SIZE  # bytes of messages per zstd chunk
    flush_period_s: float = 1.0  # close the open chunk at least this often (SIGKILL loss)
    # take messages at most this often: DDS keeps them (RECORD_DEPTH) stamped on arrival, and
    # one wake-up taking a step's messages costs less CPU than one wake-up per message
    take_period_s: float = 0.005


def resolve_topics(cfg: RecorderConfig) -> list[tuple[str, str, T.QosSpec]]:
    """(name, type, QoS) of every topic to record; BagError on an unknown name."""
    if not cfg.topics:
        if cfg.profile not in T.RECORD_PROFILES:
            raise BagError(
                f"profile {cfg.profile!r} unknown (known: {', '.join(T.RECORD_PROFILES)})"
            )
        return [(t.name, t.type, t.qos) for t in T.RECORD_PROFILES[cfg.profile]]
    by_name = {t.name.lstrip("/"): t for t in T.ALL_TOPICS if t.kind == "topic"}
    out = []
    for entry in cfg.topics:
        name, _, typ = entry.partition("=")
        if typ:
            out.append((name, typ, T.STEP_QOS))
        elif name.lstrip("/") in by_name:
            t = by_name[name.lstrip("/")]
            out.append((name, t.type, t.qos))
        else:
            raise BagError(f"topic {name!r} is not in dsgnav.topics; give NAME=pkg/msg/Type")
    return out


def _message_class(type_name: str):
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class Recorder:
    """The recorder node: raw subscriptions feeding a writer thread."""

    def __init__(self, node, cfg: RecorderConfig):
        from dsgnav.topics import qos

        self.node = node
        self.cfg = cfg
        self.path = Path(cfg.output or default_bag_name())
        wanted = resolve_topics(cfg)
        self.bag = BagWriter(self.path, chunk_size=cfg.chunk_size)
        self._queue: queue.SimpleQueue = queue.SimpleQueue()  # lists of messages, None: end
        self._batch: list[tuple[str, bytes, int, int]] = []  # taken, not queued yet
        self.received = 0  # messages DDS delivered before the stop (all go into the bag)
        self.late = 0  # delivered after the stop: not recorded
        self.stop_ns = 2**63  # time.time_ns() of the stop signal
        self.error: BaseException | None = None
        self._subs = []
        for name, typ, spec in wanted:
            resolved: list[str] = []  # filled once the subscription exists (before spinning)
            deep = dataclasses.replace(spec, depth=max(spec.depth, RECORD_DEPTH))
            sub = node.create_subscription(
                _message_class(typ), name, self._callback(resolved, name), qos(deep), raw=True
            )
            resolved.append(sub.topic_name)  # the fully qualified name, as rosbag2 records
            self.bag.add_topic(sub.topic_name, typ, qos_profiles(spec))
            self._subs.append(sub)
        self._loop = TakeLoop(node, cfg.take_period_s)
        self._writer = threading.Thread(target=self._write_loop, name="bag-writer", daemon=True)
        self._writer.start()

    def _callback(self, resolved: list[str], name: str):
        batch = self._batch
        # one lockstep step per status, for `dsgnav bench loop`'s breakdown
        mark = steptime.step if name.lstrip("/") == T.EPISODE_STATUS.name else None

        def on_message(data: bytes, info) -> None:
            recv = info.get("received_timestamp") or time.time_ns()
            if recv > self.stop_ns:  # reached this process after the stop signal
                self.late += 1
                return
            batch.append((resolved[0], data, recv, info.get("source_timestamp") or 0))
            self.received += 1
            if mark is not None:
                mark()

        return on_message

    def spin_once(self, timeout_s: float) -> int:
        """Take what is ready (waiting up to `timeout_s`), queue it for the writer as one
        batch; messages taken."""
        taken = self._loop.spin_once(timeout_s)
        if self._batch:
            self._queue.put(self._batch[:])
            self._batch.clear()
        return taken

    def _write_loop(self) -> None:
        last_flush = time.monotonic()
        while True:
            try:
                batch = self._queue.get(timeout=self.cfg.flush_period_s)
            except queue.Empty:
                batch = ()
            if batch is None:
                return
            try:
                self.bag.write_batch(batch)
                if time.monotonic() - last_flush >= self.cfg.flush_period_s:
                    self.bag.flush()
                    last_flush = time.monotonic()
            except Exception as e:  # disk full, ...: stop recording, keep what we have
                self.error = e
                return

    def close(self) -> dict[str, int]:
        """Write everything queued, complete the bag; per-topic counts."""
        self._queue.put(None)
        self._writer.join()
        self.bag.close()
        return {t.name: t.count for t in self.bag.topics.values()}


def keep_freed_memory() -> bool:
    """Let this process reuse the memory it frees instead of handing it back to the OS.

    Every chunk (1 MiB of messages, its zstd output, the file write) and many image
    messages are large blocks that glibc's malloc maps afresh and unmaps on free (or trims
    off the heap), so each one is paid again in page faults and zeroed pages: about a third
    of the bag writer's CPU (`dsgnav bench loop`). With mmap and trim thresholds above
    them they come from, and go back to, the heap; the recorder keeps a few MiB more.
    False where the C library has no `mallopt` (not glibc)."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    return bool(
        mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    )


def batch_scheduling() -> bool:
    """Schedule this process's threads (and those it starts later: DDS's, the writer) as
    SCHED_BATCH: the same share of the CPU, but their wake-ups do not preempt a running
    thread. The recorder wakes for every message it receives and every take period, and is
    never on a lockstep step's critical path: on two cores its wake-ups would otherwise cut
    into the node that is (`dsgnav bench loop`). False where the OS has no SCHED_BATCH."""
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH | os.SCHED_RESET_ON_FORK, os.sched_param(0))
    except (AttributeError, OSError):
        return False
    return True


def run(args: list[str] | None = None) -> int:
    """Record until SIGINT / SIGTERM; return the exit status."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from dsgnav.config import ConfigError, declare_ros_parameters
    from dsgnav.dds import ensure_profile

    stop = threading.Event()
    rec: Recorder | None = None

    def on_signal(*_) -> None:
        if rec is not None and not stop.is_set():
            rec.stop_ns = time.time_ns()
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    keep_freed_memory()
    batch_scheduling()
    ensure_profile()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("dsgnav_record")
    log = node.get_logger()
    try:
        cfg = declare_ros_parameters(node, RecorderConfig())
        rec = Recorder(node, cfg)
    except (BagError, ConfigError) as e:
        log.error(str(e))
        node.destroy_node()
        rclpy.try_shutdown()
        return EXIT_BAD_CONFIG
    log.info(f"recording {len(rec.bag.topics)} topics to {rec.path}")
    print(f"RECORDING {rec.path}", flush=True)
    t0 = time.monotonic()
    while not stop.is_set() and rec.error is None:
        rec.spin_once(0.1)
    rec.stop_ns = min(rec.stop_ns, time.time_ns())
    # take what DDS received before the stop and still holds: until three polls in a row
    # bring nothing from before the stop (at most 2 s)
    deadline, idle = time.monotonic() + 2.0, 0
    while time.monotonic() < deadline and idle < 3:
        before = rec.received
        rec.spin_once(0.005)
        idle = 0 if rec.received != before else idle + 1
    for s in rec._subs:
        node.destroy_subscription(s)
    counts = rec.close()
    steptime.dump("recorder")
    secs = time.monotonic() - t0
    total = sum(counts.values())
    lines = [f"  {n}: {c}" for n, c in counts.items()]
    log.info(
        f"bag {rec.path}: {total} messages in {secs:.1f} s "
        f"({rec.received} received before the stop, {rec.late} after)\n" + "\n".join(lines)
    )
    status = EXIT_OK
    if rec.error is not None:
        log.error(f"recording stopped: {rec.error}")
        status = 1
    node.destroy_node()
    rclpy.try_shutdown()
    return status


def main(args=None) -> int:
    from dsgnav.msgcheck import ensure_messages

    ensure_messages("dsgnav-record")
    return run(args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())

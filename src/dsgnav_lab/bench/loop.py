"""`dsgnav bench loop`: the lockstep closed loop through ROS while recording.

Runs `dsgnav run`'s node graph (sim_node, dsg_node, policy_node and the recorder with the
default profile, so every sensor is rendered) for a few episodes and reads the bag back:

- `steps_per_s`: the steady-state lockstep rate, from the recorder's receive times of
  `episode/status`, step `WARMUP_STEPS` to the last step of each episode (the launch,
  discovery and each reset are left out); `wall_steps_per_s` is the whole run for scale;
- `dropped`: messages the publishers sent minus those in the bag. Every per-step message
  carries its step in its stamp, and the lockstep clock makes the stamps of a run
  `k * step_dt` for k = 0 .. sum(steps + 1) - 1 (each episode starts one step after the
  last stamp of the one before), so each per-step topic must hold exactly those stamps;
  per episode also one EpisodeInfo and one ground-truth DSG, and one ESDF slice per run.

Then (`ceiling`) the relay of the same traffic (`dsgnav_lab.bench.relay`: the same
publishes and takes of the loop's recorded bytes, no work): `ceiling_steps_per_s` and
`ratio_to_ceiling`. Both runs count their transport (`dsgnav.steptime`'s traffic counts,
the recorder's from its bag): `transport_per_step` and `ceiling_transport_per_step`, per
role, kind (publish, take) and topic the calls, those with CDR bytes (`raw`) and the bytes
per step, and `ceiling_transport_excess` lists what the relay did more of than the loop
(nothing, for an honest ceiling). The second reference is the work on the lockstep's
critical path, measured in the loop: `critical_path_ms_per_step`, the main-thread CPU per
step of sim_node's, dsg_node's and policy_node's phases other than `publish` (what the
relay does not do: simulating, rendering, observing, deciding, building and reading the
messages), its steps/s if that work ran back to back with free transport
(`critical_path_steps_per_s`), and `bound`: which of the two references is lower.
`cpu_ms_per_step` and `ceiling_cpu_ms_per_step` sum every process's CPU per step.
"""

from __future__ import annotations

import struct
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from dsgnav.steptime import ENV, TRANSPORT, read_breakdown, read_traffic
from policy_node.spec import PolicySpec, resolve_policy

WARMUP_STEPS = 10
# Every per-step stream of the default record profile; all lead with a std_msgs/Header.
PER_STEP_TOPICS = (
    "odom",
    "imu",
    "camera/color/image_raw",
    "camera/depth/image_raw",
    "camera/semantic/image_raw",
    "esdf/crop",
    "graph_observation",
    "command",
    "episode/status",
)
CRITICAL_PATH = ("sim_node", "dsg_node", "policy_node")
# breakdown entries that are not the nodes' own work: transport, executor, waiting, sums
NOT_WORK = ("publish", "other", "wait", "total", "process_cpu")


def header_stamp_ns(cdr: bytes) -> int:
    """The header stamp of a CDR message that starts with std_msgs/Header (no decoding:
    4 bytes of encapsulation, then int32 sec, uint32 nanosec, little endian)."""
    sec, nsec = struct.unpack_from("<iI", cdr, 4)
    return sec * 1_000_000_000 + nsec


def count_bag(bag: Path, steps: list[int], step_dt_s: float) -> dict[str, Any]:
    """Dropped messages and the steady-state rate of a recorded lockstep run."""
    from record_node.reader import read_raw

    dt = round(step_dt_s * 1e9)
    expected = {k * dt for k in range(sum(s + 1 for s in steps))}
    stamps: dict[str, set[int]] = defaultdict(set)
    counts: dict[str, int] = defaultdict(int)
    nbytes: dict[str, int] = defaultdict(int)
    status_times: list[tuple[int, int]] = []  # (stamp, receive time)
    for m in read_raw(bag):
        name = m.topic.lstrip("/")
        counts[name] += 1
        nbytes[name] += len(m.data)
        if name in PER_STEP_TOPICS or name in ("episode/info", "dsg/ground_truth"):
            stamp = header_stamp_ns(m.data)
            stamps[name].add(stamp)
            if name == "episode/status":
                status_times.append((stamp, m.log_time))
    dropped = {t: len(expected - stamps[t]) for t in PER_STEP_TOPICS}
    starts, k = set(), 0
    for s in steps:
        starts.add(k * dt)
        k += s + 1
    for t in ("episode/info", "dsg/ground_truth"):
        dropped[t] = len(starts - stamps[t])
    dropped["esdf/slice"] = max(0, 1 - counts["esdf/slice"])
    # steady state: per episode, status WARMUP_STEPS .. last, by the recorder's clock
    by_stamp = dict(status_times)
    n, secs, k = 0, 0.0, 0
    for s in steps:
        a, b = (k + min(WARMUP_STEPS, s - 1)) * dt, (k + s) * dt
        if a in by_stamp and b in by_stamp and b > a:
            n += (b - a) // dt
            secs += (by_stamp[b] - by_stamp[a]) / 1e9
        k += s + 1
    return {
        "dropped": sum(dropped.values()),
        "dropped_per_topic": {t: d for t, d in dropped.items() if d},
        "steady_steps": int(n),
        "steady_s": secs,
        "counts": dict(counts),
        "bytes": dict(nbytes),
    }


def recorder_traffic(c: dict[str, Any]) -> dict[str, dict[str, dict[str, int]]]:
    """The recorder's takes, from its bag (`count_bag`): every message raw, its bytes."""
    return {
        "take": {
            t: {"calls": n, "raw": n, "bytes": c["bytes"][t]}
            for t, n in sorted(c["counts"].items())
        }
    }


def per_step(traffic: dict[str, Any], steps: int) -> dict[str, Any]:
    """Transport counts (role, kind, topic: calls, raw, bytes) per lockstep step."""
    n = max(1, steps)
    return {
        role: {
            kind: {
                topic: {
                    "calls": round(v["calls"] / n, 4),
                    "raw": round(v["raw"] / n, 4),
                    "bytes": round(v["bytes"] / n, 1),
                }
                for topic, v in by_topic.items()
            }
            for kind, by_topic in kinds.items()
        }
        for role, kinds in traffic.items()
    }


def transport_excess(loop: dict[str, Any], relay: dict[str, Any]) -> list[str]:
    """What the relay did more of per step than the loop ("ROLE KIND TOPIC FIELD: relay >
    loop"), a publish or take the loop never did, and a topic taken or published in the
    other mode (bytes against messages); empty for an honest ceiling."""
    out = []
    for role, kinds in sorted(relay.items()):
        for kind in TRANSPORT:
            for topic, r in sorted(kinds.get(kind, {}).items()):
                base = loop.get(role, {}).get(kind, {}).get(topic)
                if base is None:
                    out.append(f"{role} {kind} {topic}: not in the loop")
                    continue
                for f in ("calls", "raw", "bytes"):
                    if r[f] > base[f]:
                        out.append(f"{role} {kind} {topic} {f}: {r[f]} > {base[f]}")
                if (r["raw"] > 0) != (base["raw"] > 0):
                    out.append(f"{role} {kind} {topic}: raw {r['raw']}, loop {base['raw']}")
    return out


def critical_path(breakdown: dict[str, dict[str, float]]) -> dict[str, float]:
    """Per role of the critical path, its work per step (ms of main-thread CPU in every
    phase but `publish`: what the relay does not do)."""
    return {
        role: round(sum(v for k, v in breakdown[role].items() if k not in NOT_WORK), 4)
        for role in CRITICAL_PATH
        if role in breakdown
    }


def _relay_spec(spec: Any, messages: Path, bag: Path, times: Path) -> Any:
    """`spec` with the relay's three roles in place of sim_node, dsg_node and policy_node
    (the same names, steps and step length; the same recorder, into `bag`)."""
    import dataclasses

    from dsgnav_lab.launch import NodeSpec
    from dsgnav_lab.node_graph import RunSpec
    from sim_node.sim import SimConfig

    relay_params = {
        "messages": str(messages),
        "max_steps": int(spec.extra_params["sim_node"]["max_steps"]),
        "step_dt_s": float(SimConfig().step_dt_s),
    }

    class RelaySpec(RunSpec):
        def node_specs(self) -> list[NodeSpec]:
            out = []
            for node in super().node_specs():
                if node.name in ("sim_node", "dsg_node", "policy_node"):
                    module = "dsgnav_lab.bench.relay"
                    node = NodeSpec(node.name, module, dict(relay_params), [node.name])
                out.append(node)
            return out

    fields = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}
    fields.update(record=bag, env={**spec.env, ENV: str(times)})
    return RelaySpec(**fields)


def _summed_cpu(breakdown: dict[str, dict[str, float]]) -> float:
    """Every process's CPU per step (all threads), summed: on a machine with fewer cores
    than processes, what a step costs."""
    return round(sum(parts["process_cpu"] for parts in breakdown.values()), 3)


def _rate(c: dict[str, Any]) -> float:
    return round(c["steady_steps"] / c["steady_s"], 1) if c["steady_s"] else 0.0


def run_bench_loop(
    policy: PolicySpec | str = "random",
    scene: str = "office-5",
    episodes: int = 3,
    steps: int = 400,
    seed: int = 0,
    out: str | None = None,
    logs: str | None = None,
    ceiling: bool = True,
) -> dict[str, Any]:
    """One recorded node-graph run, then (`ceiling`) the relay of the same traffic; the
    numbers of `dsgnav bench loop`, with each role's ms per step."""
    from tqdm import tqdm

    from dsgnav_lab.agents import observation_for
    from dsgnav_lab.bench.relay import pick_messages
    from dsgnav_lab.node_graph import RunSpec, run_node_graph
    from record_node.reader import read_raw
    from sim_node.sim import SimConfig

    if isinstance(policy, str):
        policy = resolve_policy(policy)
    obs = observation_for(policy, {})
    tmp = tempfile.TemporaryDirectory(prefix="dsgnav_bench_loop_")
    work = Path(tmp.name)
    bag = Path(out) if out else work / "bag"
    spec = RunSpec(
        policy=policy,
        scene=scene,
        episodes=episodes,
        seed=seed,
        observation=obs,
        record=bag,
        log_dir=Path(logs) if logs else None,
        extra_params={"sim_node": {"max_steps": steps}},
        env={ENV: str(work / "times")},
    )
    bar = tqdm(
        total=episodes * (2 if ceiling else 1), unit="episode", disable=not sys.stderr.isatty()
    )
    t0 = time.monotonic()
    try:
        records = run_node_graph(spec, on_episode=lambda r: bar.update())
        wall = time.monotonic() - t0
        ran = [len(r.actions) for r in records]
        dt = SimConfig().step_dt_s
        c = count_bag(bag, ran, dt)
        relay = None
        if ceiling:
            sizes = pick_messages(read_raw(bag), work / "messages", ran)
            rspec = _relay_spec(spec, work / "messages", work / "relay_bag", work / "relay_times")
            if rspec.log_dir is not None:
                rspec.log_dir = rspec.log_dir / "relay"
            relayed = run_node_graph(rspec, on_episode=lambda r: bar.update())
            relay_ran = [len(r.actions) for r in relayed]
            relay = count_bag(work / "relay_bag", relay_ran, dt)
    finally:
        bar.close()
    size = sum(f.stat().st_size for f in bag.glob("*.mcap"))
    rate = _rate(c)
    breakdown = read_breakdown(work / "times")
    transport = per_step(
        {**read_traffic(work / "times"), "recorder": recorder_traffic(c)}, sum(ran)
    )
    work_ms = critical_path(breakdown)
    path_ms = round(sum(work_ms.values()), 4)
    path_rate = round(1000.0 / path_ms, 1) if path_ms > 0 else 0.0
    result = {
        "bench": "loop",
        "policy": policy.text,
        "scene": scene,
        "episodes": episodes,
        "steps": sum(ran),
        "profile": "default",
        "steps_per_s": rate,
        "wall_steps_per_s": round(sum(ran) / wall, 1),
        "wall_s": round(wall, 1),
        "dropped": c["dropped"],
        "dropped_per_topic": c["dropped_per_topic"],
        "recorded": sum(c["counts"].values()),
        "bag_mb_per_episode": round(size / max(1, episodes) / 1e6, 2),
        "breakdown_ms_per_step": breakdown,
        "cpu_ms_per_step": _summed_cpu(breakdown),
        "transport_per_step": transport,
        "critical_path_ms_per_step": path_ms,
        "critical_path_ms_by_role": work_ms,
        "critical_path_steps_per_s": path_rate,
        "ratio_to_critical_path": round(rate / path_rate, 3) if path_rate else 0.0,
    }
    if relay is not None:
        ceil = _rate(relay)
        relay_breakdown = read_breakdown(work / "relay_times")
        relay_transport = per_step(
            {**read_traffic(work / "relay_times"), "recorder": recorder_traffic(relay)},
            sum(relay_ran),
        )
        result.update(
            ceiling_steps_per_s=ceil,
            ratio_to_ceiling=round(rate / ceil, 3) if ceil else 0.0,
            ceiling_dropped=relay["dropped"],
            ceiling_steps=sum(relay_ran),
            ceiling_message_bytes=sizes,
            ceiling_breakdown_ms_per_step=relay_breakdown,
            ceiling_cpu_ms_per_step=_summed_cpu(relay_breakdown),
            ceiling_transport_per_step=relay_transport,
            ceiling_transport_excess=transport_excess(transport, relay_transport),
            bound="transport" if ceil < path_rate else "work",
        )
    tmp.cleanup()
    return result

"""What a bag records about each topic: message definition, type hash, offered QoS, and
which `dsgnav.topics` entry a recorded name is.

A channel of a Jazzy bag names its type `pkg/msg/Type`, carries a `ros2msg` schema whose
text is the full .msg definition with every dependency appended (so any reader can build a
decoder without our packages), and in its metadata the RIHS01 type hash and the
publisher's offered QoS profiles as YAML. The definitions come from the installed
interface files (`share/<pkg>/msg/`, under the venv and AMENT_PREFIX_PATH), found and
parsed by `dsgnav.msgdef` (the one finder, which the lockstep's layouts also read).

A recorded topic name is fully qualified (`/ns/odom`); `dsgnav.topics` spells names
relative (`odom`), so `topic_matches` is the one rule between the two.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from typing import Any

import yaml

from dsgnav import msgdef
from dsgnav import topics as T
from record_node.bag import BagError

DELIMITER = "=" * 80

# rosbag2 writes "infinite" durations as this (sec, nsec) pair
_INFINITE = {"sec": 9223372036, "nsec": 854775807}


@dataclass
class TopicRecord:
    """One recorded topic: what metadata.yaml and `bag info` say about it."""

    name: str
    type: str
    qos: list[dict[str, Any]]
    count: int = 0
    channel_id: int = 0


# ---- message definitions ---------------------------------------------------------------


def normalize_type(type_name: str) -> str:
    """`pkg/Type` or `pkg/msg/Type` -> `pkg/msg/Type` (the rosbag2 spelling; the rule is
    `dsgnav.msgdef`'s, a bad name a BagError here)."""
    try:
        return msgdef.normalize_type(type_name)
    except msgdef.DefinitionError as e:
        raise BagError(str(e)) from None


@cache
def message_definition(type_name: str) -> str:
    """The full `ros2msg` text of a type: its .msg, then each dependency once, depth first."""
    root = normalize_type(type_name)
    seen: set[str] = set()
    parts: list[str] = []

    def visit(t: str) -> None:
        seen.add(t)
        text = msgdef.interface_file(t, ".msg").read_text()
        if t != root:
            parts.append(f"{DELIMITER}\nMSG: {t}\n{text.rstrip()}")
        else:
            parts.insert(0, text.rstrip())
        for dep in msgdef.dependencies(t.split("/")[0], text):
            if dep not in seen:
                visit(dep)

    try:
        visit(root)
    except msgdef.DefinitionError as e:  # not installed, or a .msg we cannot read
        raise BagError(str(e)) from None
    return "\n".join(parts) + "\n"


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash (as Jazzy advertises it), or '' if not installed."""
    t = normalize_type(type_name)
    try:
        data = json.loads(msgdef.interface_file(t, ".json").read_text())
    except ValueError:  # not installed (msgdef.DefinitionError), or not JSON
        return ""
    for h in data.get("type_hashes", []):
        if h.get("type_name") == t:
            return h.get("hash_string", "")
    return ""


# ---- QoS profiles ----------------------------------------------------------------------


def qos_profiles(spec: T.QosSpec) -> list[dict[str, Any]]:
    """rosbag2 v9 `offered_qos_profiles` for a QoS spec (one publisher)."""
    return [
        {
            "history": "keep_last",
            "depth": spec.depth,
            "reliability": "reliable" if spec.reliable else "best_effort",
            "durability": "transient_local" if spec.transient_local else "volatile",
            "deadline": dict(_INFINITE),
            "lifespan": dict(_INFINITE),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE),
            "avoid_ros_namespace_conventions": False,
        }
    ]


def spec_from_profiles(profiles: list[dict[str, Any]] | None) -> T.QosSpec | None:
    """A QosSpec back from recorded offered QoS profiles (the first publisher's)."""
    if not profiles:
        return None
    p = profiles[0]
    return T.QosSpec(
        "recorded",
        depth=max(1, int(p.get("depth", 10) or 10)),
        reliable=str(p.get("reliability", "reliable")) in ("reliable", "1"),
        transient_local=str(p.get("durability", "")) in ("transient_local", "1"),
    )


def channel_metadata(type_name: str, qos: list[dict[str, Any]]) -> dict[str, str]:
    """The metadata of a channel of `type_name` (rosbag2 `pkg/msg/Type` spelling): offered
    QoS as YAML and, where the type is installed, its type hash."""
    meta = {"offered_qos_profiles": yaml.safe_dump(qos, sort_keys=False).strip()}
    h = type_hash(type_name)
    if h:
        meta["topic_type_hash"] = h
    return meta


def channel_qos(metadata: dict[str, str]) -> list[dict[str, Any]]:
    """The offered QoS profiles back from a channel's metadata ([] when it has none)."""
    return yaml.safe_load(metadata.get("offered_qos_profiles", "") or "[]") or []


# ---- topic names -----------------------------------------------------------------------


def topic_matches(recorded: str, name: str) -> bool:
    """Whether a recorded topic name is `name`, with or without a namespace in front, a
    leading '/' or not on either side (`/robot1/odom` is `odom`, `/odom`, `robot1/odom`)."""
    bare = recorded.lstrip("/")
    want = name.lstrip("/")
    return bare == want or bare.endswith("/" + want)


def find_topic(name: str) -> T.Topic | None:
    """The topics.py entry for a recorded (possibly namespaced, absolute) topic name."""
    for t in T.ALL_TOPICS:
        if t.kind == "topic" and topic_matches(name, t.name):
            return t
    return None

"""One module owns topic names, QoS and frames; the README shows its table."""

from __future__ import annotations

from pathlib import Path

from dsgnav import topics

REPO = Path(__file__).resolve().parents[1]


def test_readme_topic_table_is_current():
    """The README's topic table is exactly the one generated from dsgnav.topics."""
    assert topics.markdown_table() in (REPO / "README.md").read_text()


def test_topic_names_unique_and_typed():
    """Each topic name appears once and names a package/msg|srv/Type type."""
    names = [t.name for t in topics.ALL_TOPICS]
    assert len(names) == len(set(names))
    for t in topics.ALL_TOPICS:
        pkg, kind, typ = t.type.split("/")
        assert kind == ("srv" if t.kind == "service" else "msg") and typ[0].isupper()


def test_qos_profiles_build():
    """Latched topics are transient local; Hydra's is volatile so it matches Hydra's publisher."""
    from rclpy.qos import DurabilityPolicy

    assert topics.qos(topics.LATCHED_QOS).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert topics.qos(topics.HYDRA_DSG.qos).durability == DurabilityPolicy.VOLATILE
    assert topics.GT_DSG.qos.transient_local and topics.EPISODE_INFO.qos.transient_local

"""The Fast DDS profile of the recording layer: valid XML, a big SHM segment, user wins."""

from __future__ import annotations

import xml.etree.ElementTree as ET


def test_profile_is_valid_xml_with_a_large_shm_segment():
    """The profile parses, declares SHM + UDPv4 and a segment >= 16 MiB."""
    from dsgnav.dds import profile_path

    root = ET.parse(profile_path()).getroot()
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    kinds = [t.text for t in root.iterfind(".//f:transport_descriptor/f:type", ns)]
    assert kinds == ["SHM", "UDPv4"]
    assert int(root.find(".//f:segment_size", ns).text) >= 16 << 20


def test_profile_env_keeps_a_profile_the_user_set(tmp_path):
    """A user's FASTRTPS_DEFAULT_PROFILES_FILE is never overridden; otherwise ours is set."""
    from dsgnav.dds import ENV, profile_env, profile_path

    assert profile_env({})[ENV] == str(profile_path())
    mine = str(tmp_path / "mine.xml")
    assert profile_env({ENV: mine})[ENV] == mine

"""The Fast DDS profile the node graph's processes run with (shared-memory segment size).

Fast DDS gives every participant a 512 KiB shared-memory segment by default. At the
default record profile (~23 MB/s of images, graphs and DSG snapshots at 100 steps/s) that
segment fills whenever a reader is a little slow, the transport drops the sample, and the
reliable protocol only repairs it at the next heartbeat (seconds later): by then a
KEEP_LAST writer (depth 100 per step topic, 1 for latched topics) has overwritten it and
the recording misses a message. Measured with `dsgnav bench record` (2 x 400 steps at
100 steps/s): drops in about half the runs with the default, none with a 32 MiB segment.

`ensure_profile()` points FASTRTPS_DEFAULT_PROFILES_FILE at this profile unless the user
set one; it must run before `rclpy.init`. `profile_env()` is the same for child
processes (launchers, tests). Nothing here imports rclpy.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
SHM_SEGMENT_BYTES = 32 << 20

PROFILE_XML = f"""<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>dsgnav_shm</transport_id>
      <type>SHM</type>
      <segment_size>{SHM_SEGMENT_BYTES}</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>dsgnav_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="dsgnav_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>dsgnav_shm</transport_id>
        <transport_id>dsgnav_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""


def profile_path() -> Path:
    """The profile written to a per-user temp file (rewritten only when it changed)."""
    path = Path(tempfile.gettempdir()) / f"dsgnav-fastdds-{os.getuid()}.xml"
    if not path.is_file() or path.read_text() != PROFILE_XML:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(PROFILE_XML)
        tmp.replace(path)
    return path


def profile_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """A copy of `env` (default os.environ) with the profile set, unless one is set."""
    out = dict(os.environ if env is None else env)
    out.setdefault(ENV, str(profile_path()))
    return out


def ensure_profile() -> None:
    """Use the dsgnav profile in this process (call before rclpy.init)."""
    if ENV not in os.environ:
        os.environ[ENV] = str(profile_path())

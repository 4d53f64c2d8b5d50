"""Missing or stale message packages give one line and a non-zero exit, no traceback."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
ENTRY_POINTS = ("dsgnav", "dsgnav-sim", "dsgnav-dsg", "dsgnav-policy", "dsgnav-record")


def _run(exe: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BIN / exe), "--help"],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.parametrize("exe", ENTRY_POINTS)
def test_stale_messages_are_refused(exe, tmp_path):
    """A msgs/ tree edited after the last build makes every entry point say: run scripts/setup."""
    stale = tmp_path / "msgs"
    shutil.copytree(REPO / "msgs", stale)
    f = stale / "dsgnav_msgs" / "msg" / "EpisodeStatus.msg"
    f.write_text(f.read_text() + "float32 new_field\n")
    r = _run(exe, {"DSGNAV_MSGS_DIR": str(stale)})
    assert r.returncode == 3, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "scripts/setup" in lines[0] and "older than" in lines[0], r.stderr
    assert "Traceback" not in r.stderr + r.stdout


@pytest.mark.parametrize("exe", ENTRY_POINTS)
def test_missing_messages_are_refused(exe, tmp_path):
    """Message packages that cannot be imported make every entry point say: run scripts/setup."""
    shadow = tmp_path / "dsgnav_msgs"
    shadow.mkdir()
    (shadow / "__init__.py").write_text("")  # a package without its generated msg module
    r = _run(exe, {"PYTHONPATH": str(tmp_path)})
    assert r.returncode == 3, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "not built" in lines[0] and "scripts/setup" in lines[0], r.stderr


def test_fresh_messages_pass():
    """With the built packages matching msgs/, the check is silent."""
    from dsgnav.msgcheck import problem

    assert problem() is None

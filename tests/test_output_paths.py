"""`dsgnav.files`' one rule for output paths: checks, atomic replace, claimed run folders.

The commands' cases are in tests/test_faults.py (issue 29); these pin the helper itself,
with real files and real processes holding the claims."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from dsgnav.files import (
    OutputPathError,
    check_output_dir,
    check_output_file,
    claim_dir,
    create_new_dir,
    replacing,
)

HOLD = (
    "import sys, time\nfrom dsgnav.files import claim_dir\nc = claim_dir(sys.argv[1])\n"
    "print('held', flush=True)\ntime.sleep(600)\n"
)


def hold(path: Path) -> subprocess.Popen:
    """Another process holding the claim of `path` (until it is killed)."""
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(path)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline() == "held\n"
    return p


def test_a_claim_is_exclusive_and_dies_with_its_holder(tmp_path):
    """A second claimant gets one line; SIGKILL of the holder frees the folder (the
    kernel drops the lock), and nothing was written into it for the claim."""
    run = tmp_path / "runs" / "a"
    holder = hold(run)
    try:
        with pytest.raises(OutputPathError, match="in use by another dsgnav command"):
            claim_dir(run)
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    with claim_dir(run) as c:
        assert not c.created and list(run.iterdir()) == []


def test_a_failed_start_takes_back_what_it_wrote_and_only_that(tmp_path):
    """rollback: a folder the claim made goes (its empty parents too); in a folder that
    was there, replaced files come back, new ones go, and everything else stays."""
    new = tmp_path / "a" / "b" / "run"
    with claim_dir(new) as c:
        assert c.created
        c.track("config.yaml", "tb")
        (new / "config.yaml").write_text("x")
        (new / "tb").mkdir()
        (new / "tb" / "events").write_text("e")
        c.rollback()
    assert list(tmp_path.iterdir()) == []

    old = tmp_path / "old"
    (old / "tb").mkdir(parents=True)
    (old / "tb" / "events.1").write_text("old events")
    (old / "config.yaml").write_text("old config")
    (old / "notes.txt").write_text("mine")
    with claim_dir(old) as c:
        c.track("config.yaml", "tb", "train_log.csv")
        (old / "config.yaml").write_text("new config")
        (old / "train_log.csv").write_text("rows")
        (old / "tb" / "events.2").write_text("new events")
        (old / "later.txt").write_text("not the start's")
        c.rollback()
    files = {str(p.relative_to(old)): p.read_text() for p in old.rglob("*") if p.is_file()}
    assert files == {
        "config.yaml": "old config",
        "notes.txt": "mine",
        "later.txt": "not the start's",
        "tb/events.1": "old events",
    }


def test_a_rollback_after_a_commit_keeps_the_run(tmp_path):
    run = tmp_path / "run"
    with claim_dir(run) as c:
        c.track("config.yaml")
        (run / "config.yaml").write_text("x")
        c.commit()
        c.rollback()
    assert (run / "config.yaml").read_text() == "x"


def test_a_new_directory_is_made_by_one_only(tmp_path):
    bag = tmp_path / "deep" / "bag"
    create_new_dir(bag)
    with pytest.raises(OutputPathError, match="already exists"):
        create_new_dir(bag)
    with pytest.raises(OutputPathError, match="exists"):
        check_output_dir(bag, what="--record", new=True)


@pytest.mark.parametrize(
    ("make", "check", "needle"),
    [
        (lambda t: t / "f" / "x.json", check_output_file, "f is a file, not a directory"),
        (lambda t: t, check_output_file, "is a directory; give a file name"),
        (lambda t: t / "f", check_output_dir, "is a file, not a directory"),
        (lambda t: t / "bag" / "x.npz", check_output_file, "is inside"),
        (lambda t: t / "bag" / "sub", check_output_dir, "is inside"),
        (lambda t: t / "link.mcap", check_output_file, "an input of this command"),
    ],
)
def test_checks_name_the_flag_the_path_and_the_fix(tmp_path, make, check, needle):
    (tmp_path / "f").write_text("x")
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "bag_0.mcap").write_bytes(b"mcap")
    os.link(tmp_path / "bag" / "bag_0.mcap", tmp_path / "link.mcap")  # the same file
    inputs = [tmp_path / "bag", tmp_path / "bag" / "bag_0.mcap"]
    with pytest.raises(OutputPathError) as e:
        check(make(tmp_path), inputs, what="--flag")
    msg = str(e.value)
    assert msg.startswith("--flag: ") and needle in msg and "\n" not in msg, msg
    assert check_output_file(tmp_path / "new" / "x.json", inputs) == tmp_path / "new" / "x.json"


def test_replacing_renames_a_complete_file_over_the_old_one(tmp_path):
    out = tmp_path / "fig.png"
    out.write_bytes(b"old")
    os.link(out, tmp_path / "held.png")
    with pytest.raises(RuntimeError), replacing(out) as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        tmp.write_bytes(b"half")
        raise RuntimeError("the figure failed")
    assert out.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == [
        "fig.png",
        "held.png",
    ]
    with replacing(out) as tmp:
        tmp.write_bytes(b"new")
    assert out.read_bytes() == b"new" and (tmp_path / "held.png").read_bytes() == b"old"

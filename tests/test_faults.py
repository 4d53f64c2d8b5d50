"""Fault injection: what a user can type or point at, and processes killed by pid.

Every case runs the real entry points in their own processes against files this module
breaks on purpose (garbage metadata, random bytes instead of an MCAP, truncated bags,
NaN positions, wrong-shape checkpoints) and checks the answer: one error line and exit
status 2 for bad input, never a traceback; nothing the user had is destroyed or
overwritten; a node that dies is named with its last error line; two simulator runs at
once are isolated. The multi-minute cases (whole episodes through the node graph) are
marked slow.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

BIN = Path(sys.executable).parent
DSGNAV = str(BIN / "dsgnav")
REPO = Path(__file__).resolve().parents[1]
HYDRA = REPO.parent / "shared" / "data" / "hydra" / "apartment_dsg.json"


def dsgnav(*args: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [DSGNAV, *map(str, args)], capture_output=True, text=True, timeout=timeout, **kw
    )


def cli(capsys, *args: object) -> subprocess.CompletedProcess:
    """`dsgnav ARGS` in this process (the same `main()` as the entry point; an exception
    escaping it would fail the test): its status and output."""
    from dsgnav_lab.cli import main

    capsys.readouterr()
    rc = main([str(a) for a in args])  # argparse's exits too are main()'s return (one line)
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(args, rc, out, err)


def one_error_line(r: subprocess.CompletedProcess, *needles: str, rc: int = 2) -> str:
    """The run failed with status `rc` and one `dsgnav: error:` line naming the needles."""
    assert r.returncode == rc, (r.returncode, r.stdout[-500:], r.stderr[-2000:])
    assert "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "error" in ln.lower()]
    assert len(lines) == 1, r.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


# ---- bags made by the test ----------------------------------------------------------------


def _odometry(x: float, y: float, stamp_ns: int):
    from nav_msgs.msg import Odometry

    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    m.pose.pose.orientation.w = 1.0
    return m


def write_bag(path: Path, n: int = 300, flush_every: int = 50) -> int:
    """A complete bag of `n` odometry messages in several chunks; returns n."""
    from rclpy.serialization import serialize_message

    from dsgnav import topics as T
    from record_node.definitions import qos_profiles
    from record_node.writer import BagWriter

    w = BagWriter(path)
    w.add_topic("/odom", T.ODOM.type, qos_profiles(T.ODOM.qos))
    for i in range(n):
        t = 10**9 + i * 10**7
        w.write("/odom", serialize_message(_odometry(0.01 * i, 0.0, t)), t)
        if (i + 1) % flush_every == 0:
            w.flush()
    w.close()
    return n


def episode_bag(path: Path, path_length: float) -> None:
    """One 3-step episode: odometry on a straight line (2 m of segments), the simulator's
    path length `path_length` in the statuses."""
    from dsgnav_msgs.msg import EpisodeInfo, EpisodeStatus
    from rclpy.serialization import serialize_message

    from dsgnav import topics as T
    from record_node.definitions import qos_profiles
    from record_node.writer import BagWriter

    w = BagWriter(path)
    for t in (T.ODOM, T.EPISODE_INFO, T.EPISODE_STATUS):
        w.add_topic("/" + t.name, t.type, qos_profiles(t.qos))
    t0 = 10**9
    info = EpisodeInfo(episode_id=1, scene_name="office-5", generator_version=2, seed=5)
    info.header.stamp.sec = 1
    info.collection_radius = 2.0
    info.target_positions = [50.0, 50.0, 0.0]
    w.write("/episode/info", serialize_message(info), t0)
    for step in range(4):
        t = t0 + step * 5 * 10**8
        w.write("/odom", serialize_message(_odometry(min(step, 2) * 1.0, 0.0, t)), t)
        s = EpisodeStatus(episode_id=1, step=step, done=step == 3, targets_total=1)
        s.header.stamp.sec, s.header.stamp.nanosec = divmod(t, 10**9)
        s.path_length = path_length * step / 3
        w.write("/episode/status", serialize_message(s), t + 1)
    w.close()


def kill_recording(bag: Path) -> bytes:
    """What SIGKILL leaves: no metadata.yaml, the MCAP cut in the middle of its last chunk."""
    from record_node.reader import read_summary

    f = next(bag.glob("*.mcap"))
    last = max(c.chunk_start_offset for c in read_summary(bag).chunk_indexes)
    data = f.read_bytes()
    (bag / "metadata.yaml").unlink()
    f.write_bytes(data[: last + 40])
    return f.read_bytes()


# ---- item 4: one line, never a traceback ---------------------------------------------------


@pytest.fixture
def garbage_bag(tmp_path) -> Path:
    bag = tmp_path / "garbage"
    bag.mkdir()
    (bag / "metadata.yaml").write_bytes(b"\xff\xfe\x00 not yaml \x80\x81")
    (bag / "garbage_0.mcap").write_bytes(b"")
    return bag


@pytest.mark.parametrize(
    "command",
    [
        ("replay", "{bag}"),
        ("dataset", "{bag}", "--out", "{tmp}/d.npz", "--quiet"),
        ("plot", "trajectory", "{bag}", "--out", "{tmp}/t.png"),
        ("bag", "info", "{bag}"),
    ],
)
def test_garbage_metadata_is_one_line(garbage_bag, tmp_path, command, capsys):
    """Before: replay, dataset and plot trajectory raised UnicodeDecodeError."""
    args = [a.format(bag=garbage_bag, tmp=tmp_path) for a in command]
    one_error_line(cli(capsys, *args), "metadata.yaml", "not a rosbag2 metadata file")


def test_closed_pipe_is_quiet(tmp_path):
    """`dsgnav bag info --json | head -c 100`: no BrokenPipeError, status 141 (SIGPIPE).
    The reader is gone before the first write (a small output would otherwise fit the
    pipe's buffer, and whether head had closed it yet would be a race)."""
    write_bag(tmp_path / "bag", n=3000, flush_every=500)
    proc = subprocess.Popen(
        [str(DSGNAV), "bag", "info", "--json", str(tmp_path / "bag")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141, err
    assert err == "", err


def _checkpoint(path: Path, **model: object) -> Path:
    import torch

    from dsg_node.observation import ObservationConfig
    from policy_node.model import GraphPolicy, ModelConfig
    from policy_node.policies import save_checkpoint

    torch.manual_seed(0)
    save_checkpoint(path, GraphPolicy(ModelConfig(**model)), ObservationConfig())
    return path


def test_wrong_shape_checkpoint_is_one_line(tmp_path, capsys):
    """Before: torch's multi-line list of every mismatched tensor."""
    import torch

    from policy_node.policies import CheckpointError, load_checkpoint

    ck = _checkpoint(tmp_path / "ck.pt")
    raw = torch.load(ck, weights_only=True)
    raw["model_state"] = {k: torch.zeros(3, 5) for k in raw["model_state"]}
    torch.save(raw, ck)
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(ck)
    assert "\n" not in str(e.value) and "size mismatch" in str(e.value), str(e.value)
    assert "more)" in str(e.value)
    r = cli(capsys, "eval", "--policy", ck, "--scenes", "office-5", "--episodes", "1")
    one_error_line(r, "size mismatch")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--steps", "0"), "--steps: must be in [1, 10^10], got 0"),
        (("--steps", "-5"), "--steps: must be in [1, 10^10], got -5"),
        (("--num-envs", "0"), "--num-envs: must be in [1, 1024], got 0"),
        (("CONFIG:ppo:\n  num_envs: 0\n",), "ppo.num_envs: must be in [1, 1024], got 0"),
        (("CONFIG:ppo:\n  total_steps: 0\n",), "ppo.total_steps: must be in [1, 10^10], got 0"),
        (("--init", "GARBAGE"), "--init: "),
    ],
)
def test_train_bad_numbers_and_checkpoints(tmp_path, args, needle, capsys):
    """Before: 0 / negative steps trained one update silently, num_envs 0 raised
    ZeroDivisionError, a garbage --init raised CheckpointError with a traceback."""
    config = "default"
    argv: list[str] = []
    for a in args:
        if a.startswith("CONFIG:"):
            config = str(tmp_path / "c.yaml")
            Path(config).write_text(a[len("CONFIG:") :])
        elif a == "GARBAGE":
            (tmp_path / "bad.pt").write_bytes(b"garbage, not a checkpoint")
            argv.append(str(tmp_path / "bad.pt"))
        else:
            argv.append(a)
    r = cli(capsys, "train", config, "--out", tmp_path / "run", "--quiet", *argv)
    one_error_line(r, needle)
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_eval_refuses_a_missing_action_layer_and_bad_numbers(tmp_path, capsys):
    """Before: `--no-action-layer` with an action-node GCN failed deep in the model with a
    ValueError traceback; a negative noise SD ran as if it were 0."""
    ck = _checkpoint(tmp_path / "ck.pt")
    base = ("eval", "--scenes", "office-5", "--episodes", "1", "--quiet")
    r = cli(capsys, *base, "--policy", ck, "--no-action-layer")
    assert "trained with the action layer" in one_error_line(r, "--no-action-layer")
    for flag, value, needle in (
        ("--position-noise-sd", "-1", ">= 0"),
        ("--max-range", "-2", ">= 0"),
        ("--reveal-fov-deg", "0", "(0, 360]"),
    ):
        one_error_line(cli(capsys, *base, "--policy", "random", flag, value), flag, needle)


# ---- item 3: nothing lost, nothing overwritten ----------------------------------------------


def test_recover_refuses_what_is_not_mcap(tmp_path, capsys):
    """Before: random bytes were 'recovered' into an empty bag over the original."""
    bag = tmp_path / "bag"
    bag.mkdir()
    junk = np.random.default_rng(0).bytes(5000)
    (bag / "bag_0.mcap").write_bytes(junk)
    one_error_line(cli(capsys, "bag", "recover", bag), "not an MCAP file", "untouched")
    assert (bag / "bag_0.mcap").read_bytes() == junk
    assert sorted(p.name for p in bag.iterdir()) == ["bag_0.mcap"]


def test_recover_keeps_the_original_and_counts(tmp_path, capsys):
    """A killed recording: the recovered bag in place, the truncated original beside it
    byte for byte, and the count of messages kept of those read."""
    bag = tmp_path / "bag"
    write_bag(bag, n=300, flush_every=50)
    original = kill_recording(bag)
    r = dsgnav("bag", "recover", bag, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "recovered 250 of 250 messages read" in r.stdout, r.stdout
    assert "original kept as" in r.stdout
    assert (bag / "bag_0.mcap.truncated").read_bytes() == original
    info = json.loads(cli(capsys, "bag", "info", "--json", bag).stdout)
    assert info["message_count"] == 250
    again = cli(capsys, "bag", "recover", bag)  # a complete bag is left alone
    assert again.returncode == 0 and "nothing to recover" in again.stdout
    assert (bag / "bag_0.mcap.truncated").read_bytes() == original


def test_train_out_refuses_an_existing_run(tmp_path, capsys):
    """Before: `train --out DIR` trained over a finished run without a word. --resume
    still reaches the run (here: its garbage checkpoint, one line)."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text("{}\n")
    (run / "checkpoint.pt").write_bytes(b"garbage")
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    one_error_line(cli(capsys, "train", "default", "--out", run), "already holds a run")
    r = cli(capsys, "train", "default", "--out", run, "--resume", "--force")
    one_error_line(r, "exclude each other")
    r = cli(capsys, "train", "default", "--out", run, "--resume", "--quiet")
    assert r.returncode == 2 and "already holds" not in r.stderr and "Traceback" not in r.stderr
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


def test_checkpoints_and_datasets_get_the_umask_mode(tmp_path):
    """Before: mkstemp's 0600 went through the rename (other outputs are 0644 here)."""
    from types import SimpleNamespace

    from dsgnav_lab.offline import save_dataset

    old = os.umask(0o022)
    try:
        ck = _checkpoint(tmp_path / "ck.pt")
        ds = save_dataset(SimpleNamespace(arrays={"x": np.arange(3)}), tmp_path / "d.npz")
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
    finally:
        os.umask(old)
    modes = {p.name: p.stat().st_mode & 0o777 for p in (ck, ds, plain)}
    assert set(modes.values()) == {0o644}, modes


# ---- item 5: small things --------------------------------------------------------------------


def test_eval_help_says_95_percent(capsys):
    r = cli(capsys, "eval", "--help")
    assert r.returncode == 0 and "95%%" not in r.stdout and "95% bootstrap" in r.stdout


def test_trajectory_title_uses_the_simulators_path_length(tmp_path):
    """Before: the title summed odometry segments (2 m here) against the table's metric."""
    from dsgnav_lab.figures.trajectory import panel_title, read_trajectories

    episode_bag(tmp_path / "bag", path_length=2.6)
    (tr,) = read_trajectories(tmp_path / "bag")
    assert tr.path_length_m == pytest.approx(2.6)
    assert panel_title(tr).endswith(", 3 steps, 2.6 m"), panel_title(tr)


# ---- item 1: isolated runs (domain locks; processes killed by pid) ---------------------------


def test_domain_locks_are_exclusive_and_die_with_their_holder(tmp_path, monkeypatch):
    """Two runs never share a domain; a SIGKILLed holder frees its domain at once."""
    from dsgnav_lab.domains import DomainBusy, acquire_domain

    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    monkeypatch.setenv("ROS_DOMAIN_ID", "101")
    a, b = acquire_domain(), acquire_domain()
    assert a.domain_id != b.domain_id and 101 not in (a.domain_id, b.domain_id)
    with pytest.raises(DomainBusy, match=f"pid {os.getpid()}"):
        acquire_domain(a.domain_id)
    a.release()
    acquire_domain(a.domain_id).release()
    b.release()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from dsgnav_lab.domains import acquire_domain; import time; "
            "print(acquire_domain(77).domain_id, flush=True); time.sleep(600)",
        ],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "XDG_RUNTIME_DIR": str(tmp_path)},
    )
    try:
        assert holder.stdout.readline().strip() == "77"
        with pytest.raises(DomainBusy, match=f"pid {holder.pid}"):
            acquire_domain(77)
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(10)
        acquire_domain(77).release()
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()


def test_explicit_domain_held_by_another_run_is_refused(tmp_path, monkeypatch, capsys):
    """`dsgnav run --domain-id N` while another run holds N: one line, no node started."""
    from dsgnav_lab.domains import acquire_domain

    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    with acquire_domain(88):
        r = cli(capsys, "run", "--policy", "random", "--domain-id", "88")
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert f"ROS domain 88 is held by another dsgnav run (pid {os.getpid()})" in r.stderr
    one_error_line(cli(capsys, "run", "--policy", "random", "--domain-id", "300"), "0..232")
    one_error_line(cli(capsys, "replay", tmp_path, "--domain-id", "x"), "not an integer")


# ---- item 2: fail fast, with the reason ------------------------------------------------------


def _broken_graphs(tmp_path: Path) -> dict[str, Path]:
    """The apartment graph broken five ways, plus bytes that are not JSON."""
    import copy

    data = json.loads(HYDRA.read_text())
    first = data["nodes"][0]["id"]
    out: dict[str, dict] = {}
    d = copy.deepcopy(data)
    d["nodes"][0]["attributes"]["position"] = [float("nan"), 0.0, 0.0]
    out["non-finite position"] = d
    d = copy.deepcopy(data)
    del d["nodes"][0]["attributes"]["position"]
    out["has no position"] = d
    d = copy.deepcopy(data)
    d["edges"].append({"info": {"type": "EdgeAttributes"}, "source": 123, "target": first})
    out["not in the graph"] = d
    d = copy.deepcopy(data)
    d["nodes"] = [n for n in d["nodes"] if n["layer"] != 3]
    ids = {n["id"] for n in d["nodes"]}
    d["edges"] = [e for e in d["edges"] if e["source"] in ids and e["target"] in ids]
    out["no places"] = d
    d = copy.deepcopy(data)
    for n in d["nodes"]:
        n["layer"] = 7
    d["layer_ids"] = [7]
    out["none the observation uses"] = d
    paths = {}
    for i, (needle, graph) in enumerate(out.items()):
        paths[needle] = tmp_path / f"g{i}.json"
        paths[needle].write_text(json.dumps(graph))
    paths["not a JSON scene graph"] = tmp_path / "garbage.json"
    paths["not a JSON scene graph"].write_bytes(b"\xff\xfe garbage")
    return paths


def test_bad_inputs_fail_before_any_node(tmp_path, capsys):
    """DSG files, sensors, record profile and record path: checked before a node starts
    (before: a node died later with 'X died (exit status 2)', or a run hung)."""
    if not HYDRA.is_file():
        pytest.skip(f"{HYDRA} not present")
    for needle, path in _broken_graphs(tmp_path).items():
        r = cli(capsys, "run", "--dsg-source", f"file:{path}", "--policy", "random")
        one_error_line(r, "--dsg-source", needle)
    run = ("run", "--policy", "random")
    (tmp_path / "file").write_text("")
    for args, needle in (
        (("--sensors", "rgb,lidar"), "'lidar'"),
        (("--record", tmp_path / "b", "--record-profile", "nope"), "--record-profile"),
        (("--record", tmp_path / "file" / "bag"), "is a file"),
        (("--record", "/proc/dsgnav/bag"), "cannot write"),
        (("--duration", "5"), "--duration"),
        (("--dsg-source", f"file:{HYDRA}", "--duration", "-1"), "--duration: must be > 0"),
    ):
        one_error_line(cli(capsys, *run, *args), needle)


def test_launcher_names_the_last_error_line_of_a_dead_node(tmp_path):
    """A node that dies at start-up: NodeDied carries its error line even without --logs."""
    from dsgnav_lab.launch import Launch, NodeDied, NodeSpec, last_error_line

    assert last_error_line("Traceback (most recent call last):\n  File x\nValueError: bad\n") == (
        "ValueError: bad"
    )
    launch = Launch([NodeSpec("dsg_node", "dsg_node.node", {"source": "bogus"})])
    launch.start()
    try:
        deadline = time.monotonic() + 60
        err = None
        while err is None and time.monotonic() < deadline:
            try:
                launch.check()
            except NodeDied as e:
                err = e
            time.sleep(0.1)
    finally:
        launch.stop()
    assert err is not None and err.returncode == 2
    assert str(err).endswith(
        "died (exit status 2): dsgnav-dsg: error: source: 'bogus' is not reveal, hydra or file:PATH"
    ), str(err)


@pytest.mark.ros
def test_node_entry_point_joins_the_domain_it_is_given():
    """`dsgnav-dsg --domain-id N`: its publishers are in domain N, not the environment's."""
    import rclpy
    from rclpy.context import Context

    if not HYDRA.is_file():
        pytest.skip(f"{HYDRA} not present")
    from dsgnav_lab.domains import acquire_domain

    here = int(os.environ["ROS_DOMAIN_ID"])
    lock = acquire_domain()  # a domain no dsgnav run on this machine is using
    other = lock.domain_id
    node_proc = subprocess.Popen(
        [
            str(BIN / "dsgnav-dsg"),
            "--domain-id",
            str(other),
            "--ros-args",
            "-p",
            f"source:=file:{HYDRA}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    contexts = {d: Context() for d in (here, other)}
    nodes = {}
    try:
        for d, ctx in contexts.items():
            rclpy.init(context=ctx, domain_id=d)
            nodes[d] = rclpy.create_node(f"probe_{d}", context=ctx)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if nodes[other].count_publishers("/graph_observation") >= 1:
                break
            time.sleep(0.2)
        assert nodes[other].count_publishers("/graph_observation") == 1
        assert nodes[here].count_publishers("/graph_observation") == 0
    finally:
        os.kill(node_proc.pid, signal.SIGINT)
        node_proc.wait(30)
        for d, ctx in contexts.items():
            if d in nodes:
                nodes[d].destroy_node()
            rclpy.try_shutdown(context=ctx)
        lock.release()


def test_first_train_says_what_it_waits_for(tmp_path, capsys):
    """Before: the bar sat at 0 steps for ~24 s with no word; now a note comes first."""
    (tmp_path / "bad.pt").write_bytes(b"garbage")
    r = cli(capsys, "train", "default", "--out", tmp_path / "run", "--init", tmp_path / "bad.pt")
    one_error_line(r, "--init")
    assert "building 8 environments" in r.stderr and "numba kernels" in r.stderr


def test_node_entry_point_domain_id_is_checked():
    r = subprocess.run(
        [str(BIN / "dsgnav-dsg"), "--domain-id", "999"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and r.stderr.strip() == (
        "dsgnav-dsg: error: --domain-id: 999 is not a ROS domain id (0..232)"
    ), r.stderr


@pytest.mark.ros
def test_real_source_without_odometry_says_what_it_waits_for(tmp_path):
    """Before: `{"graph_observations": 0, "commands": 0}` and exit 0, after silence. Now
    a line every few seconds naming the odometry topic, dsg_node logs the same, exit 1."""
    if not HYDRA.is_file():
        pytest.skip(f"{HYDRA} not present")
    r = dsgnav(
        "run",
        "--dsg-source",
        f"file:{HYDRA}",
        "--policy",
        "explorer",
        "--odom-topic",
        "/robot7/odom",
        "--duration",
        "12",
        "--logs",
        tmp_path,
        timeout=120,
    )
    assert r.returncode == 1, r.stderr
    assert "dsg_node waits for odometry on /robot7/odom (none received)" in r.stderr
    assert "ended with no graph observation" in r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["graph_observations"] == 0
    assert "waiting for odometry on /robot7/odom" in (tmp_path / "dsg_node.log").read_text()


# ---- the node graph: killed and terminated launchers, concurrent runs (slow) -------------


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return stat[0] != "Z"


@pytest.mark.ros
@pytest.mark.slow
def test_sigterm_to_the_launcher_is_quiet_and_completes_the_bag(tmp_path):
    """Before: SIGTERM killed the launcher (-15) without its stop. Now: exit 143, one line,
    every node gone, the bag complete (readable without recovery)."""
    bag = tmp_path / "bag"
    proc = subprocess.Popen(
        [
            DSGNAV,
            "run",
            "--policy",
            "random",
            "--scene",
            "office-1",
            "--episodes",
            "20",
            "--record",
            str(bag),
            "--record-profile",
            "training",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = ""
        deadline = time.monotonic() + 180
        while "step 100" not in line and time.monotonic() < deadline:
            line = proc.stderr.readline()
            assert line or proc.poll() is None, "launcher exited"
        assert "step 100" in line, "no progress line"
        kids = _children(proc.pid)
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(90)
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 143, err
    assert "terminated; stopped every node" in err and "Traceback" not in err, err
    time.sleep(0.5)
    assert not [p for p in kids if _alive(p)]
    info = json.loads(dsgnav("bag", "info", "--json", bag).stdout)
    assert info["message_count"] > 100


@pytest.mark.ros
@pytest.mark.slow
def test_two_simulator_runs_at_once_match_a_run_alone(tmp_path):
    """Before: the second run's reset reached the first run's simulator; one run hung 60 s
    and failed with "no status". Now each takes a domain of its own."""
    args = ["run", "--policy", "random", "--scene", "office-1", "--episodes", "1", "--seed", "4"]

    def start(name: str) -> subprocess.Popen:
        return subprocess.Popen(
            [DSGNAV, *args, "--json", str(tmp_path / f"{name}.json")],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )

    both = [start("a"), start("b")]
    errs = [p.communicate(timeout=400)[1] for p in both]
    assert [p.returncode for p in both] == [0, 0], errs
    alone = start("alone")
    err = alone.communicate(timeout=400)[1]
    assert alone.returncode == 0, err
    eps = {n: json.loads((tmp_path / f"{n}.json").read_text())["episodes"] for n in "ab"}
    ref = json.loads((tmp_path / "alone.json").read_text())["episodes"]
    for n in "ab":
        assert [e["actions"] for e in eps[n]] == [e["actions"] for e in ref]
        assert [e["metrics"] for e in eps[n]] == [e["metrics"] for e in ref]


@pytest.mark.ros
@pytest.mark.slow
def test_killed_recorder_bag_recovers_with_the_original_kept(tmp_path):
    """SIGKILL of the recorder by pid mid-run: the launcher names it; `bag recover` keeps
    the truncated original beside the recovered bag and counts what it kept."""
    bag = tmp_path / "bag"
    logs = tmp_path / "logs"
    proc = subprocess.Popen(
        [
            DSGNAV,
            "run",
            "--policy",
            "random",
            "--scene",
            "office-1",
            "--episodes",
            "20",
            "--record",
            str(bag),
            "--record-profile",
            "training",
            "--logs",
            str(logs),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = ""
        deadline = time.monotonic() + 180
        while "step 200" not in line and time.monotonic() < deadline:
            line = proc.stderr.readline()
            assert line or proc.poll() is None, "launcher exited"
        rec = next(
            p
            for p in _children(proc.pid)
            if b"record_node.node" in Path(f"/proc/{p}/cmdline").read_bytes()
        )
        os.kill(rec, signal.SIGKILL)
        rc = proc.wait(90)
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 1 and f"recorder (pid {rec}) died (signal 9)" in err, err
    original = next(bag.glob("*.mcap")).read_bytes()
    r = dsgnav("bag", "recover", bag)
    assert r.returncode == 0 and "recovered" in r.stdout and " of " in r.stdout, r.stderr
    assert next(bag.glob("*.mcap.truncated")).read_bytes() == original
    assert json.loads(dsgnav("bag", "info", "--json", bag).stdout)["message_count"] > 0


# ---- issue 29, deliver 1: one rule for every output path ------------------------------------
#
# Every output path (`--out`, `--json`, `--record`, exports) is checked before any work,
# never one of the command's inputs; reports and figures replace a file atomically; a run
# folder is claimed atomically. Each case failed on the code before (see its docstring).

TINY_TRAIN = (
    "torch_threads: 1\nppo: {num_envs: 2, batch_size: 64, minibatch_size: 32,"
    " update_epochs: 1, total_steps: 128}\nenv: {scenes: [office-1], sim: {generator: 1}}\n"
)


def tiny_config(tmp_path: Path, text: str = TINY_TRAIN) -> Path:
    """The smallest PPO run (2 updates of 64 steps on office-1): seconds, mostly imports."""
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(text)
    return cfg


def dataset_bag(path: Path, steps: int = 4) -> None:
    """A bag `dsgnav dataset` extracts `steps` samples from: one episode of graph
    observations (two nodes), the commands answering them and the statuses after them."""
    from dsgnav_msgs.msg import DiscreteCommand, EpisodeInfo, EpisodeStatus
    from rclpy.serialization import serialize_message

    from dsg_node.observation import GraphObservation
    from dsg_node.ros_convert import observation_to_msg
    from dsgnav import topics as T
    from record_node.definitions import qos_profiles
    from record_node.writer import BagWriter

    w = BagWriter(path)
    for t in (T.EPISODE_INFO, T.GRAPH_OBSERVATION, T.COMMAND, T.EPISODE_STATUS):
        w.add_topic("/" + t.name, t.type, qos_profiles(t.qos))
    info = EpisodeInfo(episode_id=1, scene_name="office-1", generator_version=2, seed=3)
    w.write("/episode/info", serialize_message(info), 10**9)
    for s in range(steps + 1):
        t = 10**9 + (s + 1) * 10**7
        st = EpisodeStatus(episode_id=1, step=s, reward=-0.01 * (s > 0), done=s == steps)
        w.write("/episode/status", serialize_message(st), t)
        if s == steps:
            break
        obs = GraphObservation(
            features=np.ones((2, 10), np.float32),
            edge_index=np.array([[0, 1, 0, 1], [0, 1, 1, 0]], np.int64),
            edge_weight=np.full(4, 0.5, np.float32),
            num_action_nodes=1,
            node_layer=np.array([0, 1], np.uint8),
            node_ids=np.array([1, 2], np.uint64),
            step=s,
            pruned=False,
        )
        w.write("/graph_observation", serialize_message(observation_to_msg(obs, 1, t, 0)), t + 1)
        cmd = DiscreteCommand(episode_id=1, step=s, action=s % 3)
        w.write("/command", serialize_message(cmd), t + 2)
    w.close()


def tree_bytes(root: Path) -> dict[str, bytes]:
    """Every file under `root`, by relative path: what "nothing was touched" compares."""
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_dataset_never_writes_its_input_bag(tmp_path):
    """Before: `dsgnav dataset BAG --out BAG/BAG_0.mcap` replaced the recording with the
    .npz (exit 0) and the bag was unreadable afterwards; `--out BAG/x.npz` put a file into
    the bag. Now both are refused before a message is read; the bag is byte for byte
    what it was, and a path outside it works (so the bag does make a dataset)."""
    bag = tmp_path / "bag"
    dataset_bag(bag)
    before = tree_bytes(bag)
    for out, given in (
        (bag / "bag_0.mcap", bag),
        (bag / "x.npz", bag),
        (bag / "bag_0.mcap", bag / "bag_0.mcap"),
    ):
        r = dsgnav("dataset", given, "--out", out, "--quiet")
        one_error_line(r, "--out", "an input of this command", "choose a path outside it")
        assert tree_bytes(bag) == before
    r = dsgnav("dataset", bag, "--out", tmp_path / "d.npz", "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["samples"] == 4
    assert tree_bytes(bag) == before


def test_two_trainings_on_one_out_one_runs_the_other_is_refused(tmp_path):
    """Before: two `dsgnav train CONFIG --out R` started together both exited 0 and printed
    the same checkpoint (two tfevents files in R/tb, config.yaml of one, weights of the
    other): "already holds a run" was checked long before the first write. Now the run
    folder is claimed (a lock on it) before the check: exactly one trains, the other
    exits 2 with one line, and R holds the winner's run only."""
    cfg = tiny_config(tmp_path)
    run = tmp_path / "run"
    procs = {
        seed: subprocess.Popen(
            [DSGNAV, "train", cfg, "--out", run, "--seed", str(seed), "--quiet"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for seed in (1, 2)
    }
    done = {}
    for seed, p in procs.items():
        out, err = p.communicate(timeout=300)
        done[seed] = subprocess.CompletedProcess(p.args, p.returncode, out, err)
    assert sorted(r.returncode for r in done.values()) == [0, 2], {
        s: (r.returncode, r.stderr[-800:]) for s, r in done.items()
    }
    winner = next(s for s, r in done.items() if r.returncode == 0)
    loser = done[3 - winner]
    line = one_error_line(loser, "--out", str(run))
    assert "in use by another dsgnav command" in line or "already holds a run" in line, line
    assert loser.stdout == ""
    assert len(list((run / "tb").iterdir())) == 1
    assert f"seed: {winner}\n" in (run / "config.yaml").read_text()
    from policy_node.policies import load_checkpoint

    ck = load_checkpoint(run / "checkpoint.pt")
    assert ck.raw["train_config"]["ppo"]["seed"] == winner and ck.raw["global_step"] == 128


def test_failed_train_start_leaves_no_run_folder(tmp_path):
    """Before: a start that failed after the first write (`ppo.num_envs: -2` failed
    building the environments) left config.yaml, train_log.csv and tb/ in --out, so the
    rerun was refused ("already holds a run"). Now the value is refused (one line) and a
    start that fails anyway takes back what it wrote, and only that: a folder it made
    goes; in a folder that was there, what was there stays as it was."""
    bad = tiny_config(tmp_path, TINY_TRAIN.replace("num_envs: 2", "num_envs: -2"))
    r = dsgnav("train", bad, "--out", tmp_path / "neg", "--quiet")
    one_error_line(r, "num_envs")
    assert not (tmp_path / "neg").exists()

    # past every config check (a value set after them): the environments fail to build
    from dsgnav_lab.train import run_training
    from dsgnav_lab.train_config import train_config

    cfg = train_config(str(tiny_config(tmp_path)))
    cfg.ppo.num_envs = -2
    with pytest.raises(IndexError):
        run_training(cfg, tmp_path / "new" / "run", quiet=True)
    assert not (tmp_path / "new").exists()
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "notes.txt").write_text("mine")
    (kept / "config.yaml").write_text("{}\n")
    before = tree_bytes(kept)
    with pytest.raises(IndexError):
        run_training(cfg, kept, quiet=True)
    assert tree_bytes(kept) == before and sorted(p.name for p in kept.iterdir()) == [
        "config.yaml",
        "notes.txt",
    ]


def test_train_interrupted_at_its_start_leaves_no_run_folder(tmp_path):
    """Before: Ctrl-C while the environments were built (or the first rollout ran) left
    config.yaml and train_log.csv without a checkpoint: the rerun was refused and
    --resume had nothing to resume. Now the folder the start made goes with it. (The
    signal comes as soon as the folder appears; the run would need many updates.)"""
    cfg = tiny_config(tmp_path, TINY_TRAIN.replace("total_steps: 128", "total_steps: 64000"))
    run = tmp_path / "run"
    p = subprocess.Popen(
        [DSGNAV, "train", cfg, "--out", run, "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        while not run.exists() and p.poll() is None:
            time.sleep(0.01)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130 and "Traceback" not in err, err[-2000:]
    assert not run.exists(), sorted(q.name for q in run.iterdir())


def test_resume_names_what_differs_and_extends_a_finished_run(tmp_path):
    """Before: `--resume` with another config said "config.yaml differs from the given
    config", naming no field, and a finished run could not be extended at all
    (`--resume --steps N` was refused). Now the message names each field, old -> new,
    and a change of ppo.total_steps only extends the run: the log goes on from the
    checkpoint (updates and steps continuous) to N steps."""
    cfg = tiny_config(tmp_path)
    run = tmp_path / "run"
    r = dsgnav("train", cfg, "--out", run, "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    before = tree_bytes(run)
    r = dsgnav("train", cfg, "--out", run, "--resume", "--seed", "3", "--steps", "256")
    line = one_error_line(r, "--resume", "differs", "ppo.seed: 0 -> 3")
    assert "total_steps" not in line.split("differs")[1].split(";")[0], line
    r = dsgnav("train", cfg, "--out", run, "--resume", "--steps", "64")
    one_error_line(r, "--resume", "already has 128 steps")
    assert tree_bytes(run) == before  # refused: nothing written
    r = dsgnav("train", cfg, "--out", run, "--resume", "--steps", "256", "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["global_step"] == 256
    from dsgnav_lab.train_log import read_train_log
    from policy_node.policies import load_checkpoint

    ck = load_checkpoint(run / "checkpoint.pt")
    assert (ck.raw["global_step"], ck.raw["update"]) == (256, 3)
    assert ck.raw["train_config"]["ppo"]["total_steps"] == 256
    rows = read_train_log(run / "train_log.csv")
    assert [int(float(r["update"])) for r in rows] == [0, 1, 2, 3]
    assert [int(float(r["global_step"])) for r in rows] == [64, 128, 192, 256]
    assert "total_steps: 256" in (run / "config.yaml").read_text()


def test_resume_past_a_deleted_log_says_the_curve_is_gone(tmp_path):
    """Before: `--resume` after train_log.csv was deleted started a new log at the resumed
    step, and the earlier curve was gone with no word (exit 0, stderr empty). Now the
    resume says so in one line on stderr and goes on (the checkpoint holds the run)."""
    cfg = tiny_config(tmp_path)
    run = tmp_path / "run"
    assert dsgnav("train", cfg, "--out", run, "--quiet", timeout=300).returncode == 0
    (run / "train_log.csv").unlink()
    r = dsgnav("train", cfg, "--out", run, "--resume", "--steps", "192", "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    notes = [ln for ln in r.stderr.splitlines() if "train_log.csv" in ln]
    assert len(notes) == 1 and "the curve before it is gone" in notes[0], r.stderr
    from dsgnav_lab.train_log import read_train_log

    rows = read_train_log(run / "train_log.csv")
    assert [int(float(r["global_step"])) for r in rows] == [192]


def test_dataset_of_a_missing_bag_is_only_its_error_line(tmp_path):
    """Before: `dsgnav dataset` printed a fragment of its progress bar ("dataset: 0%|...")
    before its error line, on the same line. Now the bags are checked before the bar."""
    r = dsgnav("dataset", tmp_path / "nosuch", "--out", tmp_path / "d.npz")
    assert r.returncode == 2 and r.stderr == f"dsgnav: error: {tmp_path / 'nosuch'}: no such bag\n"


def test_eval_json_is_checked_before_the_evaluation(tmp_path, capsys):
    """Before: `eval --json` to a path under a file or an unwritable one raised
    (NotADirectoryError, PermissionError) after the whole evaluation had run, and the
    table was never printed; `--json CHECKPOINT` overwrote the policy evaluated. Now each
    is one line naming --json, before any episode (no table on stdout)."""
    (tmp_path / "file").write_text("x")
    ck = _checkpoint(tmp_path / "ck.pt")
    ck_bytes = ck.read_bytes()
    base = ("eval", "--scenes", "office-5", "--episodes", "1", "--num-envs", "1", "--quiet")
    for policy, path, needle in (
        ("random", tmp_path / "file" / "r.json", "is a file, not a directory"),
        ("random", unwritable_dir(tmp_path) / "r.json", "is not writable"),
        ("random", tmp_path, "is a directory"),
        (ck, ck, "an input of this command"),
    ):
        r = cli(capsys, *base, "--policy", policy, "--json", path)
        one_error_line(r, "--json", needle)
        assert r.stdout == "", r.stdout
    assert ck.read_bytes() == ck_bytes
    run = cli(capsys, "run", "--policy", "random", "--json", tmp_path / "file" / "r.json")
    one_error_line(run, "--json", "is a file")


def unwritable_dir(tmp_path: Path) -> Path:
    """A directory this process cannot create files in: a read-only folder (root ignores
    modes: sysfs then, where no one creates files)."""
    if os.geteuid() != 0:
        d = tmp_path / "ro"
        d.mkdir(exist_ok=True)
        d.chmod(0o555)
        return d
    d = Path("/sys/kernel")
    try:
        (d / "dsgnav-probe").open("w").close()
    except OSError:
        return d
    pytest.skip("no directory here refuses root")


def test_eval_json_replaces_the_old_report_atomically(tmp_path):
    """Before: `eval --json FILE` rewrote an existing FILE in place (truncate, then
    write: an interrupted write left half a file, and a reader holding FILE open saw it
    change under it). Now the new report is renamed over it: FILE is a new file (a new
    inode), the old one is whole, byte for byte, for whoever still has it."""
    report = tmp_path / "r.json"
    old = json.dumps({"old": "report"}).encode()
    report.write_bytes(old)
    held = tmp_path / "held.json"  # a second name of the old file, as an open reader has it
    os.link(report, held)
    r = dsgnav(
        "eval", "--policy", "random", "--scenes", "office-5", "--episodes", "1",
        "--num-envs", "1", "--quiet", "--json", report,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert held.read_bytes() == old
    assert not os.path.samefile(report, held)
    assert json.loads(report.read_text())["overall"]["episodes"] == 1
    assert "| " in r.stdout  # the table, as before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["held.json", "r.json"]


@pytest.mark.parametrize(
    ("command", "needle"),
    [
        (("train", "{cfg}", "--out", "{file}/run"), "is a file, not a directory"),
        (("train", "{cfg}", "--out", "{ro}/run"), "is not writable"),
        (("dataset", "{bag}", "--out", "{dir}"), "is a directory"),
        (("dataset", "{bag}", "--out", "{file}/d.npz"), "is a file, not a directory"),
        (("dataset", "{bag}", "--out", "{ro}/d.npz"), "is not writable"),
        (("plot", "reveal", "office-1", "--out", "{dir}/x.png"), "is a directory"),
        (("plot", "curve", "{run}", "--out", "{file}/c.png"), "is a file, not a directory"),
        (("plot", "curve", "{run}", "--out", "{run}/train_log.csv"), "an input"),
        (("plot", "trajectory", "{tbag}", "--out", "{tbag}/t.png"), "an input"),
        (("scene", "export", "office-1", "--out", "{file}"), "is a file, not a directory"),
        (("scene", "export", "office-1", "--out", "{ro}/x"), "is not writable"),
        (("scene", "plot", "office-1", "--out", "{dir}/x.png"), "is a directory"),
    ],
)
def test_output_of_the_wrong_kind_is_one_line(tmp_path, command, needle, capsys):
    """Before: each of these raised (PermissionError, IsADirectoryError, FileExistsError,
    NotADirectoryError) once the work was done, or silently wrote into an input (the
    curve's train_log.csv, a file into the bag). Now: one line naming --out, before any
    work, and the inputs untouched."""
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir" / "x.png").mkdir(parents=True)
    run = tmp_path / "run"
    run.mkdir()
    from dsgnav_lab.train import LOG_FIELDS

    rows = [{f: 0.5 for f in LOG_FIELDS} | {"update": u, "global_step": 64 * u} for u in (1, 2)]
    (run / "train_log.csv").write_text(
        "\n".join([",".join(LOG_FIELDS)] + [",".join(str(r[f]) for f in LOG_FIELDS) for r in rows])
        + "\n"
    )
    bag, tbag = tmp_path / "bag", tmp_path / "tbag"
    dataset_bag(bag)
    episode_bag(tbag, path_length=2.0)  # odometry: a trajectory
    before = {**tree_bytes(bag), **tree_bytes(tbag), **tree_bytes(run)}
    names = {
        "tbag": tbag,
        "cfg": tiny_config(tmp_path),
        "file": tmp_path / "file",
        "dir": tmp_path / "dir",
        "bag": bag,
        "run": run,
    }
    if "{ro}" in " ".join(command):
        names["ro"] = unwritable_dir(tmp_path)
    args = [a.format(**names) for a in command]
    one_error_line(cli(capsys, *args), "--out", needle)
    assert {**tree_bytes(bag), **tree_bytes(tbag), **tree_bytes(run)} == before
    assert not (tmp_path / "dir" / "x.png" / "x.png").exists()


# ---- issue 29, delivers 2-3: numbers checked where parsed, empty configs refused, -----------
# ---- messages that name the thing and the fix ------------------------------------------------

REFUSED_S = 120  # a refusal comes in seconds; the old code trained on (a guard, not a timing)


def refused(r: subprocess.CompletedProcess, *needles: str) -> str:
    """`one_error_line` of a real process, and its line."""
    return one_error_line(r, *needles)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "empty config"),
        ("# a config whose every line is a comment\n\n", "empty config"),
        ("ppo:\n  learning_rate: -0.001\n", "ppo.learning_rate: must be > 0, got -0.001"),
        ("ppo:\n  num_envs: -2\n", "ppo.num_envs: must be in [1, 1024], got -2"),
        ("ppo:\n  total_steps: " + "1" + "0" * 30 + "\n", "ppo.total_steps: must be in [1, 10^10]"),
        ("ppo:\n  seed: -1\n", "ppo.seed: must be in [0, 4294967295], got -1"),
        ("env:\n  scene_repeat: 0\n", "env.scene_repeat: must be in [1,"),
        ("env:\n  observation: {hops: 0}\n", "env.observation.hops: must be in [1, 64], got 0"),
        ("bc:\n  epochs: -1\n", "bc.epochs: must be in [1,"),
    ],
)
def test_train_config_out_of_range_or_empty_is_one_line(tmp_path, text, needle):
    """Before: an empty config trained the default 10^6 steps, total_steps 10^30 started
    a training that never ends, a negative learning rate was torch's ValueError traceback
    from Adam, num_envs -2 an IndexError, seed -1 numpy's. Now: one line naming the file
    and the dotted key, before any environment is built."""
    config = tmp_path / "c.yaml"
    config.write_text(text)
    out = tmp_path / "run"
    r = dsgnav("train", config, "--out", out, "--quiet", timeout=REFUSED_S)
    assert str(config) in refused(r, needle)
    assert not (out / "checkpoint.pt").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("eval", "--seed", "-1"), "argument --seed: must be in [0, 4294967295], got -1"),
        (("eval", "--num-envs", "0"), "argument --num-envs: must be in [1, 1024], got 0"),
        (("eval", "--episodes", "-3"), "argument --episodes: must be in [1, 10^7], got -3"),
        (("eval", "--scenes", "office-5,,office-5"), "--scenes: office-5 named twice"),
        (("train", "default", "--seed", "-1"), "argument --seed: must be in [0,"),
        (
            ("train", "default", "--steps", "1" + "0" * 30),
            "argument --steps: must be in [1, 10^10]",
        ),
    ],
)
def test_command_line_numbers_are_checked_as_parsed(tmp_path, args, needle):
    """Before: `eval --seed -1` was gymnasium's seed error as a traceback after the
    environments were built; `--scenes office-5,,office-5` ran office-5 twice and counted
    its episodes twice in every mean; `train --steps 10^30` started that training. Now:
    refused as the flag is parsed, its one error line naming the flag."""
    argv = list(args)
    if argv[0] == "eval":
        argv += ["--policy", "random"]
        argv += ["--episodes", "1"] if "--episodes" not in argv else []
        argv += ["--scenes", "office-5"] if "--scenes" not in argv else []
        argv += ["--quiet", "--json", str(tmp_path / "r.json")]
    else:
        argv += ["--out", str(tmp_path / "run"), "--quiet"]
    r = dsgnav(*argv, timeout=REFUSED_S)
    refused(r, needle)
    assert not (tmp_path / "r.json").exists() and not (tmp_path / "run" / "checkpoint.pt").exists()


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "empty config"),
        ("title: nothing yet\n", "no runs and no evals: nothing to train or evaluate"),
        (
            "runs: {a: {overrides: {ppo: {total_steps: " + "1" + "0" * 30 + "}}}}",
            "runs.a.overrides.ppo.total_steps: must be in [1, 10^10], got 10^30",
        ),
        ("runs: {a: {seeds: [0, -1]}}", "runs.a.seeds[1]: must be in [0, 4294967295], got -1"),
        ("evals: [{name: x, policy: random, seed: -1}]", "evals[0].seed: must be in [0,"),
        (
            "evals: [{name: x, policy: random, scenes: [office-5, office-6, office-5]}]",
            "evals[0]: scenes: office-5 named twice",
        ),
    ],
)
def test_experiment_spec_out_of_range_or_empty_is_one_line(tmp_path, text, needle):
    """Before: an empty spec (or one of a title only) planned nothing and wrote an empty
    results page; the numbers of a spec and of its runs' overrides were taken as they
    came (a row's scene given twice counted twice). Now: one line naming file and key."""
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    r = dsgnav("experiment", spec, "--runs", tmp_path / "runs", "--dry-run", timeout=REFUSED_S)
    assert str(spec) in refused(r, needle)


def test_a_missing_spec_path_is_named_as_given(tmp_path):
    """Before: `dsgnav experiment nosuch.yaml` said `no spec
    configs/experiments/nosuch.yaml.yaml`, a file nobody named."""
    for name in ("nosuch.yaml", str(tmp_path / "nosuch.yml")):
        line = refused(dsgnav("experiment", name, "--dry-run"), f"experiment spec {name}: no such")
        assert ".yaml.yaml" not in line and ".yml.yaml" not in line


def test_experiment_reads_the_repository_wherever_it_is_run(tmp_path):
    """Before: outside the repository root `dsgnav experiment baselines` said `(known:
    none)`, and runs/ was a folder of wherever it was started. Now: the spec, the spec's
    paths and runs/ are the repository's, a --runs given is read from where it is run,
    and --help says so."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = dsgnav("experiment", "baselines", "--dry-run", cwd=elsewhere)
    assert r.returncode == 0, r.stderr[-2000:]
    jobs = [ln for ln in r.stdout.splitlines() if ln.startswith("  ") and " eval " in ln]
    assert len(jobs) == 8 and all(f" {REPO / 'runs' / 'eval'}/" in ln for ln in jobs), r.stdout
    r = dsgnav("experiment", "baselines", "--dry-run", "--runs", "cache", cwd=elsewhere)
    assert r.returncode == 0, r.stderr[-2000:]
    assert str(elsewhere / "cache" / "eval") in r.stdout
    assert not list(elsewhere.iterdir())  # a dry run writes nothing, here or there
    helptext = " ".join(dsgnav("experiment", "--help").stdout.split())
    assert "runs/ of the repository root" in helptext and "wherever it is started" in helptext


def _cut_bag(tmp_path: Path) -> Path:
    """A complete bag whose .mcap lost its second half (an interrupted copy)."""
    bag = tmp_path / "bag"
    write_bag(bag)
    f = next(bag.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    return bag


@pytest.mark.parametrize(
    "command",
    [
        ("bag", "info", "{bag}"),
        ("replay", "{bag}"),
        ("dataset", "{bag}", "--out", "{tmp}/d.npz", "--quiet"),
        ("plot", "trajectory", "{bag}", "--out", "{tmp}/t.png"),
    ],
)
def test_a_cut_bag_says_truncated_and_how_to_recover(tmp_path, command):
    """Before: `unreadable MCAP (unknown (opcode 98) record has length 4486163833617522164
    that exceeds limit ...)`, with no word of the cut nor of the fix. Now: the file is
    truncated, run `dsgnav bag recover BAG`, which does repair it."""
    bag = _cut_bag(tmp_path)
    args = [a.format(bag=bag, tmp=tmp_path) for a in command]
    line = refused(dsgnav(*args), "is truncated", f"run `dsgnav bag recover {bag}`")
    assert "opcode" not in line
    assert dsgnav("bag", "recover", bag).returncode == 0
    info = dsgnav("bag", "info", bag)
    assert info.returncode == 0 and "/odom" in info.stdout, info.stderr


def _graph_file(tmp_path: Path, kind: str) -> tuple[Path, tuple[str, ...]]:
    """A JSON scene graph broken one way, and what its one error line must say."""
    if kind == "deep":
        path = tmp_path / "deep.json"
        path.write_text('{"nodes": ' + "[" * 10_000 + "]" * 10_000 + "}")
        return path, ("nested too deeply",)
    if not HYDRA.is_file():
        pytest.skip(f"{HYDRA} not present")
    data = json.loads(HYDRA.read_text())
    place = next(i for i, n in enumerate(data["nodes"]) if n["layer"] == 3)
    data["nodes"].append(data["nodes"][place])
    path = tmp_path / "dup.json"
    path.write_text(json.dumps(data))
    ident, last = data["nodes"][place]["id"], len(data["nodes"]) - 1
    return path, (f"node id {ident} (p(", f"appears twice (nodes {place} and {last})")


@pytest.mark.parametrize("kind", ["deep", "duplicate id"])
def test_a_dsg_file_with_a_node_twice_or_nested_deep_is_one_line(tmp_path, kind):
    """Before: a duplicated node id was spark_dsg's `failed to add p(6)` (which id of
    which file, and why?), a JSON file nested 10,000 levels deep a RecursionError
    traceback. Now: one line naming the file and, for the duplicate, the id and where."""
    from dsg_node.check import GraphFileError
    from dsg_node.sources import ObservedSource

    path, needles = _graph_file(tmp_path, kind)
    r = dsgnav("run", "--dsg-source", f"file:{path}", "--policy", "random")
    refused(r, "--dsg-source", str(path), *needles)
    with pytest.raises(GraphFileError, match=needles[0].replace("(", r"\(")):
        ObservedSource.from_file(path)  # the library's file source: the same check

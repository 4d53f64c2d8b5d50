"""The node graph (`dsgnav run`) equals in-process eval, and dies cleanly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dsg_node.observation import ObservationConfig
from dsgnav_lab.env import EnvConfig
from dsgnav_lab.evaluate import episode_seed, run_episodes
from dsgnav_lab.node_graph import RunSpec, run_node_graph
from dsgnav_lab.stats import DIAGNOSTICS, METRICS
from policy_node.model import GraphPolicy, ModelConfig
from policy_node.policies import save_checkpoint
from policy_node.spec import resolve_policy
from sim_node.sim import SimConfig

pytestmark = pytest.mark.ros
BIN = Path(sys.executable).parent


def _children(pid: int) -> list[int]:
    """Direct child processes of `pid` (from /proc)."""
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


def test_run_equals_eval_cli(tmp_path):
    """`dsgnav run` and `dsgnav eval --num-envs 1`: identical actions and metrics per episode
    (the paper's measures and the difficulty diagnostics), and the same two tables."""
    args = ["--policy", "explorer", "--episodes", "2", "--seed", "3"]
    run = subprocess.run(
        [
            str(BIN / "dsgnav"),
            "run",
            *args,
            "--scene",
            "office-1",
            "--json",
            str(tmp_path / "run.json"),
        ],
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    ev = subprocess.run(
        [
            str(BIN / "dsgnav"),
            "eval",
            *args,
            "--scenes",
            "office-1",
            "--num-envs",
            "1",
            "--quiet",
            "--json",
            str(tmp_path / "eval.json"),
        ],
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert ev.returncode == 0, ev.stderr[-2000:]
    a = json.loads((tmp_path / "run.json").read_text())["episodes"]
    b = json.loads((tmp_path / "eval.json").read_text())["episodes"]
    assert [e["seed"] for e in a] == [e["seed"] for e in b] == [300000, 300001]
    for ea, eb in zip(a, b, strict=True):
        assert len(ea["actions"]) == 400
        assert ea["actions"] == eb["actions"]
        assert set(METRICS) | set(DIAGNOSTICS) <= set(ea["metrics"])
        assert ea["metrics"] == eb["metrics"]
        assert ea["metrics"]["target_floor_covered"] > 0
    # the same table, from the same code
    assert run.stdout.split("\n", 2)[2] == ev.stdout.split("\n", 2)[2]
    assert "\ndiagnostics\n" in run.stdout and "| Target floor covered % |" in run.stdout


def test_run_equals_in_process_for_a_gnn_checkpoint(tmp_path):
    """A GCN checkpoint (sampled actions) gives the same episodes through ROS and in-process."""
    import torch

    torch.manual_seed(0)
    ck = tmp_path / "gnn.pt"
    save_checkpoint(ck, GraphPolicy(ModelConfig()), ObservationConfig())
    sim_params = {"max_steps": 150}
    policy = resolve_policy(str(ck))
    spec = RunSpec(
        policy=policy, scene="office-2", episodes=2, seed=7, extra_params={"sim_node": sim_params}
    )
    ros = run_node_graph(spec)
    env = EnvConfig(scenes=("office-2",), sim=SimConfig(sensors=(), max_steps=150))
    seeds = [episode_seed(7, i) for i in range(2)]
    local = run_episodes(policy.make, "office-2", seeds, env, num_envs=1)
    assert [r.actions for r in ros] == [r.actions for r in local]
    assert [r.metrics for r in ros] == [r.metrics for r in local]
    assert len(set(ros[0].actions)) > 1  # sampled, not a constant


def test_run_equals_in_process_for_an_image_policy(tmp_path):
    """An ESDF baseline (AtariNet + GRU, sampled actions, float16 weights as committed):
    through ROS (policy_node on odom + esdf/crop, GRU state kept across steps and reset
    on the second episode) the same episodes as in-process."""
    import torch

    from policy_node.atarinet import AtariNetGRUPolicy, VisuomotorConfig

    torch.manual_seed(0)
    ck = tmp_path / "esdf.pt"
    save_checkpoint(
        ck, AtariNetGRUPolicy(VisuomotorConfig(inputs="esdf")), ObservationConfig(), half=True
    )
    sim_params = {"max_steps": 120}
    policy = resolve_policy(str(ck))
    assert policy.visual == "esdf"
    spec = RunSpec(
        policy=policy, scene="office-2", episodes=2, seed=7, extra_params={"sim_node": sim_params}
    )
    ros = run_node_graph(spec)
    env = EnvConfig(scenes=("office-2",), sim=SimConfig(sensors=(), max_steps=120), visual="esdf")
    seeds = [episode_seed(7, i) for i in range(2)]
    local = run_episodes(policy.make, "office-2", seeds, env, num_envs=1)
    assert [r.actions for r in ros] == [r.actions for r in local]
    assert [r.metrics for r in ros] == [r.metrics for r in local]
    assert len(set(ros[0].actions)) > 1  # sampled, not a constant


@pytest.mark.parametrize("victim", ["dsg_node", "launcher"])
def test_killed_node_or_interrupted_launcher_leaves_no_orphans(tmp_path, victim):
    """SIGKILL of a node: the launcher names it and exits 1; SIGINT of the launcher: exit 130.
    Either way every node process is gone afterwards."""
    logs = tmp_path / "logs"
    proc = subprocess.Popen(
        [
            str(BIN / "dsgnav"),
            "run",
            "--policy",
            "random",
            "--scene",
            "office-1",
            "--episodes",
            "50",
            "--logs",
            str(logs),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        kids: list[int] = []
        while time.monotonic() < deadline:  # wait until the first episode is running
            kids = _children(proc.pid)
            sim_log = logs / "sim_node.log"
            if len(kids) >= 3 and sim_log.exists() and "lockstep" in sim_log.read_text():
                time.sleep(3.0)
                break
            time.sleep(0.2)
        assert len(kids) >= 3, "nodes did not start"
        names = {
            pid: Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            for pid in kids
        }
        if victim == "launcher":
            proc.send_signal(signal.SIGINT)
            rc = proc.wait(60)
            assert rc == 130, proc.stderr.read()
        else:
            dsg = next(p for p, cmd in names.items() if "dsg_node.node" in cmd)
            os.kill(dsg, signal.SIGKILL)
            rc = proc.wait(60)
            err = proc.stderr.read()
            assert rc == 1 and "dsg_node" in err and "died" in err, err
        time.sleep(0.5)
        assert not [p for p in kids if _alive(p)], f"orphans: {names}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()

"""Trajectory plots, datasets and behaviour cloning from a real recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dsg_node.observation import ObservationConfig
from dsgnav_lab.cli import main as dsgnav_main
from dsgnav_lab.env import EnvConfig, ObjectSearchEnv
from dsgnav_lab.evaluate import episode_seed
from dsgnav_lab.node_graph import RunSpec, run_node_graph
from dsgnav_lab.offline import (
    action_agreement,
    behaviour_cloning,
    extract_dataset,
    load_dataset,
    save_dataset,
)
from dsgnav_lab.train_config import BCConfig
from policy_node.explorer import ExplorerPolicy
from policy_node.spec import resolve_policy
from record_node.definitions import qos_profiles
from record_node.writer import BagWriter
from sim_node.sim import SimConfig

pytestmark = pytest.mark.ros
SCENE, SEED, MAX_STEPS = "office-1", 5, 60


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[Path, list]:
    """One short explorer episode through the node graph, recorded (training profile)."""
    bag = tmp_path_factory.mktemp("offline") / "bag"
    records = run_node_graph(
        RunSpec(
            policy=resolve_policy("explorer"),
            scene=SCENE,
            episodes=1,
            seed=SEED,
            record=bag,
            record_profile="training",
            sensors=(),
            observation=ExplorerPolicy.observation_config,
            extra_params={"sim_node": {"max_steps": MAX_STEPS}},
        )
    )
    return bag, records


@pytest.fixture(scope="module")
def dataset(recording, tmp_path_factory):
    path = tmp_path_factory.mktemp("ds") / "explorer.npz"
    save_dataset(extract_dataset([recording[0]]), path)
    return load_dataset(path)


def test_dataset_holds_the_recorded_episode(recording, dataset):
    """The dataset has every step: the run's actions, rewards summing to the return, done
    at the end, and observations identical to the in-process environment's."""
    records = recording[1]
    assert dataset.num_episodes == 1 and len(dataset) == MAX_STEPS
    a = dataset.arrays
    assert a["action"].tolist() == records[0].actions
    assert str(a["episode_scene"][0]) == SCENE
    assert int(a["episode_seed"][0]) == episode_seed(SEED, 0)
    assert a["done"].tolist() == [False] * (MAX_STEPS - 1) + [True]
    found = records[0].metrics["targets_found"]
    assert a["reward"].sum() == pytest.approx(found - 0.01 * MAX_STEPS, abs=1e-4)
    env = ObjectSearchEnv(
        EnvConfig(
            scenes=(SCENE,),
            observation=ExplorerPolicy.observation_config,
            sim=SimConfig(sensors=(), max_steps=MAX_STEPS),
        )
    )
    obs, _ = env.reset(seed=episode_seed(SEED, 0), options={"scene": SCENE})
    for i in range(len(dataset)):
        rec = dataset.observation(i)
        rec.check()
        assert rec.step == i
        np.testing.assert_array_equal(rec.features, obs.features)
        np.testing.assert_array_equal(rec.edge_index, obs.edge_index)
        np.testing.assert_array_equal(rec.edge_weight, obs.edge_weight)
        np.testing.assert_array_equal(rec.node_ids, obs.node_ids)
        obs, *_ = env.step(int(a["action"][i]))


def test_dataset_file_is_plain_arrays(dataset, tmp_path):
    """The file loads with allow_pickle=False and round-trips every array exactly."""
    path = save_dataset(dataset, tmp_path / "again.npz")
    with np.load(path, allow_pickle=False) as z:
        assert set(z.files) == set(dataset.arrays)
        for k in z.files:
            np.testing.assert_array_equal(z[k], dataset.arrays[k])
            assert z[k].dtype != object


def test_dataset_cli_rejects_a_bag_without_the_topics(tmp_path, capsys):
    """A bag lacking graph_observation/command/status: exit 2 with one line naming them."""
    from dsgnav import topics as T

    bag = tmp_path / "odom_only"
    w = BagWriter(bag)
    w.add_topic("/odom", T.ODOM.type, qos_profiles(T.ODOM.qos))
    w.close()
    assert dsgnav_main(["dataset", str(bag), "--out", str(tmp_path / "x.npz"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "graph_observation" in err and "Traceback" not in err
    assert not (tmp_path / "x.npz").exists()


def test_behaviour_cloning_imitates_the_expert(dataset):
    """BC lowers the loss and then picks the expert's action more often than the most
    frequent action would (chance level of a constant guess)."""
    import torch

    from policy_node.model import GraphPolicy

    torch.manual_seed(0)
    model = GraphPolicy()
    bc = BCConfig(epochs=15, batch_size=20, learning_rate=1e-3)
    rows = behaviour_cloning(model, dataset, bc, gamma=0.99)
    assert rows[-1]["policy_loss"] < 0.8 * rows[0]["policy_loss"]
    majority = np.bincount(dataset.arrays["action"]).max() / len(dataset)
    assert action_agreement(model, dataset) > max(majority, 1 / 3) + 0.1


def test_train_offline_writes_a_checkpoint_ppo_starts_from(dataset, tmp_path, capsys):
    """`dsgnav train --offline` writes a checkpoint with the run's observation config
    (pruned, as the GNN runs), and `dsgnav train --init` starts PPO from it."""
    from policy_node.policies import load_checkpoint

    ds = save_dataset(dataset, tmp_path / "ds.npz")
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(
        "torch_threads: 1\nbc:\n  epochs: 2\n  batch_size: 32\n"
        "ppo:\n  num_envs: 2\n  batch_size: 64\n  minibatch_size: 32\n"
        "  update_epochs: 1\n"
        "env:\n  scenes: [office-2]\n  sim:\n    max_steps: 40\n    sensors: []\n"
    )
    bc_dir = tmp_path / "bc"
    assert (
        dsgnav_main(["train", str(cfg), "--offline", str(ds), "--out", str(bc_dir), "--quiet"]) == 0
    )
    assert (bc_dir / "bc_log.csv").read_text().count("\n") == 3  # header + 2 epochs
    ck = load_checkpoint(bc_dir / "checkpoint.pt")
    assert ck.observation == ObservationConfig()  # pruned: what the policy will run with
    ppo_dir = tmp_path / "ppo"
    assert (
        dsgnav_main(
            [
                "train",
                str(cfg),
                "--out",
                str(ppo_dir),
                "--init",
                str(bc_dir / "checkpoint.pt"),
                "--steps",
                "64",
                "--quiet",
            ]
        )
        == 0
    )
    assert (ppo_dir / "train_log.csv").is_file()
    assert load_checkpoint(ppo_dir / "checkpoint.pt").raw["global_step"] >= 64
    capsys.readouterr()
    assert (
        dsgnav_main(
            [
                "train",
                str(cfg),
                "--offline",
                str(tmp_path / "none.npz"),
                "--out",
                str(tmp_path / "bad"),
            ]
        )
        == 2
    )
    assert "no such dataset" in capsys.readouterr().err


def test_trajectory_plot(recording, tmp_path):
    """The trajectory figure: the episode's path from odometry, found targets consistent
    with the status, and a PNG written."""
    from dsgnav_lab.figures.trajectory import read_trajectories

    bag, records = recording
    (tr,) = read_trajectories(bag)
    assert tr.scene == SCENE and tr.steps == MAX_STEPS
    assert tr.path_xy.shape == (MAX_STEPS + 1, 2)
    step = np.linalg.norm(np.diff(tr.path_xy, axis=0), axis=1)
    assert step.sum() == pytest.approx(records[0].metrics["path_length"], abs=1e-3)
    assert int(tr.found.sum()) == tr.targets_found == records[0].metrics["targets_found"]
    out = tmp_path / "traj.png"
    assert dsgnav_main(["plot", "trajectory", str(bag), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000


def test_trajectories_replayed_from_an_eval_report_match_its_metrics(tmp_path, capsys):
    """`dsgnav plot trajectory REPORT.json`: the episode replayed from its seed and actions
    is the evaluated one (targets found, steps and path length as the report says), and a
    file that is no report is one line."""
    import json

    from dsgnav_lab.evaluate import evaluate
    from dsgnav_lab.figures.trajectory import report_trajectories

    report = evaluate(
        resolve_policy("bump"), ["office-5", "office-6"], episodes=1, seed=3, quiet=True
    )
    path = tmp_path / "bump.json"
    path.write_text(json.dumps(report))
    trs = report_trajectories(path, [0, 1], "bump")
    for tr, ep in zip(trs, report["episodes"], strict=True):
        assert (tr.scene, tr.seed, tr.label) == (ep["scene"], ep["seed"], "bump")
        assert tr.targets_found == ep["metrics"]["targets_found"] == tr.found.sum()
        assert tr.steps == ep["metrics"]["steps"] == len(tr.path_xy) - 1
        assert tr.path_length_m == pytest.approx(ep["metrics"]["path_length"])
    out = tmp_path / "paths.png"
    args = ["plot", "trajectory", str(path), str(path), "--episode", "1", "--style", "paper"]
    assert dsgnav_main([*args, "--labels", "a,b", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    capsys.readouterr()
    assert dsgnav_main(["plot", "trajectory", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a dsgnav eval report" in err and "\n" not in err

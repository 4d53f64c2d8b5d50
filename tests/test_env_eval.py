"""The in-process environment, evaluation, checkpoints and training plumbing."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from dsg_node.observation import ObservationConfig
from dsgnav_lab.env import ENV_ID, EnvConfig, ObjectSearchEnv, ObjectSearchVectorEnv
from dsgnav_lab.evaluate import episode_seed, evaluation_report, report_markdown, run_episodes
from dsgnav_lab.stats import DIAGNOSTICS, METRICS
from policy_node.model import GraphPolicy, ModelConfig
from policy_node.policies import (
    CheckpointError,
    GnnPolicy,
    load_checkpoint,
    policy_rng,
    sample_action,
    save_checkpoint,
)
from policy_node.spec import PolicySpecError, resolve_policy
from sim_node.sim import SimConfig

BIN = Path(sys.executable).parent
SHORT = EnvConfig(scenes=("office-1",), sim=SimConfig(sensors=(), max_steps=60))


def _episode(env: ObjectSearchEnv, seed: int, actions: np.ndarray):
    obs, _ = env.reset(seed=seed, options={"scene": "office-1"})
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(int(a))
        out.append(obs)
        if term or trunc:
            return out, info["episode_metrics"]
    return out, None


def test_env_is_registered_and_deterministic():
    """Same scene, seed and actions give identical observations and metrics."""
    env = gym.make(ENV_ID, config=SHORT).unwrapped
    actions = np.random.default_rng(0).integers(0, 3, 60)
    a, ma = _episode(env, 7, actions)
    b, mb = _episode(ObjectSearchEnv(SHORT), 7, actions)
    assert ma == mb and ma is not None and ma.steps == 60
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.features, y.features)
        assert np.array_equal(x.edge_index, y.edge_index)
    c, mc = _episode(ObjectSearchEnv(SHORT), 8, actions)
    assert not all(np.array_equal(x.features, y.features) for x, y in zip(a, c, strict=True))


def test_vector_env_same_step_autoreset():
    """A finished episode returns the next one's first observation and the final one apart."""
    venv = ObjectSearchVectorEnv(2, SHORT)
    obs, _ = venv.reset(seed=3)
    assert len(obs) == 2
    done_seen = 0
    for _ in range(61):
        obs, rew, term, trunc, infos = venv.step(np.zeros(2, np.int64))
        for i in np.flatnonzero(term | trunc):
            done_seen += 1
            assert infos["final_obs"][i] is not None
            assert infos["episode_metrics"][i].steps == 60
            assert obs[i] is not infos["final_obs"][i]
    assert done_seen == 2


def test_policy_sampling_is_seeded():
    """policy_rng(seed) + sample_action reproduce the same draws, and follow the probabilities."""
    p = np.array([0.2, 0.5, 0.3], np.float32)
    a = [sample_action(p, r) for r in [policy_rng(5)] for _ in range(1)]
    r1, r2 = policy_rng(5), policy_rng(5)
    draws1 = [sample_action(p, r1) for _ in range(3000)]
    draws2 = [sample_action(p, r2) for _ in range(3000)]
    assert draws1 == draws2 and a[0] == draws1[0]
    freq = np.bincount(draws1, minlength=3) / 3000
    np.testing.assert_allclose(freq, p, atol=0.03)


def test_run_episodes_batched_equals_single_for_scripted():
    """Scripted policies give the same episodes whatever --num-envs is."""
    seeds = [episode_seed(2, i) for i in range(3)]
    one = run_episodes(resolve_policy("bump").make, "office-1", seeds, SHORT, num_envs=1)
    many = run_episodes(resolve_policy("bump").make, "office-1", seeds, SHORT, num_envs=3)
    assert [r.actions for r in one] == [r.actions for r in many]
    assert [r.metrics for r in one] == [r.metrics for r in many]
    report = evaluation_report("bump", one)
    assert report["overall"]["episodes"] == 3
    lo, hi = report["overall"]["targets_found_pct"]["ci95"]
    assert lo <= report["overall"]["targets_found_pct"]["mean"] <= hi
    # the diagnostics are summarized beside the paper's measures, in their own table
    assert set(report["overall"]) == {*METRICS, *DIAGNOSTICS, "episodes"}
    paper, diag = report_markdown(report), report_markdown(report, DIAGNOSTICS)
    assert "Collisions slid" not in paper and diag.startswith("| Method | Target floor covered %")
    blocked = np.mean([r.metrics["collisions_blocked"] for r in one])
    assert report["overall"]["collisions_blocked"]["mean"] == pytest.approx(blocked)


def test_checkpoint_round_trip_and_refusals(tmp_path):
    """A checkpoint restores weights and observation config; corrupt files give one error."""
    model = GraphPolicy(ModelConfig())
    obs_cfg = ObservationConfig(no_memory=True)
    path = tmp_path / "ck.pt"
    save_checkpoint(path, model, obs_cfg, {"global_step": 5})
    ck = load_checkpoint(path)
    assert ck.observation == obs_cfg and ck.raw["global_step"] == 5
    assert ck.generator == 1  # no generator_version: made before the versions, on version 1
    save_checkpoint(path, model, obs_cfg, {"generator_version": 2})
    assert load_checkpoint(path).generator == 2
    for k, v in model.state_dict().items():
        assert (ck.model.state_dict()[k] == v).all()
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_checkpoint(bad)
    with pytest.raises(PolicySpecError, match="neither a policy name"):
        resolve_policy(str(tmp_path / "missing.pt"))
    with pytest.raises(PolicySpecError, match="a directory, not a checkpoint file"):
        resolve_policy(str(tmp_path))
    assert isinstance(resolve_policy(str(path)).make(), GnnPolicy)


def test_eval_cli_writes_report_and_rejects_bad_input(tmp_path):
    """`dsgnav eval` writes the JSON report; a bad scene or policy is one line, exit 2."""
    out = tmp_path / "r.json"
    r = subprocess.run(
        [
            str(BIN / "dsgnav"),
            "eval",
            "--policy",
            "random",
            "--scenes",
            "office-1",
            "--episodes",
            "2",
            "--json",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    rep = json.loads(out.read_text())
    assert set(rep["overall"]["targets_found_pct"]) == {"mean", "ci95"}
    assert [e["seed"] for e in rep["episodes"]] == [0, 1]
    assert rep["settings"]["generator"] == 2 and "trained_on_generator" not in rep["settings"]
    assert "| random office-1 |" in r.stdout
    for argv, needle in (
        (["--scenes", "office-99"], "office-99"),
        (["--policy", "nope"], "nope"),
        (["--generator", "9"], "--generator: generator version 9 is unknown"),
    ):
        args = ["eval", "--policy", "random", "--episodes", "1", *argv]
        r = subprocess.run(
            [str(BIN / "dsgnav"), *args], capture_output=True, text=True, timeout=120
        )
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1


def test_eval_of_a_checkpoint_names_its_training_generator(tmp_path, capsys):
    """`dsgnav eval` of a checkpoint writes the version it was trained on beside the one it
    ran under, with one stderr note when they differ (none when they agree)."""
    from dsgnav_lab.cli import build_parser
    from dsgnav_lab.evaluate import generator_note

    ck, out = tmp_path / "old.pt", tmp_path / "r.json"
    save_checkpoint(ck, GraphPolicy(ModelConfig()), ObservationConfig())  # old: version 1
    args = build_parser().parse_args(
        ["eval", "--policy", str(ck), "--scenes", "office-1", "--episodes", "1"]
        + ["--num-envs", "1", "--quiet", "--json", str(out), "--generator", "2"]
    )
    assert args.func(args) == 0
    err = capsys.readouterr().err
    assert err.count("trained on generator version 1, evaluated on version 2") == 1
    settings = json.loads(out.read_text())["settings"]
    assert (settings["generator"], settings["trained_on_generator"]) == (2, 1)
    assert generator_note(1, 1) is None
    assert generator_note(None, 2) is None  # a named policy was trained on nothing


def test_train_smoke_and_resume(tmp_path):
    """`dsgnav train` writes log, config and an atomic checkpoint; --resume continues it."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "torch_threads: 1\nppo: {num_envs: 2, batch_size: 64, minibatch_size: 32,"
        " update_epochs: 1, total_steps: 128}\nenv: {scenes: [office-1], sim: {generator: 1}}\n"
    )
    run = tmp_path / "run"
    dsgnav = str(BIN / "dsgnav")
    r = subprocess.run(
        [dsgnav, "train", str(cfg), "--out", str(run), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["global_step"] == 128
    ck = load_checkpoint(run / "checkpoint.pt")
    assert ck.raw["global_step"] == 128 and ck.raw["update"] == 1
    for name in ("checkpoint.pt", "policy.pt"):  # the version the config asked for
        assert load_checkpoint(run / name).raw["generator_version"] == 1
    r = subprocess.run(  # a finished run extended: only the step count differs
        [dsgnav, "train", str(cfg), "--out", str(run), "--resume", "--steps", "256", "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert load_checkpoint(run / "checkpoint.pt").raw["global_step"] == 256
    rows = (run / "train_log.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 4  # header + 2 updates + 2 resumed updates
    assert not list(run.glob(".checkpoint.pt.*"))  # no temp file left behind


def test_committed_v1_model_matches_its_config_and_eval():
    """models/dsgnav_gcn_v1/policy.pt loads, was trained from configs/gcn_default.yaml for 10^6
    steps, and its eval JSON holds 50 episodes on each of office-5..7."""
    from dsgnav.config import from_dict, load_yaml
    from dsgnav_lab.train_config import TrainConfig

    repo = Path(__file__).resolve().parents[1]
    ck = load_checkpoint(repo / "models/dsgnav_gcn_v1/policy.pt")
    cfg = load_yaml(TrainConfig, repo / "configs/gcn_default.yaml")
    stored = ck.raw["train_config"]  # typed: new fields default; the run predates versions
    stored["env"]["sim"].setdefault("generator", ck.generator)
    assert ck.generator == 1 == cfg.env.sim.generator
    assert from_dict(TrainConfig, stored) == cfg
    assert ck.raw["global_step"] >= cfg.ppo.total_steps
    assert ck.observation == cfg.env.observation
    rep = json.loads((repo / "models/dsgnav_gcn_v1/eval_office5-7.json").read_text())
    assert {s: v["episodes"] for s, v in rep["scenes"].items()} == {
        "office-5": 50,
        "office-6": 50,
        "office-7": 50,
    }


@pytest.mark.parametrize("name", ["dsgnav_gcn", "dsgnav_gcn_r1"])
def test_committed_model_is_the_best_validation_seed_of_its_config(name: str):
    """models/NAME/ holds the training seed of configs/NAME.yaml with the best validation
    score (not the best test score), with the config, log and reports it was trained and
    evaluated with; every seed's files lie in seeds/seedN/ (the new proposed model and
    round 1's, kept)."""
    from dataclasses import replace

    from dsgnav.config import from_dict, load_yaml
    from dsgnav_lab.train_config import TrainConfig

    repo = Path(__file__).resolve().parents[1]
    model = repo / "models" / name
    cfg = load_yaml(TrainConfig, repo / "configs" / f"{name}.yaml")
    val = {}
    for seed_dir in sorted((model / "seeds").iterdir()):
        seed = int(seed_dir.name.removeprefix("seed"))
        rep = json.loads((seed_dir / "eval_validation.json").read_text())
        assert rep["settings"]["scenes"] == [f"gen-{3000 + i}" for i in range(10)]
        val[seed] = rep["overall"]["targets_found_pct"]["mean"]
        ck = load_checkpoint(seed_dir / "policy.pt")
        seeded = replace(cfg, ppo=replace(cfg.ppo, seed=seed))
        assert from_dict(TrainConfig, ck.raw["train_config"]) == seeded
        assert load_yaml(TrainConfig, seed_dir / "train_config.yaml") == seeded
        assert ck.raw["global_step"] >= cfg.ppo.total_steps and ck.generator == 2
    assert sorted(val) == [0, 1, 2]
    best = max(val, key=val.get)
    for name in ("policy.pt", "train_config.yaml", "train_log.csv", "eval_office5-7.json"):
        assert (model / name).read_bytes() == (model / "seeds" / f"seed{best}" / name).read_bytes()
    rep = json.loads((model / "eval_office5-7.json").read_text())
    assert {s: v["episodes"] for s, v in rep["scenes"].items()} == {
        "office-5": 50,
        "office-6": 50,
        "office-7": 50,
    }

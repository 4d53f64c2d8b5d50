"""Rollouts on Ray (issue 14): the batch does not depend on the split, faults, shutdown.

The fast tests run the workers in-process (`RolloutWorker` is plain Python); the slow
ones start an embedded local Ray (`ray.init(num_cpus=2)`: the machine has 2 cores).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import pickle
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import torch

from dsgnav_lab.distributed import RolloutWorker, object_search_envs, split_envs
from dsgnav_lab.env import EnvConfig
from dsgnav_lab.ppo import PPOConfig, seed_everything, train, update_seed
from dsgnav_lab.rollout import RolloutBuffer, RolloutCollector, merge_buffers
from dsgnav_lab.train_config import TrainConfig, build_model
from policy_node.atarinet import VisuomotorConfig
from policy_node.model import ModelConfig
from sim_node.sim import SimConfig

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"

# 4 environments, 16 steps each, 10-step episodes: every environment finishes one
# episode (truncated) and starts the next inside the first batch.
TINY_SIM = SimConfig(sensors=(), max_steps=10)


def gcn_config(**ppo) -> TrainConfig:
    p = {"num_envs": 4, "batch_size": 64, "minibatch_size": 32, "update_epochs": 1} | ppo
    return TrainConfig(
        ppo=PPOConfig(total_steps=p.pop("total_steps", 128), **p),
        model=ModelConfig(gcn_channels=16, mlp_hidden=(64,)),
        env=EnvConfig(scenes=("office-1", "office-2"), sim=TINY_SIM),
        torch_threads=1,
    )


def esdf_config() -> TrainConfig:
    return TrainConfig(
        ppo=PPOConfig(
            total_steps=128,
            num_envs=4,
            batch_size=64,
            minibatch_size=32,
            update_epochs=1,
            seq_len=8,
        ),
        visuomotor=VisuomotorConfig(hidden=64, gru=32),
        env=EnvConfig(scenes=("office-1", "office-2"), sim=TINY_SIM, visual="esdf"),
        torch_threads=1,
    )


CONFIGS = {"gcn": gcn_config, "esdf": esdf_config}


def in_process_batch(cfg: TrainConfig) -> tuple[torch.nn.Module, RolloutBuffer, list[dict]]:
    """The learner's network (seeded) and the first batch of the in-process collector."""
    seed_everything(cfg.ppo.seed)
    model = build_model(cfg)
    envs = object_search_envs(cfg.env, 0, cfg.ppo.num_envs)
    buffer = RolloutBuffer(cfg.ppo.rollout_steps, cfg.ppo.num_envs)
    finished = RolloutCollector(envs, model, model.collate, cfg.ppo).collect(buffer)
    return model, buffer, finished


def assert_same_batch(a: RolloutBuffer, b: RolloutBuffer, fa: list, fb: list) -> None:
    """Observations, actions, dones, episode seeds exactly; rewards exactly except where
    a truncation bootstraps gamma * V(final obs) into them; log-probs, values, advantages
    and recurrent states within 1e-6."""
    for step_a, step_b in zip(a.obs, b.obs, strict=True):
        for oa, ob in zip(step_a, step_b, strict=True):
            da = dataclasses.asdict(oa) if dataclasses.is_dataclass(oa) else oa
            db = dataclasses.asdict(ob) if dataclasses.is_dataclass(ob) else ob
            assert da.keys() == db.keys()
            for k in da:
                assert np.array_equal(da[k], db[k]), k
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.episode_starts, b.episode_starts)
    np.testing.assert_array_equal(a.next_episode_start, b.next_episode_start)
    assert a.episode_seeds is not None
    np.testing.assert_array_equal(a.episode_seeds, b.episode_seeds)
    # the episode seed changes inside the batch: episodes ended and new ones began
    assert (a.episode_seeds[0] != a.episode_seeds[-1]).all()
    boot = np.zeros_like(a.episode_starts)
    boot[:-1] = a.episode_starts[1:]
    boot[-1] = a.next_episode_start
    np.testing.assert_array_equal(a.rewards[~boot], b.rewards[~boot])
    np.testing.assert_allclose(a.rewards[boot], b.rewards[boot], rtol=0, atol=1e-6)
    for name in ("logprobs", "values", "next_value", "advantages", "returns"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-6)
    for name in ("room_types", "privileged"):  # ground truth recorded per step: exact
        assert (getattr(a, name) is None) == (getattr(b, name) is None), name
        if getattr(a, name) is not None:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert (a.states is None) == (b.states is None)
    if a.states is not None:
        assert a.states.abs().sum() > 0  # the GRU state moved
        torch.testing.assert_close(a.states, b.states, rtol=0, atol=1e-6)
    key = lambda e: (e["env"], e["seed"])  # noqa: E731
    assert len(fa) == len(fb) == a.num_envs
    for ea, eb in zip(sorted(fa, key=key), sorted(fb, key=key), strict=True):
        assert (ea["env"], ea["seed"], ea["length"]) == (eb["env"], eb["seed"], eb["length"])
        assert ea["return"] == eb["return"]


# ---- fast: workers in-process ---------------------------------------------------------------


def test_split_envs_tiles_the_environments() -> None:
    assert split_envs(8, 2) == [(0, 4), (4, 4)]
    assert split_envs(7, 3) == [(0, 3), (3, 2), (5, 2)]
    with pytest.raises(ValueError, match="workers"):
        split_envs(2, 3)


def test_gcn_batch_of_two_in_process_workers_equals_one_collector() -> None:
    """The split-invariance itself, without Ray: shares of 1 and 3 environments."""
    cfg = gcn_config()
    model, ref, ref_eps = in_process_batch(cfg)
    make_envs = functools.partial(object_search_envs, cfg.env)
    make_agent = functools.partial(build_model, cfg)
    parts, eps = [], []
    for first, n in ((0, 1), (1, 3)):
        w = RolloutWorker(make_envs, make_agent, cfg.ppo, first, n)
        part, finished = w.collect(model.state_dict(), 0)
        parts.append(part)
        eps += finished
    merged = merge_buffers(RolloutBuffer(ref.num_steps, ref.num_envs), parts)
    merged.compute_advantages(cfg.ppo.gamma, cfg.ppo.gae_lambda)
    assert_same_batch(ref, merged, ref_eps, eps)
    # as Ray ships it: pickled with the observations packed into flat arrays
    assert_same_batch(ref, pickle.loads(pickle.dumps(merged)), ref_eps, eps)


def test_privileged_critic_batch_of_two_in_process_workers_equals_one_collector() -> None:
    """An asymmetric critic's privileged inputs travel with the workers' buffers: the
    merged batch holds the in-process collector's, exactly, and the same values."""
    from dsgnav_lab.privileged import PRIVILEGED_SIZE

    model_cfg = ModelConfig(gcn_channels=16, mlp_hidden=(64,), critic_privileged=PRIVILEGED_SIZE)
    cfg = dataclasses.replace(gcn_config(), model=model_cfg)
    model, ref, ref_eps = in_process_batch(cfg)
    assert ref.privileged is not None and ref.privileged.shape == (16, 4, PRIVILEGED_SIZE)
    assert ref.room_types is not None
    make_envs = functools.partial(object_search_envs, cfg.env)
    make_agent = functools.partial(build_model, cfg)
    parts, eps = [], []
    for first, n in ((0, 3), (3, 1)):
        w = RolloutWorker(make_envs, make_agent, cfg.ppo, first, n)
        part, finished = w.collect(model.state_dict(), 0)
        parts.append(pickle.loads(pickle.dumps(part)))  # as Ray ships it
        eps += finished
    merged = merge_buffers(RolloutBuffer(ref.num_steps, ref.num_envs), parts)
    merged.compute_advantages(cfg.ppo.gamma, cfg.ppo.gae_lambda)
    assert_same_batch(ref, merged, ref_eps, eps)


def test_a_fresh_worker_asked_for_a_later_update_reseeds_from_seed_and_update() -> None:
    """What a restarted actor does: environments from (update_seed(seed, u), index)."""
    cfg = gcn_config()
    make_envs = functools.partial(object_search_envs, cfg.env)
    w = RolloutWorker(make_envs, functools.partial(build_model, cfg), cfg.ppo, 2, 2)
    model = build_model(cfg)
    buffer, _ = w.collect(model.state_dict(), 3)
    assert w.reseeded_updates() == [3]
    envs = make_envs(2, 2)
    _, infos = envs.reset(seed=update_seed(cfg.ppo.seed, 3))
    np.testing.assert_array_equal(buffer.episode_seeds[0], infos["episode_seed"])
    assert buffer.episode_starts[0].all()
    w.collect(model.state_dict(), 4)  # the update it expects now: no re-seed
    assert w.reseeded_updates() == [3]


def run_cli(*args: str, env: dict | None = None, **kw) -> subprocess.Popen:
    code = "import sys; from dsgnav_lab.cli import main; sys.exit(main(sys.argv[1:]))"
    e = os.environ | {"PYTHONPATH": str(SRC)} | (env or {})
    return subprocess.Popen([sys.executable, "-c", code, *args], env=e, cwd=REPO, **kw)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--workers", "2"], "--workers: only with --ray"),
        (["--ray-address", "10.0.0.1:6379"], "--ray-address: only with --ray"),
        (["--ray", "--workers", "9", "--num-envs", "8"], "--workers: must be in 1..num_envs (8)"),
    ],
)
def test_train_refuses_bad_ray_flags_in_one_line(args, message, tmp_path, capsys) -> None:
    from dsgnav_lab.cli import main

    assert main(["train", "default", "--out", str(tmp_path / "r"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_without_ray_nothing_imports_ray() -> None:
    code = (
        "import sys; import dsgnav_lab.cli, dsgnav_lab.train, dsgnav_lab.distributed, "
        "dsgnav_lab.experiment, dsgnav_lab.bench.train; print('ray' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=os.environ | {"PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == "False"


# ---- slow: an embedded local Ray ------------------------------------------------------------


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    # the fault test's crashing envs live in this module, which the workers cannot import
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield ray
    ray.shutdown()


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["gcn", "esdf"])
def test_first_batch_of_two_ray_workers_equals_the_in_process_collector(local_ray, policy) -> None:
    from dsgnav_lab.distributed import RayCollector

    cfg = CONFIGS[policy]()
    model, ref, ref_eps = in_process_batch(cfg)
    make_envs = functools.partial(object_search_envs, cfg.env)
    collector = RayCollector(model, make_envs, functools.partial(build_model, cfg), cfg.ppo, 2)
    try:
        buffer = RolloutBuffer(cfg.ppo.rollout_steps, cfg.ppo.num_envs)
        eps = collector.collect(buffer)
    finally:
        collector.close()
    assert collector.global_step == cfg.ppo.batch_size
    assert_same_batch(ref, buffer, ref_eps, eps)


class CrashOnce:
    """The training envs, except that the first process to reach `crash_step` steps of
    environment `env` in update 1 exits (a worker dying mid-rollout); the marker file
    keeps the restarted actor from dying again."""

    def __init__(self, env_config, marker: str, first_env: int, num_envs: int) -> None:
        self.envs = object_search_envs(env_config, first_env, num_envs)
        self.marker, self.first_env, self.num_envs = marker, first_env, num_envs
        self.metadata, self.steps = self.envs.metadata, 0

    def reset(self, seed=None):
        return self.envs.reset(seed=seed)

    def step(self, actions):
        self.steps += 1
        rollout = 16  # steps per environment and update
        if self.first_env == 0 and self.steps == rollout + 5 and not os.path.exists(self.marker):
            Path(self.marker).write_text(str(os.getpid()))
            os._exit(1)
        return self.envs.step(actions)


@pytest.mark.slow
def test_a_worker_killed_mid_rollout_is_restarted_and_training_finishes(local_ray, tmp_path):
    from dsgnav_lab.distributed import RayCollector

    cfg = gcn_config(total_steps=64 * 3)
    seed_everything(0)
    model = build_model(cfg)
    marker = str(tmp_path / "crashed")
    make_envs = functools.partial(CrashOnce, cfg.env, marker)
    made: list[RayCollector] = []

    def make_collector(config, start_update):
        made.append(RayCollector(model, make_envs, functools.partial(build_model, cfg), config, 2))
        return made[0]

    updates: list[int] = []
    train(cfg.ppo, None, model, model.collate, on_update=lambda u, s, e: updates.append(u),
          make_collector=make_collector)  # fmt: skip
    collector = made[0]
    try:
        assert updates == [0, 1, 2]
        assert os.path.exists(marker) and collector.restarts == 1
        # the restarted actor re-seeded its environments at the update it redid
        assert local_ray.get(collector.actors[0].reseeded_updates.remote()) == [1]
        assert local_ray.get(collector.actors[1].reseeded_updates.remote()) == []
        assert int(Path(marker).read_text()) != local_ray.get(collector.actors[0].pid.remote())
    finally:
        collector.close()


def marked_processes(mark: str, exclude: tuple[int, ...] = ()) -> list[str]:
    """Live processes whose environment holds DSGNAV_TEST_MARK=mark (Ray's children
    inherit it from the driver), as 'pid name'."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) in exclude:
            continue
        try:
            if f"DSGNAV_TEST_MARK={mark}".encode() in (d / "environ").read_bytes().split(b"\0"):
                state = (d / "stat").read_text().split(") ")[1][0]
                if state != "Z":
                    found.append(f"{d.name} {(d / 'comm').read_text().strip()}")
        except OSError:
            continue
    return found


def wait_none_left(mark: str, exclude: tuple[int, ...] = (), timeout: float = 15.0) -> list[str]:
    deadline = time.monotonic() + timeout
    while (left := marked_processes(mark, exclude)) and time.monotonic() < deadline:
        time.sleep(0.5)
    return left


@pytest.mark.slow
def test_no_ray_process_is_left_after_ray_shutdown() -> None:
    mark = uuid.uuid4().hex
    code = (
        "import sys, ray\n"
        "ray.init(num_cpus=2, include_dashboard=False, logging_level='warning')\n"
        "@ray.remote\n"
        "def pid():\n"
        "    import os; return os.getpid()\n"
        "print(ray.get(pid.remote()), flush=True)\n"
        "ray.shutdown()\n"
        "print('down', flush=True)\n"
        "sys.stdin.read()\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        env=os.environ | {"DSGNAV_TEST_MARK": mark},
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        worker = int(proc.stdout.readline())
        assert proc.stdout.readline().strip() == "down"
        assert worker != proc.pid
        # the driver is still alive; everything Ray started for it is gone
        assert wait_none_left(mark, exclude=(proc.pid,)) == []
    finally:
        proc.communicate("", timeout=30)


TINY_YAML = """\
ppo: {total_steps: 1000000, num_envs: 4, batch_size: 64, minibatch_size: 32, update_epochs: 1}
model: {gcn_channels: 16, mlp_hidden: [64]}
env: {scenes: [office-1, office-2], sim: {sensors: [], max_steps: 10}}
checkpoint_every_steps: 1000000
torch_threads: 1
"""


@pytest.mark.slow
def test_ctrl_c_shuts_ray_down_and_leaves_the_last_finished_checkpoint(tmp_path) -> None:
    from policy_node.policies import load_checkpoint

    (tmp_path / "tiny.yaml").write_text(TINY_YAML)
    out, mark = tmp_path / "run", uuid.uuid4().hex
    proc = run_cli(
        "train", str(tmp_path / "tiny.yaml"), "--out", str(out), "--ray", "--workers", "2",
        "--quiet", env={"DSGNAV_TEST_MARK": mark}, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 240
        log = out / "train_log.csv"
        while time.monotonic() < deadline and proc.poll() is None:
            if log.is_file() and len(log.read_text().splitlines()) >= 3:  # 2 updates done
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.stderr.read()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0
    assert wait_none_left(mark) == [], err
    rows = log.read_text().splitlines()[1:]
    ck = load_checkpoint(out / "checkpoint.pt")
    assert ck.raw["update"] == int(rows[-1].split(",")[0])
    assert ck.raw["global_step"] == int(rows[-1].split(",")[1])
    assert json.loads(json.dumps(ck.raw["train_config"]))["ppo"]["num_envs"] == 4

    # --resume on Ray continues from that checkpoint: the log goes on at the next update
    # and step, and a second Ctrl-C again leaves the last finished update's checkpoint
    done_rows = len(rows)
    proc = run_cli(
        "train", str(tmp_path / "tiny.yaml"), "--out", str(out), "--ray", "--workers", "2",
        "--resume", "--quiet", env={"DSGNAV_TEST_MARK": mark}, stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if len(log.read_text().splitlines()) >= done_rows + 3:  # 2 more updates
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.stderr.read()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0
    assert wait_none_left(mark) == [], err
    resumed = log.read_text().splitlines()[1 + done_rows :]
    first = resumed[0].split(",")
    assert int(first[0]) == ck.raw["update"] + 1
    assert int(first[1]) == ck.raw["global_step"] + 64  # one batch further
    ck2 = load_checkpoint(out / "checkpoint.pt")
    assert ck2.raw["update"] == int(resumed[-1].split(",")[0]) > ck.raw["update"]


TWO_RUNS = """\
title: two runs
runs:
  a:
    overrides: &small
      ppo: {total_steps: 256, num_envs: 2, batch_size: 128, minibatch_size: 64, update_epochs: 1}
      model: {gcn_channels: 16, mlp_hidden: [64]}
      env: {scenes: [office-1]}
      torch_threads: 1
  b:
    overrides: {<<: *small, model: {gcn_channels: 32, mlp_hidden: [64]}}
    seeds: [1]
evals:
  - {name: a, policy: a, scenes: [office-5], episodes: 1, num_envs: 1}
  - {name: b, policy: b, scenes: [office-5], episodes: 1, num_envs: 1}
"""


@pytest.mark.slow
def test_experiment_on_ray_makes_the_same_results_table(tmp_path, monkeypatch, capsys) -> None:
    from dsgnav_lab.cli import main

    spec = tmp_path / "two.yaml"
    spec.write_text(TWO_RUNS)
    monkeypatch.chdir(REPO)
    pages = {}
    for how, extra in (("local", []), ("ray", ["--ray"])):
        runs, results = tmp_path / how / "runs", tmp_path / how / "results"
        args = ["experiment", str(spec), "--runs", str(runs), "--results", str(results)]
        assert main([*args, "--quiet", *extra]) == 0
        pages[how] = json.loads((results / "two.json").read_text())
        for row in pages[how]["rows"]:  # how it was made differs: paths, wall time
            for k in ("jobs", "commands", "wall_s"):
                row.pop(k, None)
        md = (results / "two.md").read_text()
        rows = [line.split("|") for line in md.splitlines() if line.startswith("|")]
        # "How each row was made" (6 columns): all but its wall time must agree
        pages[how + "_table"] = [r[:5] + r[6:] if len(r) == 8 else r for r in rows]
        # the in-process path names each job as it starts it, Ray's does not
        assert ("experiment: [1/" in capsys.readouterr().err) == (how == "local")
    assert pages["ray_table"] == pages["local_table"] and pages["local_table"]
    assert pages["ray"]["rows"] == pages["local"]["rows"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--ray-address", "10.0.0.1:6379"], "--ray-address: only with --ray"),
        (["--methods", "none"], "--methods: none not among"),
    ],
)
def test_bench_train_refuses_bad_ray_flags_in_one_line(args, message, capsys, monkeypatch):
    from dsgnav_lab.cli import main

    monkeypatch.chdir(REPO)
    assert main(["bench", "train", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


@pytest.mark.slow
def test_bench_ray_scaling_reports_every_mode_and_its_ratios(tmp_path) -> None:
    from dsgnav_lab.bench.train import bench_ray_scaling

    (tmp_path / "tiny.yaml").write_text(TINY_YAML)
    r = bench_ray_scaling(tmp_path / "tiny.yaml", updates=1)
    modes = ["inprocess", "ray_1", "ray_2"]
    assert list(r["rollout_steps_per_s"]) == list(r["train_steps_per_s"]) == modes
    assert list(r["update_s_per_batch"]) == modes
    rs = r["rollout_steps_per_s"]
    assert r["scaling_2_vs_1"] == pytest.approx(rs["ray_2"] / rs["ray_1"], abs=1e-3)
    assert r["rollout_ratios"]["ray_1_vs_inprocess"] == pytest.approx(
        rs["ray_1"] / rs["inprocess"], abs=1e-3
    )
    for m in modes:  # end-to-end = one batch over rollout + learner time
        rollout_s = r["batch_size"] / rs[m]
        expect = r["batch_size"] / (rollout_s + r["update_s_per_batch"][m])
        assert r["train_steps_per_s"][m] == pytest.approx(expect, rel=0.02)
    assert r["weights_bytes_out"] > 10_000 and r["batch_bytes_back"] > r["weights_bytes_out"]
    assert r["restarts"] == 0 and len(r["loadavg_1_5_15_before"]) == 3


@pytest.mark.slow
def test_more_workers_than_the_cluster_has_cpus_is_one_error_not_a_hang(local_ray) -> None:
    from dsgnav.config import ConfigError
    from dsgnav_lab.distributed import RayCollector

    cfg = gcn_config()
    model = build_model(cfg)
    make_envs = functools.partial(object_search_envs, cfg.env)
    with pytest.raises(ConfigError, match=r"--workers: 3 x 1 CPUs do not fit the Ray cluster's 2"):
        RayCollector(model, make_envs, functools.partial(build_model, cfg), cfg.ppo, 3)

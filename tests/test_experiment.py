"""`dsgnav experiment`: a tiny spec trains, is cached, resumes after SIGKILL, and renders.

One module fixture runs the tiny experiment (two runs of 2,048 steps, one of them with
two training seeds, and three evaluation rows) the hard way: in a child process that is
SIGKILLed once run `a` wrote its first checkpoint, then again in this process, which
resumes `a` from that checkpoint and does the rest. The tests then read what it left.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from dsgnav_lab import experiment, stats
from dsgnav_lab.cli import main
from dsgnav_lab.experiment import runner
from dsgnav_lab.experiment.report import row_name

REPO = Path(__file__).resolve().parents[1]

SPEC = """\
title: tiny
runs:
  a:
    overrides: &small
      ppo: {total_steps: 2048, num_envs: 2, batch_size: 512, minibatch_size: 256,
            update_epochs: 1, learning_rate: LR}
      env: {scenes: [office-1]}
      checkpoint_every_steps: 512
      torch_threads: 1
  b:
    overrides: {<<: *small, model: {gcn_channels: 32}}
    seeds: [0, 1]
    export: EXPORT/{run}/seed{seed}
evals:
  - {name: a, policy: a, scenes: [office-5], episodes: 2, num_envs: 2}
  - {name: b, policy: b, scenes: [office-5], episodes: 2, num_envs: 2}
  - {name: random, policy: random, scenes: [office-5, office-6], episodes: 1}
  - {name: random_noisy, policy: random, scenes: [office-5, office-6], episodes: 1,
     observation: {position_noise_sd: 1.0}}
table:
  paper: {a: {targets_found_pct: 44.2}, b: {targets_found_pct: 41.9}}
  orderings: [{higher: a, lower: b}, {higher: b, lower: random, measure: collisions}]
figures:
  - {runs: [a, b], out: tiny_curves.png}
  - {runs: [b], spread: true, out: tiny_spread.png}
  - {kind: noise, rows: [random, random_noisy], x: position_noise_sd, out: tiny_noise.png,
     columns: [targets_found_pct, collisions], paper: {targets_found_pct: [44.2, 31.7]}}
  - {kind: trajectory, rows: [a, b, random], episode: 1, out: tiny_paths.png}
"""


def write_spec(d: Path, text: str = SPEC, lr: str = "0.0005") -> Path:
    d.mkdir(parents=True, exist_ok=True)
    path = d / "tiny.yaml"  # the experiment's name is the file's stem
    path.write_text(text.replace("LR", lr).replace("EXPORT", str(d.parent / "models")))
    return path


def cli(*args: str, env: dict[str, str] | None = None, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [str(Path(sys.executable).with_name("dsgnav")), *args],
        cwd=REPO,
        env={**os.environ, **(env or {})},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def wait_for(pattern: str, root: Path, proc: subprocess.Popen, timeout: float = 120.0) -> Path:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        hits = list(root.glob(pattern))
        if hits:
            return hits[0]
        if proc.poll() is not None:
            raise AssertionError(f"experiment exited early: {proc.communicate()[1][-2000:]}")
        time.sleep(0.05)
    raise AssertionError(f"no {pattern} after {timeout} s")


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("experiment")
    spec = write_spec(tmp / "spec")
    runs, results = tmp / "runs", tmp / "results"
    args = ["experiment", str(spec), "--runs", str(runs), "--results", str(results)]
    proc = cli(*args, "--quiet")
    ckpt = wait_for("a-seed0-*/checkpoint.pt", runs, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    killed = {
        "done": (ckpt.parent / "done.json").is_file(),
        "state": experiment.job_state(experiment.plan(str(spec), runs).trains[("a", 0)], "tiny"),
    }
    t0 = time.perf_counter()
    assert main([*args, "--quiet"]) == 0
    return {
        "spec": spec,
        "runs": runs,
        "results": results,
        "args": args,
        "killed": killed,
        "run_dir": ckpt.parent,
        "resume_s": time.perf_counter() - t0,
    }


def test_killed_run_resumes_from_its_checkpoint(made: dict) -> None:
    assert not made["killed"]["done"], "the kill came too late to test resuming"
    state = made["killed"]["state"]
    assert state.state == experiment.PARTIAL and 0 < state.left < 2048, state
    progress = json.loads((made["run_dir"] / "progress.json").read_text())["segments"]
    assert [s["end"] for s in progress] == ["killed", "finished"]
    assert progress[0]["start_units"] == 0 and progress[1]["start_units"] >= 512
    done = json.loads((made["run_dir"] / "done.json").read_text())
    assert done["steps"] == 2048 and done["segments"] == 2
    assert done["commit"] == experiment.git_commit()
    log = (made["run_dir"] / "train_log.csv").read_text().splitlines()
    assert log[-1].split(",")[1] == "2048"
    steps = [int(line.split(",")[1]) for line in log[1:]]
    walls = [float(line.split(",")[2]) for line in log[1:]]
    assert steps == sorted(set(steps))  # no row of the killed segment past its checkpoint
    assert walls == sorted(walls)  # the resumed segment's wall time goes on


def test_writes_page_and_json_with_seeds_and_provenance(made: dict) -> None:
    page = (made["results"] / "tiny.md").read_text()
    data = json.loads((made["results"] / "tiny.json").read_text())
    rows = {r["name"]: r for r in data["rows"]}
    assert list(rows) == ["a", "b", "random", "random_noisy"]
    assert rows["b"]["training_seeds"] == [0, 1] and set(rows["b"]["per_seed"]) == {"0", "1"}
    per = [s["overall"]["targets_found_pct"]["mean"] for s in rows["b"]["per_seed"].values()]
    assert rows["b"]["mean"]["targets_found_pct"] == pytest.approx(sum(per) / 2)
    assert rows["b"]["min"]["targets_found_pct"] == min(per)
    assert rows["random"]["per_seed"]["-"]["overall"]["episodes"] == 2
    assert rows["a"]["segments"]["train a-seed0"] == 2
    for r in rows.values():
        assert r["wall_s"] > 0 and r["commits"] == [experiment.git_commit()]
        for c in r["commands"]:
            assert f"`{c}`" in page
    assert "| b, 2 seeds |" in page and "| a, paper | 44.2 |" in page
    assert "| random | 2 x 1 (seed 0, generator v2) | - | - |" in page
    assert "(resumed 1x)" in page and "![tiny_curves.png](tiny_curves.png)" in page
    for fig in ("tiny_curves.png", "tiny_spread.png", "tiny_noise.png", "tiny_paths.png"):
        assert f"![{fig}]({fig})" in page
        assert (made["results"] / fig).stat().st_size > 1000
    trainings = {(t["run"], t["seed"]): t for t in data["trainings"]}
    assert set(trainings) == {("a", 0), ("b", 0), ("b", 1)}
    assert trainings[("a", 0)]["segments"] == 2 and trainings[("b", 1)]["segments"] == 1
    for t in trainings.values():
        assert t["steps"] == 2048 and 0 < t["cpu_s"] and 0 < t["wall_s"]
        assert f"| {t['run']} | {t['seed']} | 2,048 | {experiment.duration(t['wall_s'])} |" in page
    rates = json.loads((made["runs"] / experiment.THROUGHPUT).read_text())
    assert set(rates) == {"train:gcn", "eval:gcn", "eval:random"}


def test_a_runs_export_folder_gets_each_seeds_policy_log_and_config(made: dict) -> None:
    from dsgnav.files import current_umask

    plan = experiment.plan(str(made["spec"]), made["runs"])
    for seed in (0, 1):
        run = plan.trains[("b", seed)]
        out = made["spec"].parent.parent / "models" / "b" / f"seed{seed}"
        assert run.export == out
        for src, dst in experiment.RUN_EXPORT_FILES.items():
            assert (out / dst).read_bytes() == (run.dir / src).read_bytes()
            assert (out / dst).stat().st_mode & 0o777 == 0o666 & ~current_umask()
        assert (out / "learning_curve.png").stat().st_size > 1000
    assert plan.trains[("a", 0)].export is None


def test_adopts_an_exported_training_and_evaluates_it_as_trained(
    made: dict, tmp_path: Path, capsys, monkeypatch
) -> None:
    """A fresh job cache takes run b's exported folders (what models/ holds in a clone) as
    its trainings, then evaluates them to the same episodes as the run that trained them."""
    models = made["spec"].parent.parent / "models"
    spec = tmp_path / "b.yaml"  # run b of the tiny spec, alone
    spec.write_text(
        textwrap.dedent(f"""\
        runs:
          b:
            overrides:
              ppo: {{total_steps: 2048, num_envs: 2, batch_size: 512, minibatch_size: 256,
                    update_epochs: 1, learning_rate: 0.0005}}
              env: {{scenes: [office-1]}}
              checkpoint_every_steps: 512
              torch_threads: 1
              model: {{gcn_channels: 32}}
            seeds: [0, 1]
            export: {models}/{{run}}/seed{{seed}}
        evals:
          - {{name: b, policy: b, scenes: [office-5], episodes: 2, num_envs: 2}}
        """)
    )
    runs, results = tmp_path / "runs", tmp_path / "results"
    args = ["experiment", str(spec), "--runs", str(runs), "--results", str(results)]
    p = experiment.plan(str(spec), runs)
    adopted, lines = experiment.adopt_trainings(p, models, write=False)
    assert adopted == {p.trains[("b", k)].key: models / "b" / f"seed{k}" for k in (0, 1)}
    assert lines == [
        f"experiment: would adopt {models / 'b' / f'seed{k}'} (uncommitted) as train b-seed{k}"
        for k in (0, 1)
    ]
    assert not runs.exists(), "a dry run writes nothing"
    # what is compared: the config, the step policy.pt was saved at, the log's last step
    job = p.trains[("b", 0)]
    bad = tmp_path / "bad"
    for name in ("lr", "log", "short", "v1"):
        (bad / name).mkdir(parents=True)
        for f in experiment.RUN_EXPORT_FILES.values():
            (bad / name / f).write_bytes((models / "b" / "seed0" / f).read_bytes())
    cfg = bad / "lr" / "train_config.yaml"
    cfg.write_text(cfg.read_text().replace("learning_rate: 0.0005", "learning_rate: 0.001"))
    log = bad / "log" / "train_log.csv"
    log.write_text("".join(log.read_text().splitlines(keepends=True)[:-1]))
    (bad / "short" / "train_log.csv").unlink()
    # a checkpoint from before the generator versions: its config reads today's default
    raw = torch.load(bad / "v1" / "policy.pt", weights_only=False)
    del raw["generator_version"]
    torch.save(raw, bad / "v1" / "policy.pt")
    names = ("lr", "log", "short", "v1")
    problems = {n: experiment.train_adoption_problems(job, bad / n) for n in names}
    assert problems["lr"] == ["train_config.yaml: ppo.learning_rate: 0.001 -> 0.0005"]
    assert problems["log"] == ["train_log.csv ends at step 1,536, policy.pt at step 2,048"]
    assert problems["short"] == ["no train_log.csv"]
    assert problems["v1"] == ["policy.pt was trained on office generator v1, the job's is v2"]
    assert experiment.train_adoption_problems(job, models / "b" / "seed1") != []  # seed 1's
    assert experiment.train_adoption_problems(job, models / "b" / "seed0", True) == [
        "an evaluation of this spec reads its checkpoint.pt (`weights: checkpoint`), "
        "which is not there"
    ]

    real = runner.run_job

    def no_training(job_dir: Path, quiet: bool = False) -> dict:
        meta = json.loads((job_dir / "job.json").read_text())
        assert meta["kind"] == "eval", "an adopted run was trained"
        return real(job_dir, quiet)

    monkeypatch.setattr(runner, "run_job", no_training)
    assert main([*args, "--adopt", str(models), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert f"experiment: adopted {models / 'b' / 'seed1'} (uncommitted) as train b-seed1" in err
    p = experiment.plan(str(spec), runs)
    first = experiment.plan(str(made["spec"]), made["runs"])
    rows = []
    for k in (0, 1):
        job, theirs = p.trains[("b", k)], first.trains[("b", k)]
        assert job.dir.parent == runs and experiment.job_state(job, "tiny").done
        for f in ("policy.pt", "config.yaml", "train_log.csv"):
            assert (job.dir / f).read_bytes() == (theirs.dir / f).read_bytes()
        done = json.loads((job.dir / "done.json").read_text())
        assert done["adopted_from"] == str(models / "b" / f"seed{k}") and done["cpu_s"] is None
        log_wall = float((theirs.dir / "train_log.csv").read_text().splitlines()[-1].split(",")[2])
        assert done["steps"] == 2048 and done["wall_s"] == log_wall
        rows.append(f"| b | {k} | 2,048 | {experiment.duration(log_wall)} (its log) | - | ")
        mine = json.loads((p.rows[0].evals[k].dir / "eval.json").read_text())
        ran = json.loads((first.rows[1].evals[k].dir / "eval.json").read_text())
        assert mine["policy"] == str(job.dir / "policy.pt")
        assert mine["episodes"] == ran["episodes"] and mine["overall"] == ran["overall"]
    page = (results / "b.md").read_text()
    for k, row in enumerate(rows):
        assert (
            f"{row}adopted from {models / 'b' / f'seed{k}'} | uncommitted (policy.pt's) |" in page
        )
    # a report names its policy by the job cache it was made in (runs/<job>/policy.pt):
    # a clone run with --runs elsewhere adopts it too, the training's key and file the same
    shared = tmp_path / "shared"
    shutil.copytree(models / "b", shared / "b")
    for k in (0, 1):
        report = (p.rows[0].evals[k].dir / "eval.json").read_bytes()
        (shared / "b" / f"seed{k}" / "eval.json").write_bytes(report)
    elsewhere = experiment.plan(str(spec), tmp_path / "elsewhere")
    adopted, lines = experiment.adopt(elsewhere, shared, write=False)
    assert {elsewhere.rows[0].evals[k].key for k in (0, 1)} <= set(adopted), lines


def test_an_adopted_trainings_checkpoint_row_is_adopted_from_its_report(
    made: dict, tmp_path: Path
) -> None:
    """An export holds no checkpoint.pt: a training whose `weights: checkpoint` row is
    still to run is refused (that row could not run), and adopted once that row's report
    is there to be adopted too (a previous clone's export at the same paths)."""
    import shutil

    from dsgnav_lab.evaluate import evaluate
    from policy_node.spec import resolve_policy

    source = tmp_path / "source"
    for k in (0, 1):
        shutil.copytree(made["spec"].parent.parent / "models" / "b" / f"seed{k}", source / f"b{k}")
    spec = tmp_path / "ckpt.yaml"
    spec.write_text(
        textwrap.dedent(f"""\
        runs:
          b:
            overrides:
              ppo: {{total_steps: 2048, num_envs: 2, batch_size: 512, minibatch_size: 256,
                    update_epochs: 1, learning_rate: 0.0005}}
              env: {{scenes: [office-1]}}
              checkpoint_every_steps: 512
              torch_threads: 1
              model: {{gcn_channels: 32}}
            seeds: [0, 1]
        evals:
          - {{name: b_ckpt, policy: b, weights: checkpoint, scenes: [office-5], episodes: 2,
              num_envs: 2, export: '{source}/reports/{{name}}_{{train_seed}}.json'}}
        """)
    )
    p = experiment.plan(str(spec), tmp_path / "runs")
    adopted, lines = experiment.adopt(p, source, write=False)
    assert adopted == {}
    reason = "reads its checkpoint.pt (`weights: checkpoint`), which is not there"
    assert len(lines) == 2 and all(reason in line for line in lines), lines
    first = experiment.plan(str(made["spec"]), made["runs"])
    for k in (0, 1):  # the reports of checkpoint.pt as a clone at these paths wrote them
        ckpt = first.trains[("b", k)].dir / "checkpoint.pt"
        report = evaluate(
            resolve_policy(str(ckpt)), ["office-5"], episodes=2, num_envs=2, quiet=True
        )
        report["policy"] = p.rows[0].evals[k].work["policy"]
        p.rows[0].evals[k].export.parent.mkdir(exist_ok=True)
        p.rows[0].evals[k].export.write_text(json.dumps(report))
    adopted, lines = experiment.adopt(p, source)
    assert len(adopted) == 4, lines
    assert f"experiment: adopted {source / 'b1'} (uncommitted) as train b-seed1" in lines
    note = "checkpoint.pt matched by its path (not kept by the adopted training)"
    assert sum(note in line and "as eval b_ckpt-seed" in line for line in lines) == 2, lines
    assert all(experiment.job_state(j, "ckpt").done for j in p.jobs)
    assert not (p.trains[("b", 0)].dir / "checkpoint.pt").exists()


def test_page_checks_the_papers_orderings(made: dict) -> None:
    page = (made["results"] / "tiny.md").read_text()
    data = json.loads((made["results"] / "tiny.json").read_text())
    rows = {r["name"]: r for r in data["rows"]}
    first, second = data["orderings"]
    assert (first["higher"], first["lower"], first["paper"]) == ("a", "b", [44.2, 41.9])
    want = rows["a"]["mean"]["targets_found_pct"] - rows["b"]["mean"]["targets_found_pct"]
    assert first["difference"] == pytest.approx(want)
    lo, hi = first["difference_ci95"]
    assert lo <= first["difference"] <= hi
    assert second["measure"] == "collisions" and second["paper"] == [None, None]
    for o in (first, second):
        assert o["verdict"] == stats.ordering_verdict(*o["difference_ci95"])
    assert "### The paper's orderings, here" in page
    assert "| a > b | Targets found % | 44.2 > 41.9 |" in page
    assert f"| {first['verdict']} |" in page


def test_difference_ci_counts_the_spread_over_training_seeds() -> None:
    rng = np.random.default_rng(0)
    hi_rows = [rng.normal(10, 1, 150) for _ in range(3)]
    lo_rows = [rng.normal(5, 1, 150) for _ in range(3)]
    diff, lo, hi = stats.difference_ci(hi_rows, lo_rows)
    assert lo < diff < hi and stats.ordering_verdict(lo, hi) == "holds"
    assert stats.ordering_verdict(*stats.difference_ci(lo_rows, hi_rows)[1:]) == "reversed"
    assert stats.ordering_verdict(*stats.difference_ci(hi_rows, hi_rows)[1:]) == "within noise"
    # seeds that disagree (means 8, 9, 16) against a steady row at 10: pooled as 450
    # episodes the +1 would look certain; counted by seed it is within noise
    spread = [np.full(150, m) + rng.normal(0, 0.1, 150) for m in (8.0, 9.0, 16.0)]
    steady = [np.full(150, 10.0)]
    diff, lo, hi = stats.difference_ci(spread, steady)
    assert diff == pytest.approx(1.0, abs=0.05)
    assert stats.ordering_verdict(lo, hi) == "within noise"
    pooled = stats.difference_ci([np.concatenate(spread)], steady)
    assert stats.ordering_verdict(*pooled[1:]) == "holds"
    with pytest.raises(ValueError, match="equally many episodes"):
        stats.difference_ci([np.ones(3), np.ones(4)], steady)


def test_the_eval_json_is_what_dsgnav_eval_writes(made: dict) -> None:
    from dsgnav_lab.evaluate import evaluate
    from policy_node.spec import resolve_policy

    job = experiment.plan(str(made["spec"]), made["runs"]).rows[2].evals[None]
    cached = json.loads((job.dir / "eval.json").read_text())
    fresh = evaluate(
        resolve_policy("random"), ["office-5", "office-6"], episodes=1, seed=0, quiet=True
    )
    assert cached == json.loads(json.dumps(fresh))


def test_a_checkpoint_weights_row_evaluates_the_runs_checkpoint(made: dict) -> None:
    """`weights: checkpoint` (issue 13's float16 check) evaluates checkpoint.pt of the same
    training, cached apart from the policy.pt row, whose key it leaves as it was; a GCN
    stores both in float32, so the episodes must be the same."""
    text = SPEC.replace(
        "  - {name: b, policy: b,",
        "  - {name: a_ckpt, policy: a, weights: checkpoint, scenes: [office-5], episodes: 2,"
        " num_envs: 2}\n  - {name: b, policy: b,",
    )
    spec = write_spec(made["spec"].parent.parent / "ckpt", text)
    before = experiment.plan(str(made["spec"]), made["runs"])
    p = experiment.plan(str(spec), made["runs"])
    a, a_ckpt = p.rows[0].evals[0], p.rows[1].evals[0]
    assert a.key == before.rows[0].evals[0].key and a_ckpt.key != a.key
    assert a_ckpt.work["policy"].endswith("checkpoint.pt") and a_ckpt.deps == a.deps
    states = {j.name: experiment.job_state(j, "tiny").state for j in p.jobs}
    assert [n for n, s in states.items() if s != experiment.DONE] == ["a_ckpt-seed0"]
    results = made["spec"].parent.parent / "ckpt_results"
    args = ["experiment", str(spec), "--runs", str(made["runs"]), "--results", str(results)]
    assert main([*args, "--quiet"]) == 0
    ran = json.loads((a_ckpt.dir / "eval.json").read_text())
    ref = json.loads((a.dir / "eval.json").read_text())
    assert ran["policy"].endswith("checkpoint.pt")
    assert ran["episodes"] == ref["episodes"] and ran["overall"] == ref["overall"]


def test_second_call_trains_and_evaluates_nothing(made: dict, monkeypatch, capsys) -> None:
    calls = []
    monkeypatch.setattr(runner, "run_job", lambda *a, **k: calls.append(a))
    before = (made["results"] / "tiny.json").read_text()
    assert main([*made["args"], "--quiet"]) == 0
    assert calls == []
    assert (made["results"] / "tiny.json").read_text() == before
    assert main([*made["args"], "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "8 jobs, 0 to run" in out and out.count("  done ") == 8


def test_one_changed_field_makes_exactly_that_run_stale(made: dict) -> None:
    text = SPEC.replace("gcn_channels: 32", "gcn_channels: 16")
    spec = write_spec(made["spec"].parent.parent / "changed", text)
    p = experiment.plan(str(spec), made["runs"])
    states = {(j.kind, j.name): experiment.job_state(j, "tiny") for j in p.jobs}
    stale = sorted(k for k, s in states.items() if s.state == experiment.STALE)
    assert stale == [
        ("eval", "b-seed0"),
        ("eval", "b-seed1"),
        ("train", "b-seed0"),
        ("train", "b-seed1"),
    ]
    assert all(s.done for k, s in states.items() if k not in stale)
    assert states[("train", "b-seed0")].detail == "model.gcn_channels: 32 -> 16"
    assert states[("eval", "b-seed0")].detail == "policy: its run changed"


def test_a_bumped_generator_version_makes_every_run_stale(made: dict) -> None:
    bump = (
        "import sim_node.layout as L; L.GENERATORS[3] = L.GENERATORS[2]; "
        "L.GENERATOR_VERSION = 3\nfrom dsgnav_lab.cli import main\n"
        f"raise SystemExit(main([*{made['args']!r}, '--dry-run']))"
    )
    out = subprocess.run(
        [sys.executable, "-c", bump], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    lines = [line.split() for line in out.stdout.splitlines()[1:] if " train " in line]
    assert len(lines) == 3 and all(w[0] == "stale" for w in lines), out.stdout
    assert "env.sim.generator: 2 -> 3" in out.stdout


@pytest.mark.parametrize(
    ("text", "error"),
    [
        ("runs: {a: {seeds: 3}}", "runs.a.seeds: expected a list"),
        ("runs: {a: {overrides: {ppo: {totl_steps: 1}}}}", "runs.a.overrides.ppo.totl_steps"),
        ("evals: [{name: x, policy: nobody}]", "evals[0].policy: 'nobody' is neither"),
        ("evals: [{name: x, policy: random, observation: {noise: 1}}]", "observation.noise"),
        ("evals: [{name: x, policy: random, scenes: [office-9]}]", "office-9"),
        ("table: {columns: [speed]}", "table.columns: 'speed' unknown"),
        (
            "evals: [{name: x, policy: random}]\nfigures: [{kind: noise, rows: [x], x: sd}]",
            "figures[0].x: 'sd' is not one of",
        ),
        (
            "evals: [{name: x, policy: random}]\nfigures: [{kind: trajectory, rows: [x], "
            "episode: -1}]",
            "figures[0].episode: must be >= 0",
        ),
        (
            "evals: [{name: x, policy: random}]\nfigures: [{kind: noise, rows: [y], "
            "x: label_corruption}]",
            "figures[0].rows: give rows of evals",
        ),
        ("tabel: {}", "tabel: unknown key"),
        ("evals: [{name: x, policy: random, weights: checkpoint}]", "evals[0].weights"),
        ("evals: [{name: x, policy: random, weights: fp16}]", "weights: 'fp16' is not"),
        ("runs: {a: {seeds: [0, 1], export: 'm/{run}'}}", "runs.a.export: 2 training seeds"),
        ("runs: {a: {export: 'm/{nope}'}}", "runs.a.export: 'm/{nope}': bad field 'nope'"),
        (
            "evals: [{name: x, policy: random}]\ntable: {orderings: [{higher: x, lower: y}]}",
            "table.orderings[0]: higher and lower must be two rows of evals",
        ),
        (
            "evals: [{name: x, policy: random}, {name: y, policy: bump}]\n"
            "table: {orderings: [{higher: x, lower: y, measure: speed}]}",
            "table.orderings[0].measure: 'speed' unknown",
        ),
        ("export: 'x/{nope}.json'\nevals: [{name: x, policy: random}]", "bad field 'nope'"),
        (
            "export: x.json\nevals: [{name: a, policy: random}, {name: b, policy: bump}]",
            "export: rows a and b both export to x.json",
        ),
    ],
)
def test_bad_spec_is_one_line_and_exit_2(tmp_path: Path, capsys, text: str, error: str) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(textwrap.dedent(text))
    assert main(["experiment", str(spec), "--runs", str(tmp_path), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert error in err and "\n" not in err, err


def test_unknown_spec_name_lists_the_known(capsys, monkeypatch) -> None:
    monkeypatch.chdir(REPO)
    assert main(["experiment", "no_such_table", "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no spec configs/experiments/no_such_table.yaml" in err
    assert "baselines" in err and "calibration" in err and "\n" not in err


def test_committed_specs_plan(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(REPO)
    specs = (
        ("baselines", 8),
        ("calibration", 24),
        ("study", 26),
        ("noise", 10),
        ("ablations", 50),
        ("ablations_r1", 36),
        ("visuomotor_grid", 20),
        ("table1", 25),
        ("study_collision", 5),
        ("learner2", 49),
        ("learner2_combos", 21),
        ("learner2_final", 23),
    )
    for name, jobs in specs:
        assert main(["experiment", name, "--runs", str(tmp_path), "--dry-run"]) == 0
        out = capsys.readouterr().out
        assert f"{jobs} jobs, {jobs} to run" in out and "estimated CPU time" in out


def test_every_committed_training_is_exported() -> None:
    """`runs/` is not committed, so a training counts across sessions only once it is
    exported (and committed): a spec run without `export:` would be retrained."""
    from dsgnav_lab.experiment import SPEC_DIR, load_spec

    specs = sorted(SPEC_DIR.glob("*.yaml"))
    assert len(specs) >= 7
    missing = [
        f"{path.stem}.{name}"
        for path in specs
        for name, run in load_spec(path).runs.items()
        if not run.export
    ]
    assert not missing, f"runs without export: {missing}"


def test_evaluations_run_as_soon_as_their_trainings_are_done(tmp_path: Path, monkeypatch) -> None:
    from dsgnav_lab.experiment import plan
    from dsgnav_lab.experiment.runner import results_first

    monkeypatch.chdir(REPO)
    jobs = plan("ablations_r1", tmp_path).jobs
    order = [f"{j.kind} {j.name}" for j in results_first(jobs)]
    assert sorted(order) == sorted(f"{j.kind} {j.name}" for j in jobs)
    assert order[:3] == ["eval explorer", "eval frontier", "eval sweeper"]  # no training
    assert order[3:9] == [
        "train proposed-seed0",
        "eval proposed-seed0",
        "eval proposed_val-seed0",
        "train proposed-seed1",
        "eval proposed-seed1",
        "eval proposed_val-seed1",
    ]
    trains = [o for o in order if o.startswith("train")]
    assert trains == [f"train {j.name}" for j in jobs if j.kind == "train"]  # order kept


@pytest.mark.slow
def test_parallel_jobs_stop_on_ctrl_c_and_resume(tmp_path: Path) -> None:
    """--jobs 2: both runs train side by side in child processes; SIGINT stops them with
    their checkpoints written; the next call resumes them and evaluates."""
    spec = write_spec(tmp_path / "spec")
    runs = tmp_path / "runs"
    args = [
        "experiment",
        str(spec),
        "--runs",
        str(runs),
        "--results",
        str(tmp_path / "out"),
        "--jobs",
        "2",
    ]
    proc = cli(*args, "--quiet")
    wait_for("b-seed0-*/checkpoint.pt", runs, proc)
    wait_for("a-seed0-*/checkpoint.pt", runs, proc)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    p = experiment.plan(str(spec), runs)
    states = [experiment.job_state(j, "tiny").state for j in p.trains.values()]
    assert experiment.PARTIAL in states
    assert main([*args, "--quiet"]) == 0
    for job in p.jobs:
        assert experiment.job_state(job, "tiny").done


LONG_EVAL = """\
title: long
evals:
  - {name: random, policy: random, scenes: [office-5, office-6], episodes: 300}
"""


def test_a_background_experiment_stops_its_evaluation_at_once(tmp_path: Path) -> None:
    """Started with SIGINT ignored (a script's `dsgnav experiment ... &`), SIGTERM stops
    it: the parent asks its jobs to stop with SIGINT, and an evaluation must take that
    too (it ignored it and ran on: the parent killed it 60 s later)."""
    spec = write_spec(tmp_path / "spec", LONG_EVAL)
    runs = tmp_path / "runs"
    args = ["experiment", str(spec), "--runs", str(runs), "--results", str(tmp_path / "out")]

    def ignore_sigint() -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    proc = cli(*args, "--jobs", "2", "--quiet", preexec_fn=ignore_sigint)
    first = wait_for("eval/random-*/scenes/office-5.json", runs, proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 130
    # stopped inside the second scene: the old code evaluated office-6 to its end (its
    # scene file written, ~10 s on a quiet machine) or was killed 60 s later; a check of
    # where it stopped, not of how long it took, holds on a loaded machine too
    assert not (first.parent / "office-6.json").exists()
    progress = json.loads((first.parent.parent / "progress.json").read_text())
    assert progress["segments"][-1]["end"] == "interrupted"
    assert not (first.parent.parent / "done.json").exists() and first.is_file()


def test_parallel_jobs_count_a_trainings_threads(tmp_path: Path, monkeypatch) -> None:
    """--jobs N is N CPUs: a training takes its torch_threads, so a 2-thread run never
    shares 2 CPUs with another job (first fit: 1-CPU jobs go on beside each other)."""
    spec = tmp_path / "cpus.yaml"
    spec.write_text(
        textwrap.dedent("""\
        runs:
          wide: {overrides: {torch_threads: 2, ppo: {total_steps: 2048}}}
          thin: {overrides: {torch_threads: 1, ppo: {total_steps: 2048}}, seeds: [0, 1]}
        evals: [{name: r, policy: random, scenes: [office-5], episodes: 1}]
        """)
    )
    p = experiment.plan(str(spec), tmp_path / "runs")
    names = {j.dir: j.name for j in p.jobs}
    live: dict = {}
    starts: list[list[str]] = []

    class Proc:  # a job process that is done on its third poll
        def __init__(self, argv: list[str], **kw) -> None:
            self.dir, self.polls, self.returncode = Path(argv[-1]), 0, None
            live[self] = names[self.dir]
            starts.append(sorted(live.values()))

        def poll(self) -> int | None:
            self.polls += 1
            if self.polls < 3:
                return None
            (self.dir / "done.json").write_text("{}")
            live.pop(self, None)
            self.returncode = 0
            return 0

    monkeypatch.setattr(runner.subprocess, "Popen", Proc)
    todo = runner.results_first(p.jobs)
    assert runner.run_jobs(p, todo, runner.SubprocessBackend(2), quiet=True) == []
    cpus = {"r": 1, "thin-seed0": 1, "thin-seed1": 1, "wide-seed0": 2}
    assert {n for live in starts for n in live} == set(cpus)  # every job ran
    assert all(sum(cpus[n] for n in live) <= 2 for live in starts), starts
    assert ["wide-seed0"] in starts and ["r", "thin-seed0"] in starts, starts


def test_calibration_table_is_rendered_by_dsgnav_lab_calibration(tmp_path: Path) -> None:
    from dsgnav_lab import calibration

    spec = tmp_path / "cal.yaml"
    spec.write_text(
        textwrap.dedent("""\
        anchors: {o: &o {group: office, scenes: [office-5], episodes: 1, num_envs: 1}}
        evals:
          - {<<: *o, name: office_oracle_v2, label: oracle, policy: oracle}
          - {<<: *o, name: office_sweeper_v2, label: sweeper, policy: sweeper}
          - {<<: *o, name: office_random_v2, label: random, policy: random}
        table: {kind: calibration, floor: true}
        """)
    )
    args = [str(spec), "--runs", str(tmp_path / "runs"), "--results", str(tmp_path)]
    assert main(["experiment", *args, "--quiet"]) == 0
    page = (tmp_path / "cal.md").read_text()
    p = experiment.plan(str(spec), tmp_path / "runs")
    root = tmp_path / "calib" / "v2"
    root.mkdir(parents=True)
    for r in p.rows:
        (root / f"office_{r.spec.label}.json").symlink_to(r.evals[None].dir / "eval.json")
    assert calibration.agents_table(root.parent, (2,), "office") in page
    assert "### Bands, generator v2" in page and "| oracle pooled office >= 70 |" in page
    assert calibration.floor_table((2,), ["office-5"]) in page
    assert "random `office_random_v2`" in page


# ---- adopting the reports `dsgnav eval` already wrote; exporting ----------------------------


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny `dsgnav eval --json` report: random on office-5, 2 episodes, seed 0."""
    out = tmp_path_factory.mktemp("reports") / "v2" / "random.json"
    args = ["--scenes", "office-5", "--episodes", "2", "--quiet", "--json", str(out)]
    assert main(["eval", "--policy", "random", *args]) == 0
    return out


def test_adopts_a_matching_report_and_exports_it(
    report: Path, tmp_path: Path, capsys, monkeypatch
) -> None:
    spec = tmp_path / "adopt.yaml"
    spec.write_text(
        f"export: {tmp_path}/out/v{{generator}}/{{name}}.json\n"
        "evals: [{name: r, policy: random, scenes: [office-5], episodes: 2}]\n"
    )
    runs, results = tmp_path / "runs", tmp_path / "results"
    args = ["experiment", str(spec), "--runs", str(runs), "--results", str(results)]
    adopt = ["--adopt", str(report.parent.parent)]
    assert main([*args, *adopt, "--dry-run"]) == 0
    out, err = capsys.readouterr()
    assert "1 jobs, 0 to run" in out and f"  done {' ' * 16}eval  r " in out
    assert f"(would adopt {report})" in out and f"would adopt {report} (uncommitted)" in err
    assert not runs.exists(), "a dry run writes nothing"

    def no_run(*a, **k):
        raise AssertionError("an adopted evaluation was run")

    monkeypatch.setattr(runner, "run_job", no_run)
    assert main([*args, *adopt, "--quiet"]) == 0
    err = capsys.readouterr().err
    assert f"experiment: adopted {report} (uncommitted) as eval r\n" in err
    exported = tmp_path / "out" / "v2" / "r.json"
    assert f"experiment: exported {exported}" in err
    p = experiment.plan(str(spec), runs)
    job = p.rows[0].evals[None]
    assert (job.dir / "eval.json").read_bytes() == report.read_bytes()
    assert exported.read_bytes() == report.read_bytes()
    done = json.loads((job.dir / "done.json").read_text())
    assert done["adopted_from"] == str(report) and done["commit"] == "uncommitted"
    assert done["wall_s"] is None and done["cpu_s"] is None and done["episodes"] == 2
    page = (results / "adopt.md").read_text()
    assert "| r | 1 x 2 (seed 0, generator v2) | - | - | unknown (adopted) |" in page
    assert f"; adopted: `{report}` (uncommitted)" in page
    assert json.loads((results / "adopt.json").read_text())["rows"][0]["wall_s"] is None
    # later calls: the job is done (adopted), the export is not rewritten
    assert main([*args, "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "1 jobs, 0 to run" in out and f"(adopted from {report})" in out
    before = exported.stat().st_mtime_ns
    assert experiment.export(p) == [] and exported.stat().st_mtime_ns == before
    exported.write_text("{}")
    assert experiment.export(p) == [exported]
    assert exported.read_bytes() == report.read_bytes()


def test_refuses_a_report_of_other_settings(report: Path, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(REPO)  # the checkpoint path of the spec and of the report
    spec = tmp_path / "refuse.yaml"
    spec.write_text(
        textwrap.dedent("""\
        anchors: {r: &r {policy: random, scenes: [office-5], episodes: 2}}
        evals:
          - {<<: *r, name: seed1, seed: 1}
          - {<<: *r, name: three, episodes: 3}
          - {<<: *r, name: envs, num_envs: 2}
          - {<<: *r, name: gcn, policy: models/dsgnav_gcn_v1/policy.pt}
        """)
    )
    data = json.loads(report.read_text())
    reports = tmp_path / "reports"
    reports.mkdir()
    (reports / "random.json").write_text(report.read_text())
    learned = {**data, "policy": "models/dsgnav_gcn_v1/policy.pt"}
    learned["settings"] = {**data["settings"], "num_envs": 4}
    (reports / "gcn.json").write_text(json.dumps(learned))
    p = experiment.plan(str(spec), tmp_path / "runs")
    adopted, lines = experiment.adopt(p, reports, write=False)
    jobs = {j.name: j for j in p.jobs}
    assert list(adopted) == [jobs["envs"].key]
    assert lines == [
        f"experiment: refused {reports / 'random.json'} for eval seed1: seed 0, the job's 1",
        f"experiment: refused {reports / 'random.json'} for eval three: episodes 2, the job's 3",
        f"experiment: would adopt {reports / 'random.json'} (uncommitted) as eval envs; "
        "num_envs 8 (the job's 2: a scripted policy's episodes do not depend on it)",
        f"experiment: refused {reports / 'gcn.json'} for eval gcn: num_envs 4, the job's 8: a "
        "learned policy's batched inference can change its sampled actions",
    ]
    assert not (tmp_path / "runs").exists()
    # every episode is checked: its scene and seed in order, and the actions digest
    tampered = json.loads(report.read_text())
    tampered["episodes"][1]["seed"] = 7
    problems, _ = experiment.adoption_problems(jobs["envs"], tampered)
    assert problems == [
        "episode 1 is ('office-5', 7), not ('office-5', 1) (scene, episode_seed(seed, i))"
    ]
    tampered = json.loads(report.read_text())
    tampered["episodes"][0]["actions"][0] ^= 1
    problems, _ = experiment.adoption_problems(jobs["envs"], tampered)
    assert problems == ["its episodes do not give its actions_digest (edited or mixed up)"]


def test_calibration_spec_exports_the_committed_reports(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.chdir(REPO)
    p = experiment.plan("calibration", tmp_path)
    exports = {j.name: j.export for j in p.jobs}
    assert len(set(exports.values())) == 24
    assert exports["office_gcn_v2"] == Path("docs/calibration/v2/office_gcn.json")
    assert exports["gen_oracle_v1"] == Path("docs/calibration/v1/gen_oracle.json")


def test_a_new_field_at_its_neutral_value_keeps_the_cached_key(tmp_path: Path) -> None:
    """NEUTRAL_FIELDS: a config that names ppo.seq_len: 0 (what the code did before the
    field) is keyed as one that does not; another value is another key."""
    text = (
        "runs:\n"
        "  plain: {}\n"
        "  neutral: {overrides: {ppo: {seq_len: 0}}}\n"
        "  other: {overrides: {ppo: {seq_len: 8}}}\n"
    )
    p = experiment.plan(str(write_spec(tmp_path, text)), tmp_path / "runs")
    keys = {run: job.key for (run, _), job in p.trains.items()}
    assert keys["plain"] == keys["neutral"] != keys["other"]
    assert "seq_len" not in p.trains[("plain", 0)].inputs["train_config"]["ppo"]


def test_a_privileged_row_is_labelled_so_once() -> None:
    assert row_name({"label": "sweeper", "privileged": True}) == "sweeper (privileged)"
    spec_says = {"label": "sweeper (privileged)", "privileged": True}
    assert row_name(spec_says) == "sweeper (privileged)"
    assert row_name({"label": "explorer", "privileged": False}) == "explorer"


def test_a_run_without_the_action_layer_is_estimated_as_unpruned(tmp_path: Path) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(
        "runs:\n  a: {}\n  b: {overrides: {env: {observation: {no_action_layer: true}},"
        " model: {readout: mean_pool}}}\n"
    )
    p = experiment.plan(str(spec), tmp_path)
    assert p.trains[("a", 0)].cost == "train:gcn"
    assert p.trains[("b", 0)].cost == "train:gcn_unpruned"
    gcn = experiment.cost_per_unit(tmp_path, "train:gcn")[0]
    assert experiment.cost_per_unit(tmp_path, "train:gcn_unpruned") == (1.5 * gcn, False)
    rates = {"train:gcn": {"units": 1000, "cpu_s": 2.0}}
    (tmp_path / experiment.THROUGHPUT).write_text(json.dumps(rates))
    assert experiment.cost_per_unit(tmp_path, "train:gcn_unpruned") == (0.003, False)
    rates["train:gcn_unpruned"] = {"units": 1000, "cpu_s": 4.0}
    (tmp_path / experiment.THROUGHPUT).write_text(json.dumps(rates))
    assert experiment.cost_per_unit(tmp_path, "train:gcn_unpruned") == (0.004, True)


def test_a_partial_page_shows_the_rows_done_and_names_the_rest(made: dict, tmp_path: Path) -> None:
    """`--partial`: a run `c` and a row of it not trained yet, a row `explorer` not
    evaluated: the page holds the done rows (with the replayed path table), names the
    others, keeps the orderings and curves of done rows only, and runs nothing."""
    run_c = "  c:\n    overrides: {<<: *small}\n    seeds: [5]\n"
    rows = (
        "  - {name: c, policy: c, scenes: [office-5], episodes: 2}\n"
        "  - {name: explorer, policy: explorer, scenes: [office-5], episodes: 1}\n"
    )
    text = SPEC.replace("evals:\n", run_c + "evals:\n" + rows, 1)
    text = text.replace("table:\n", "table:\n  paths: true\n", 1)
    text = text.replace("runs: [a, b], out", "runs: [a, b, c], out")
    spec = write_spec(tmp_path / "spec", text)
    shutil.copytree(made["runs"], tmp_path / "runs")
    results = tmp_path / "results"
    args = ["experiment", str(spec), "--runs", str(tmp_path / "runs"), "--results", str(results)]
    assert main([*args, "--partial"]) == 0
    page = (results / "tiny.md").read_text()
    data = json.loads((results / "tiny.json").read_text())
    assert [r["name"] for r in data["rows"]] == ["a", "b", "random", "random_noisy"]
    assert data["not_done"] == ["c", "explorer"] and "2 rows are not done yet" in page
    assert "| First step in a target room |" in page and "Where the episodes went" in page
    assert len(data["orderings"]) == 2 and (results / "tiny_curves.png").is_file()
    assert not list((tmp_path / "runs").glob("c-seed5-*/checkpoint.pt"))  # nothing ran

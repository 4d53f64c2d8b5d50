"""`dsgnav experiment NAME`: one command that reproduces a results table, cached and resumable.

A spec, `configs/experiments/NAME.yaml` (`spec`: `ExperimentSpec`, read by the one config
system), names training runs (a train config, overrides, training seeds), evaluation rows
(a policy: a run of the spec, a policy name or a checkpoint; scenes, episodes, the episode
seed, the generator version, observation overrides) and the outputs (a table, figures, the
paper's numbers). The concerns, one module each:

- `spec`: the spec's dataclasses and their checks;
- `plan`: the jobs, one training job per (run, training seed) and one evaluation job per
  (row, training seed), each with a directory in the cache under its key,

      runs/<run>-seed<k>-<key12>/          config.yaml, train_log.csv, checkpoint.pt, policy.pt
      runs/eval/<row>[-seed<k>]-<key12>/   eval.json (the report `dsgnav eval --json` writes)

  the key being the sha256 of everything a result depends on: the fully resolved
  `TrainConfig` (file + overrides + seed), or the evaluation settings with the key of the
  policy (its training job's key, a checkpoint file's sha256, a policy name); both with the
  office generator (its version and parameters) and `OBSERVATION_VERSION`. A changed input
  is a new key, so a cached result is never reused for another config; the old directory of
  the same job name makes the new one `stale`, with the fields that changed;
- `state`: each job's state and the `--dry-run` estimate of what is left
  (`runs/.throughput.json`, `default_costs.yaml` until a kind of work was measured);
- `worker`: one job in one process (`python -m dsgnav_lab.experiment.worker JOB_DIR`),
  resumable, its segments and `done.json`;
- `runner`: the jobs not done, in this process or through one scheduling loop over
  parallel processes (`--jobs N`) or Ray tasks (`--ray`);
- `adopt`: reports and exported trainings made elsewhere taken as a job's result
  (`--adopt DIR`) where they are exactly it;
- `export`: a spec's `export` patterns, the committed copies of reports and trainings;
- `report`: the results page, docs/results/NAME.md, NAME.json and figures.

This package's names below are what the command line and other code use.
"""

from dsgnav_lab.experiment.adopt import (
    adopt,
    adopt_trainings,
    adoption_problems,
    train_adoption_problems,
)
from dsgnav_lab.experiment.export import RUN_EXPORT_FILES, export
from dsgnav_lab.experiment.plan import Job, Plan, Row, plan
from dsgnav_lab.experiment.report import render
from dsgnav_lab.experiment.runner import run
from dsgnav_lab.experiment.spec import SPEC_DIR, ExperimentSpec, load_spec, spec_path
from dsgnav_lab.experiment.state import (
    DONE,
    MISSING,
    OLDER,
    PARTIAL,
    STALE,
    THROUGHPUT,
    cost_per_unit,
    dry_run,
    duration,
    git_commit,
    job_state,
)

__all__ = [
    "DONE",
    "MISSING",
    "OLDER",
    "PARTIAL",
    "RUN_EXPORT_FILES",
    "SPEC_DIR",
    "STALE",
    "THROUGHPUT",
    "ExperimentSpec",
    "Job",
    "Plan",
    "Row",
    "adopt",
    "adopt_trainings",
    "adoption_problems",
    "cost_per_unit",
    "dry_run",
    "duration",
    "export",
    "git_commit",
    "job_state",
    "load_spec",
    "plan",
    "render",
    "run",
    "spec_path",
    "train_adoption_problems",
]

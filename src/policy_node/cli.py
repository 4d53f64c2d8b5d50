"""Commands of policy_node: `dsgnav bench policy` (more to come: train, eval).

Handlers import torch and friends lazily so that `dsgnav --help` stays fast.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from dsgnav.cli import CliError


def register(groups: dict[str, Any]) -> None:
    """Add policy_node's subcommands to the `dsgnav` dispatcher."""
    _register_bench(groups["bench"])
    # `dsgnav train CONFIG --out runs/NAME` registers here (groups["root"]), issue 5 item 4.
    # `dsgnav eval --policy ... --json OUT` registers here (groups["root"]), issue 5 item 5.


# ---- dsgnav bench policy ------------------------------------------------------------------

def _register_bench(bench: Any) -> None:
    p = bench.add_parser(
        "policy", help="GCN policy speed: vs torch_geometric, kernel ratio, inference latency",
        description="Times our sparse GCN policy against torch_geometric GCNConv on a batch "
        "of graph observations (office-6 when available, else synthetic).")
    p.add_argument("--json", action="store_true", help="print only the JSON line")
    p.add_argument("--batch", type=int, default=128, help="observations per batch (128)")
    p.add_argument("--repeats", type=int, default=20, help="timed repeats per measure (20)")
    p.add_argument("--infer-calls", type=int, default=2000,
                   help="single-observation inference calls timed (2000)")
    p.add_argument("--threads", type=int, default=1, help="torch threads for batch timing (1)")
    p.add_argument("--source", choices=("auto", "office-6", "synthetic"), default="auto",
                   help="observations: office-6 if importable (auto), or force one")
    p.add_argument("--seed", type=int, default=0, help="observation / weight seed (0)")
    p.set_defaults(func=_bench_policy)


def _bench_policy(args: argparse.Namespace) -> int:
    if args.batch < 8 or args.repeats < 1 or args.infer_calls < 1 or args.threads < 1:
        raise CliError("--batch must be >= 8 and --repeats/--infer-calls/--threads >= 1")
    from policy_node.bench import GOAL_INFER_MS, GOAL_SPEEDUP, run_policy_bench

    def say(msg: str) -> None:
        if not args.json:
            print(f"bench policy: {msg}", file=sys.stderr)

    r = run_policy_bench(batch=args.batch, repeats=args.repeats, infer_calls=args.infer_calls,
                         threads=args.threads, source=args.source, seed=args.seed,
                         progress=say)
    if not args.json:
        print(f"source {r['source']}: {r['nodes_mean_full']:.0f} nodes/obs full, "
              f"{r['nodes_mean_pruned']:.0f} pruned; max |diff| vs PyG "
              f"{r['max_abs_diff_action_nodes']:.1e}")
        print(f"train step: ours {r['train_step_ms_ours']:.2f} ms, PyG "
              f"{r['train_step_ms_pyg']:.2f} ms -> speedup {r['speedup_vs_pyg']:.2f} "
              f"(goal >= {GOAL_SPEEDUP})")
        print(f"kernel: ours {r['kernel_ms_ours']:.2f} ms, PyG {r['kernel_ms_pyg']:.2f} ms "
              f"-> {r['kernel_speedup_vs_pyg']:.2f}x")
        print(f"inference p50 {r['infer_ms_p50']:.3f} ms (goal <= {GOAL_INFER_MS})")
    print(json.dumps(r))
    return 0

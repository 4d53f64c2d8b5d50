"""`dsgnav bench sim|dsg|policy|record|loop|train`: the speed goals, one JSON line last.

The measurements live in `dsgnav_lab.bench`; handlers import them lazily so that
`dsgnav --help` stays fast."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dsgnav_lab.cli.errors import CliError
from dsgnav_lab.cli.options import nonneg_float, parse_scene, positive_int, seed_int


def register(root: Any) -> None:
    """`dsgnav bench sim|dsg|policy|record|loop`."""
    bench = root.add_parser("bench", help="benchmarks (print one JSON line last)")
    bench.set_defaults(func=lambda a: bench.print_help() or 2)
    sub = bench.add_subparsers(title="benchmarks", metavar="BENCH")
    for add in (_register_sim, _register_dsg, _register_policy, _register_record, _register_loop):
        add(sub)
    _register_train(sub)


def _register_sim(bench: Any) -> None:
    b = bench.add_parser(
        "sim",
        help="OfficeSim steps/s without and with rendering (one env, one core)",
        description="Times OfficeSim.step with random actions (episode resets included), "
        "without rendering and with RGB + depth + semantic each step; medians of repeats.",
    )
    b.add_argument("--json", action="store_true", help="print only the JSON line")
    b.add_argument("--scene", default="office-6", help="scene to run in (office-6)")
    b.add_argument(
        "--steps", type=positive_int, default=20_000, help="timed steps per repeat (20000)"
    )
    b.add_argument(
        "--render-steps",
        type=positive_int,
        default=2_000,
        help="timed rendered steps per repeat (2000)",
    )
    b.add_argument("--repeats", type=positive_int, default=5, help="repeats, median reported (5)")
    b.set_defaults(func=_bench_sim)


def _bench_sim(args: argparse.Namespace) -> int:
    if args.steps < 1 or args.render_steps < 1 or args.repeats < 1:
        raise CliError("--steps, --render-steps and --repeats must be >= 1")
    parse_scene(args.scene, "--scene")
    from dsgnav_lab.bench.sim import run_sim_bench

    def say(msg: str) -> None:
        if not args.json:
            print(f"bench sim: {msg}", file=sys.stderr)

    r = run_sim_bench(
        scene=args.scene,
        steps=args.steps,
        render_steps=args.render_steps,
        repeats=args.repeats,
        progress=say,
    )
    if not args.json:
        print(
            f"{r['steps_per_s']:.0f} steps/s ({r['us_per_step']:.1f} us/step, goal >= "
            f"{r['goal_steps_per_s']}); with rgb+depth+semantic {r['steps_per_s_render']:.0f} "
            f"steps/s (goal >= {r['goal_steps_per_s_render']})"
        )
    print(json.dumps(r))
    return 0


def _register_dsg(bench: Any) -> None:
    b = bench.add_parser(
        "dsg",
        help="reveal + graph observation ms per step (one core, coverage-walk episodes)",
        description="Times dsg_node's reveal + graph observation per step over full episodes "
        "along coverage walks of the place graph (a path that keeps entering new rooms), "
        "and reports the accumulated DSG sizes and the receptive-field pruning ratio.",
    )
    b.add_argument("--json", action="store_true", help="print only the JSON line")
    b.add_argument("--scene", default="office-6", help="scene (office-6)")
    b.add_argument("--episodes", type=positive_int, default=5, help="episodes (5)")
    b.add_argument("--steps", type=positive_int, default=400, help="steps per episode (400)")
    b.add_argument("--repeats", type=positive_int, default=3, help="repeats, medians reported (3)")
    b.set_defaults(func=_bench_dsg)


def _bench_dsg(args: argparse.Namespace) -> int:
    from dsgnav_lab.bench.dsg import run_observation_bench
    from dsgnav_lab.scenes import observation_inputs

    if min(args.episodes, args.steps, args.repeats) < 1:
        raise CliError("--episodes, --steps and --repeats must be positive")
    graph, fs = observation_inputs(parse_scene(args.scene))
    result = {"scene": args.scene}
    result.update(
        run_observation_bench(
            graph,
            fs,
            episodes=args.episodes,
            steps=args.steps,
            repeats=args.repeats,
            progress=not args.json,
        )
    )
    if not args.json:
        for k, v in result.items():
            print(f"{k:28s} {v}")
    print(json.dumps(result))
    return 0


def _register_policy(bench: Any) -> None:
    p = bench.add_parser(
        "policy",
        help="GCN policy speed: vs torch_geometric, kernel ratio, inference latency",
        description="Times our sparse GCN policy against torch_geometric GCNConv on a batch "
        "of graph observations (office-6 when available, else synthetic).",
    )
    p.add_argument("--json", action="store_true", help="print only the JSON line")
    p.add_argument("--batch", type=positive_int, default=128, help="observations per batch (128)")
    p.add_argument(
        "--repeats", type=positive_int, default=20, help="timed repeats per measure (20)"
    )
    p.add_argument(
        "--infer-calls",
        type=positive_int,
        default=2000,
        help="single-observation inference calls timed (2000)",
    )
    p.add_argument(
        "--threads", type=positive_int, default=1, help="torch threads for batch timing (1)"
    )
    p.add_argument(
        "--source",
        choices=("auto", "office-6", "synthetic"),
        default="auto",
        help="observations: office-6 if importable (auto), or force one",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="observation / weight seed (0)")
    p.set_defaults(func=_bench_policy)


def _bench_policy(args: argparse.Namespace) -> int:
    if args.batch < 8 or args.repeats < 1 or args.infer_calls < 1 or args.threads < 1:
        raise CliError("--batch must be >= 8 and --repeats/--infer-calls/--threads >= 1")
    from dsgnav_lab.bench.policy import GOAL_INFER_MS, GOAL_SPEEDUP, run_policy_bench

    def say(msg: str) -> None:
        if not args.json:
            print(f"bench policy: {msg}", file=sys.stderr)

    r = run_policy_bench(
        batch=args.batch,
        repeats=args.repeats,
        infer_calls=args.infer_calls,
        threads=args.threads,
        source=args.source,
        seed=args.seed,
        progress=say,
    )
    if not args.json:
        print(
            f"source {r['source']}: {r['nodes_mean_full']:.0f} nodes/obs full, "
            f"{r['nodes_mean_pruned']:.0f} pruned; max |diff| vs PyG "
            f"{r['max_abs_diff_action_nodes']:.1e}"
        )
        print(
            f"train step: ours {r['train_step_ms_ours']:.2f} ms, PyG "
            f"{r['train_step_ms_pyg']:.2f} ms -> speedup {r['speedup_vs_pyg']:.2f} "
            f"(goal >= {GOAL_SPEEDUP})"
        )
        print(
            f"kernel: ours {r['kernel_ms_ours']:.2f} ms, PyG {r['kernel_ms_pyg']:.2f} ms "
            f"-> {r['kernel_speedup_vs_pyg']:.2f}x"
        )
        print(f"inference p50 {r['infer_ms_p50']:.3f} ms (goal <= {GOAL_INFER_MS})")
    print(json.dumps(r))
    return 0


def _register_record(bench: Any) -> None:
    p = bench.add_parser(
        "record", help="bag size per episode and recorder throughput (default profile)"
    )
    p.add_argument("--steps", type=positive_int, default=400, help="steps per episode")
    p.add_argument("--rate", type=nonneg_float, default=100.0, help="steps/s to publish (0: max)")
    p.add_argument("--episodes", type=positive_int, default=1)
    p.add_argument("--out", default=None, help="keep the bag here (default: a temp dir)")
    p.add_argument("--json", action="store_true", help="(the JSON line is always printed)")
    p.set_defaults(func=cmd_bench_record)


def cmd_bench_record(args: argparse.Namespace) -> int:
    from dsgnav_lab.bench.record import run_bench

    result = run_bench(args.steps, args.rate, args.episodes, args.out)
    print(json.dumps(result))
    return 0


def _register_loop(bench: Any) -> None:
    p = bench.add_parser(
        "loop",
        help="lockstep steps/s through ROS while recording; messages dropped",
        description="Runs the node graph (sim, dsg, policy, recorder: default profile) for "
        "a few episodes and prints steady-state lockstep steps/s, the messages the "
        "publishers sent that are missing from the bag and each role's ms per step; then "
        "the same processes, topics, QoS and publishes and takes of the loop's recorded "
        "bytes with no work (a relay): ceiling_steps_per_s, ratio_to_ceiling, the transport "
        "counts of both and the critical path's work (one JSON line last).",
    )
    p.add_argument("--policy", default="random", help="random | bump | explorer | checkpoint")
    p.add_argument("--scene", default="office-5")
    p.add_argument("--episodes", type=positive_int, default=3)
    p.add_argument("--steps", type=positive_int, default=400, help="steps per episode (max_steps)")
    p.add_argument("--seed", type=seed_int, default=0)
    p.add_argument("--out", default=None, help="keep the bag here (default: a temp dir)")
    p.add_argument("--logs", default=None, help="keep each node's output in DIR/NAME.log")
    p.add_argument(
        "--no-ceiling",
        action="store_true",
        help="skip the relay (the same processes and traffic, no work) run after the loop",
    )
    p.add_argument("--json", action="store_true", help="(the JSON line is always printed)")
    p.set_defaults(func=_cmd_bench_loop)


def _cmd_bench_loop(args: argparse.Namespace) -> int:
    from dsgnav_lab.bench.loop import WARMUP_STEPS, run_bench_loop
    from dsgnav_lab.cli.errors import CliError

    if args.episodes < 1 or args.steps < WARMUP_STEPS + 2:
        raise CliError(f"--episodes must be >= 1 and --steps >= {WARMUP_STEPS + 2}")
    if args.out and Path(args.out).exists():
        raise CliError(f"--out: {args.out} exists (choose a new bag path)")
    from dsgnav_lab.cli.options import parse_policy, refuse_privileged

    parse_scene(args.scene, "--scene")
    policy = parse_policy(args.policy)
    refuse_privileged(policy)
    result = run_bench_loop(
        policy,
        args.scene,
        args.episodes,
        args.steps,
        args.seed,
        args.out,
        args.logs,
        ceiling=not args.no_ceiling,
    )
    print(json.dumps(result))
    return 0


def _register_train(bench: Any) -> None:
    from dsgnav_lab.bench.train import METHOD_CONFIGS

    b = bench.add_parser(
        "train",
        help="training steps/s of the GCN and of each image baseline (committed configs)",
        description="Trains each method from its committed config (gcn: "
        "configs/dsgnav_gcn.yaml, rgb / rgbd_sem / esdf: configs/baselines/*.yaml) for "
        "--updates PPO updates after one untimed warm-up update, and reports per method the "
        "median rollout steps/s, learner update seconds per batch and end-to-end training "
        "steps/s. Run from the repository root (the configs are read from there). --ray "
        "adds `ray`: the GCN config in-process, on Ray with 1 worker x 8 environments and "
        "2 workers x 4 (rollout and end-to-end steps/s, learner seconds, their ratios, "
        "scaling_2_vs_1, bytes per update; docs/scaling.md).",
    )
    b.add_argument("--json", action="store_true", help="print only the JSON line")
    b.add_argument(
        "--methods",
        default=",".join(METHOD_CONFIGS),
        help=f"comma-separated subset of {', '.join(METHOD_CONFIGS)} (all), or none",
    )
    b.add_argument("--ray", action="store_true", help="add the Ray scaling section (GCN config)")
    b.add_argument("--ray-address", metavar="ADDR", help="with --ray: a running cluster")
    b.add_argument("--updates", type=positive_int, default=3, help="timed updates per method (3)")
    b.add_argument(
        "--baseline-tree",
        metavar="DIR",
        help="also bench DIR (a worktree of an older commit: `git worktree add DIR REV`), "
        "the two trees in turns in the same minutes, each in processes of its own; reports "
        "both and the speed-ups this / baseline (rollout, learner, end-to-end, the policy's "
        "ms per vector step; with --ray, each tree's Ray scaling too)",
    )
    b.add_argument(
        "--rounds", type=positive_int, default=2, help="with --baseline-tree: turns per tree (2)"
    )
    b.add_argument(
        "--gcn-config",
        metavar="PATH",
        default=METHOD_CONFIGS["gcn"],
        help="the config the gcn method (and --ray) trains (configs/dsgnav_gcn.yaml); with "
        "--baseline-tree both trees train this file of this checkout, so their numbers are "
        "of the same task (an older tree may not read a newer config's options: "
        "configs/dsgnav_gcn_r1.yaml is round 1's)",
    )
    b.set_defaults(func=_bench_train)


def _bench_train(args: argparse.Namespace) -> int:
    from dsgnav_lab.bench.train import METHOD_CONFIGS, run_train_bench

    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if methods == ["none"] and args.ray:
        methods = []
    bad = [m for m in methods if m not in METHOD_CONFIGS]
    if args.ray_address and not args.ray:
        raise CliError("--ray-address: only with --ray")
    if bad or not (methods or args.ray):
        raise CliError(
            f"--methods: {', '.join(bad) or 'none'} not among {', '.join(METHOD_CONFIGS)}"
        )
    configs = {**METHOD_CONFIGS, "gcn": args.gcn_config}
    needed = methods + (["gcn"] if args.ray else [])
    missing = [configs[m] for m in needed if not Path(configs[m]).is_file()]
    if missing:
        raise CliError(f"{missing[0]}: not found (run dsgnav bench train from the repository root)")
    args.configs = configs

    def say(msg: str) -> None:
        if not args.json:
            print(f"bench train: {msg}", file=sys.stderr)

    if args.baseline_tree:
        return _bench_train_side_by_side(args, methods, say)
    r = run_train_bench(methods, args.updates, say, args.ray, args.ray_address, configs)
    if not args.json and "ray" in r:
        g = r["ray"]
        for mode in ("inprocess", "ray_1", "ray_2"):
            print(
                f"{mode:9s} rollout {g['rollout_steps_per_s'][mode]:7.1f} steps/s, update "
                f"{g['update_s_per_batch'][mode]:.2f} s, end-to-end "
                f"{g['train_steps_per_s'][mode]:.1f} steps/s"
            )
        print(f"scaling 2 vs 1 worker: {g['scaling_2_vs_1']:.2f}")
    if not args.json:
        for name, m in r["methods"].items():
            print(
                f"{name:9s} {m['train_steps_per_s']:8.1f} training steps/s (rollout "
                f"{m['rollout_steps_per_s']:.0f} steps/s, update {m['update_s_per_batch']:.2f} s "
                f"per {m['batch_size']}-step batch): "
                f"{m['hours_per_1e6_steps']:.2f} h per 10^6 steps"
            )
    print(json.dumps(r))
    return 0


def _bench_train_side_by_side(args: argparse.Namespace, methods: list[str], say: Any) -> int:
    """`--baseline-tree DIR`: this checkout and DIR in turns; the speed-ups."""
    from dsgnav_lab.bench.train import METHOD_CONFIGS, bench_side_by_side

    tree = Path(args.baseline_tree)
    if args.ray and (args.ray_address or "gcn" not in methods):
        raise CliError(
            "--baseline-tree with --ray: the gcn method, an embedded Ray (no --ray-address)"
        )
    # the GCN's config is this checkout's file for both trees; the image baselines' each
    # tree's own
    configs = {**args.configs, "gcn": str(Path(args.configs["gcn"]).resolve())}
    images = [m for m in methods if m != "gcn"]
    missing = [METHOD_CONFIGS[m] for m in images if not (tree / METHOD_CONFIGS[m]).is_file()]
    if not (tree / "src" / "dsgnav_lab").is_dir() or missing:
        raise CliError(
            f"--baseline-tree: {tree} is not a dsgnav checkout with "
            f"{missing[0] if missing else 'src/dsgnav_lab'} (make one: git worktree add {tree} REV)"
        )
    try:
        r = bench_side_by_side(methods, tree, args.updates, args.rounds, say, configs, args.ray)
    except RuntimeError as e:
        raise CliError(str(e)) from e
    if not args.json:
        for name, m in r["methods"].items():
            sp = m["speedup"]
            print(
                f"{name:9s} this / baseline: rollout x{sp['rollout']}, learner x{sp['learner']}, "
                f"end-to-end x{sp['train']}, policy per vector step x{sp['policy']}"
            )
            if m["this"].get("ray_scaling_2_vs_1") is not None:
                print(
                    f"{name:9s} Ray scaling 2 vs 1: this {m['this']['ray_scaling_2_vs_1']}, "
                    f"baseline {m['baseline']['ray_scaling_2_vs_1']}; 1 worker vs in-process: "
                    f"this {m['this']['ray_1_vs_inprocess']}, "
                    f"baseline {m['baseline']['ray_1_vs_inprocess']}"
                )
    print(json.dumps(r))
    return 0

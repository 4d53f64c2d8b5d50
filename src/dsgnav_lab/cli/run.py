"""Command `dsgnav run`: the node graph, lockstep episodes, the eval metrics table."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dsgnav_lab.cli.errors import CliError

EXIT_NODE_DIED = 1


def register(root: Any) -> None:
    """`dsgnav run`."""
    from dsgnav_lab.cli.options import add_generator_arg, add_observation_args

    p = root.add_parser(
        "run",
        help="run episodes through the ROS 2 node graph (sim, dsg, policy, recorder)",
        description="Start sim_node, dsg_node and policy_node (and the recorder with "
        "--record) as separate ROS 2 processes, reset each episode through reset_episode, "
        "run lockstep, and print the same metrics table as `dsgnav eval` (same seeds, same "
        "code: `dsgnav eval --num-envs 1` gives identical episodes). Ctrl-C stops every "
        "node cleanly; if a node dies the others are stopped and the exit status is 1.",
    )
    p.add_argument("--policy", required=True, help="checkpoint path, or random | bump | explorer")
    p.add_argument("--scene", default="office-5", help="scene name (office-5)")
    p.add_argument("--episodes", type=int, default=1, help="episodes (1)")
    p.add_argument("--seed", type=int, default=0, help="base seed of the episode seeds (0)")
    add_generator_arg(p)
    p.add_argument("--greedy", action="store_true", help="argmax instead of sampled actions")
    p.add_argument("--record", metavar="DIR", help="record a rosbag2 (MCAP) bag into DIR")
    p.add_argument("--record-profile", default="default", help="record profile (default)")
    p.add_argument(
        "--sensors",
        help="comma-separated sim sensors to publish (default: all with --record, none without)",
    )
    p.add_argument(
        "--dsg-source",
        default="reveal",
        metavar="SRC",
        help="reveal (simulator), hydra (/hydra/backend/dsg, no simulator), "
        "or file:PATH (no simulator)",
    )
    p.add_argument(
        "--free-space",
        default="auto",
        choices=("auto", "esdf", "occupancy", "place_balls"),
        help="free space for a real source: place balls (auto) or an OccupancyGrid on `occupancy`",
    )
    p.add_argument("--odom-topic", default="", help="odometry topic of a real robot (odom)")
    p.add_argument(
        "--map-from-odom",
        default="0,0,0",
        metavar="X,Y,YAW",
        help="fixed map <- odom offset (default: frames equal)",
    )
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="with a real source: stop after S seconds (default: until Ctrl-C)",
    )
    p.add_argument(
        "--cmd-vel",
        action="store_true",
        help="policy_node also publishes timed geometry_msgs/Twist primitives",
    )
    p.add_argument("--json", metavar="OUT", help="write the full report (every episode) here")
    p.add_argument("--logs", metavar="DIR", help="keep each node's output in DIR/NAME.log")
    add_observation_args(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from dsgnav_lab.cli.options import (
        build_policy,
        checkpoint_generator,
        note_generator,
        observation_overrides,
        parse_generator,
        parse_scene,
        print_report,
        refuse_privileged,
    )
    from dsgnav_lab.node_graph import NodeDied, NodeGraphError, RunSpec, run_node_graph

    if args.episodes < 1:
        raise CliError("--episodes must be >= 1")
    refuse_privileged(args.policy)
    if args.dsg_source != "reveal":
        return _run_external_source(args)
    generator = parse_generator(args.generator)
    parse_scene(args.scene, "--scene")
    overrides = observation_overrides(args)
    _, obs = build_policy(args.policy, args.greedy, overrides)
    trained_on = checkpoint_generator(args.policy)
    note_generator(trained_on, generator)
    if args.record and Path(args.record).exists():
        raise CliError(f"--record: {args.record} exists (one bag per run; choose a new path)")
    sensors = tuple(s for s in args.sensors.split(",") if s) if args.sensors else None
    spec = RunSpec(
        policy=args.policy,
        scene=args.scene,
        generator=generator,
        episodes=args.episodes,
        seed=args.seed,
        greedy=args.greedy,
        observation=obs,
        strict_observation=not overrides,
        record=Path(args.record) if args.record else None,
        record_profile=args.record_profile,
        sensors=sensors,
        log_dir=Path(args.logs) if args.logs else None,
        cmd_vel=args.cmd_vel,
    )
    try:
        records = run_node_graph(
            spec,
            on_episode=lambda r: print(
                f"episode seed {r.seed}: {r.metrics['targets_found_pct']:.1f}% targets, "
                f"{r.metrics['collisions']:.0f} collisions",
                file=sys.stderr,
            ),
        )
    except NodeDied as e:
        print(f"dsgnav run: {e}; stopped the other nodes", file=sys.stderr)
        return EXIT_NODE_DIED
    except NodeGraphError as e:
        print(f"dsgnav run: {e}", file=sys.stderr)
        return EXIT_NODE_DIED
    except KeyboardInterrupt:
        print("dsgnav run: interrupted; stopped every node", file=sys.stderr)
        return 130
    settings = {
        "driver": "node_graph",
        "scenes": [args.scene],
        "episodes": args.episodes,
        "seed": args.seed,
        "generator": generator,
        "greedy": args.greedy,
        "observation_overrides": overrides,
    }
    if trained_on is not None:
        settings["trained_on_generator"] = trained_on
    print_report(args.policy, records, settings, args.json)
    if args.record:
        print(f"bag: {args.record}")
    return 0


def _run_external_source(args: argparse.Namespace) -> int:
    """Hydra / file sources: dsg_node + policy_node only, until Ctrl-C (or --duration)."""
    from dsgnav_lab.cli.options import build_policy, observation_overrides
    from dsgnav_lab.node_graph import ExternalSpec, NodeDied, run_external

    src = args.dsg_source
    if src != "hydra" and not src.startswith("file:"):
        raise CliError(f"--dsg-source: {src!r} is not reveal, hydra or file:PATH")
    if src.startswith("file:") and not Path(src[5:]).is_file():
        raise CliError(f"--dsg-source: {src[5:]} is not a file")
    if args.record:
        raise CliError("--record with --dsg-source: record with dsgnav-record beside it")
    try:
        offset = tuple(float(v) for v in args.map_from_odom.split(","))
    except ValueError:
        offset = ()
    if len(offset) != 3:
        raise CliError("--map-from-odom: expected X,Y,YAW (metres, metres, radians)")
    overrides = observation_overrides(args)
    _, obs = build_policy(args.policy, args.greedy, overrides)
    spec = ExternalSpec(
        policy=args.policy,
        dsg_source=src,
        free_space=args.free_space,
        odom_topic=args.odom_topic,
        map_from_odom=offset,
        seed=args.seed,
        greedy=args.greedy,
        cmd_vel=args.cmd_vel,
        observation=obs,
        strict_observation=not overrides,
        log_dir=Path(args.logs) if args.logs else None,
    )
    print(f"dsgnav run: dsg_node ({src}) + policy_node; Ctrl-C to stop", file=sys.stderr)
    try:
        counts = run_external(spec, args.duration)
    except NodeDied as e:
        print(f"dsgnav run: {e}; stopped the other nodes", file=sys.stderr)
        return EXIT_NODE_DIED
    except KeyboardInterrupt:
        print("dsgnav run: interrupted; stopped every node", file=sys.stderr)
        return 130
    print(json.dumps(counts))
    return 0

"""Command `dsgnav run`: the node graph, lockstep episodes, the eval metrics table."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from typing import Any

from dsgnav_lab.cli.errors import CliError

EXIT_NODE_DIED = 1
EXIT_SIGTERM = 128 + signal.SIGTERM
PROGRESS_EVERY = 100  # a progress line every this many steps of an episode


class Terminated(KeyboardInterrupt):
    """SIGTERM, taken the way Ctrl-C is: stop every node (bags complete), exit 143."""


def _on_sigterm(signum: int, frame: Any) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second one must not cut the stop short
    raise Terminated


def _interrupted(e: KeyboardInterrupt) -> int:
    how = "terminated" if isinstance(e, Terminated) else "interrupted"
    print(f"dsgnav run: {how}; stopped every node", file=sys.stderr)
    return EXIT_SIGTERM if isinstance(e, Terminated) else 130


def register(root: Any) -> None:
    """`dsgnav run`."""
    from dsgnav_lab.cli.options import (
        add_generator_arg,
        add_observation_args,
        positive_int,
        seed_int,
    )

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
    p.add_argument("--episodes", type=positive_int, default=1, help="episodes (1)")
    p.add_argument("--seed", type=seed_int, default=0, help="base seed of the episode seeds (0)")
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
    p.add_argument(
        "--domain-id",
        metavar="N",
        help="ROS domain (default: a free one held for the run's life with the simulator; "
        "the environment's ROS_DOMAIN_ID with --dsg-source hydra|file:PATH)",
    )
    add_observation_args(p)
    p.set_defaults(func=_run)


def _policy_launch(
    args: argparse.Namespace, need_graph: bool = False
) -> tuple[dict[str, Any], dict[str, Any]]:
    """What both kinds of run give policy_node (RunSpec and ExternalSpec fields): the
    policy resolved once (its checkpoint loaded here, once), the observation it runs on
    and the launch options; and the observation overrides given."""
    from dsgnav_lab.cli.options import (
        observation_overrides,
        parse_policy,
        policy_observation,
        refuse_privileged,
    )

    policy = parse_policy(args.policy)
    refuse_privileged(policy)
    if need_graph and policy.visual:
        raise CliError(
            f"--policy {args.policy}: an image policy ({policy.visual}) reads the simulator's "
            "images, not a scene graph: run it without --dsg-source"
        )
    if need_graph and policy.graph_sensors:
        raise CliError(
            f"--policy {args.policy} reads the simulator's {', '.join(policy.graph_sensors)} "
            "with the scene graph: run it without --dsg-source"
        )
    overrides = observation_overrides(args)
    return {
        "policy": policy,
        "greedy": args.greedy,
        "observation": policy_observation(policy, overrides),
        "strict_observation": not overrides,
        "cmd_vel": args.cmd_vel,
        "log_dir": _check_logs(args.logs),
        "domain_id": _domain_id(args.domain_id),
    }, overrides


def _run(args: argparse.Namespace) -> int:
    from dsgnav_lab.cli.options import (
        check_json,
        note_generator,
        parse_generator,
        parse_scene,
        save_json,
        write_report,
    )
    from dsgnav_lab.evaluate import evaluation_report
    from dsgnav_lab.node_graph import (
        DomainBusy,
        NodeDied,
        NodeGraphError,
        RunSpec,
        run_node_graph,
    )

    if args.dsg_source != "reveal":
        return _run_external_source(args)
    if args.duration is not None:
        raise CliError("--duration: only with --dsg-source hydra|file:PATH (episodes end by steps)")
    generator = parse_generator(args.generator)
    parse_scene(args.scene, "--scene")
    launch, overrides = _policy_launch(args)
    policy = launch["policy"]
    note_generator(policy, generator)
    json_out = check_json(args.json, [args.policy] if policy.learned else [])
    if args.record:
        _check_record(args.record, args.record_profile, [args.policy] if policy.learned else [])
    spec = RunSpec(
        scene=args.scene,
        generator=generator,
        episodes=args.episodes,
        seed=args.seed,
        record=Path(args.record) if args.record else None,
        record_profile=args.record_profile,
        sensors=_sensors(args.sensors),
        **launch,
    )
    done = [0]

    def on_episode(r: Any) -> None:
        done[0] += 1
        print(
            f"episode {done[0]}/{args.episodes} seed {r.seed}: "
            f"{r.metrics['targets_found_pct']:.1f}% targets, "
            f"{r.metrics['collisions']:.0f} collisions",
            file=sys.stderr,
        )

    def on_step(status: Any) -> None:
        step = int(status.step)
        if step > 0 and step % PROGRESS_EVERY == 0 and not status.done:
            print(
                f"episode {done[0] + 1}/{args.episodes}: step {step}, "
                f"{int(status.targets_found)} targets found",
                file=sys.stderr,
            )

    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        records = run_node_graph(spec, on_episode=on_episode, on_step=on_step)
    except NodeDied as e:
        print(f"dsgnav run: {e}; stopped the other nodes", file=sys.stderr)
        return EXIT_NODE_DIED
    except (NodeGraphError, DomainBusy) as e:
        print(f"dsgnav run: {e}", file=sys.stderr)
        return EXIT_NODE_DIED
    except KeyboardInterrupt as e:
        return _interrupted(e)
    settings = {
        "driver": "node_graph",
        "scenes": [args.scene],
        "episodes": args.episodes,
        "seed": args.seed,
        "generator": generator,
        "greedy": args.greedy,
        "observation_overrides": overrides,
    }
    if policy.generator is not None:
        settings["trained_on_generator"] = policy.generator
    report = evaluation_report(args.policy, records, settings)
    write_report(report)
    save_json(report, json_out)
    if args.record:
        print(f"bag: {args.record}")
    return 0


def _check_logs(path: str | None) -> Path | None:
    """--logs: a directory the nodes' logs can go into (checked before any node starts)."""
    from dsgnav.files import OutputPathError, check_output_dir

    if not path:
        return None
    try:
        return check_output_dir(path, what="--logs")
    except OutputPathError as e:
        raise CliError(str(e)) from e


def _domain_id(text: str | None) -> int | None:
    """`--domain-id N`, checked (None when not given)."""
    from dsgnav.rosnode import check_domain_id

    if text is None:
        return None
    try:
        return check_domain_id(text)
    except ValueError as e:
        raise CliError(str(e)) from e


def _sensors(text: str | None) -> tuple[str, ...] | None:
    """`--sensors a,b`: each a sensor sim_node renders (checked before any node starts)."""
    from dsgnav_lab.node_graph import ALL_SENSORS

    if not text:
        return None
    sensors = tuple(s.strip() for s in text.split(",") if s.strip())
    unknown = [s for s in sensors if s not in ALL_SENSORS]
    if unknown:
        raise CliError(f"--sensors: {unknown[0]!r} is not one of {', '.join(ALL_SENSORS)}")
    return sensors


def _check_record(path: str, profile: str, inputs: list[str]) -> None:
    """A new bag path the recorder can create (`dsgnav.files.check_output_dir`; the
    recorder then makes it by an exclusive mkdir), and a known record profile."""
    from dsgnav import topics
    from dsgnav.files import OutputPathError, check_output_dir

    if profile not in topics.RECORD_PROFILES:
        raise CliError(
            f"--record-profile: {profile!r} is not one of {', '.join(topics.RECORD_PROFILES)}"
        )
    try:
        check_output_dir(path, inputs, what="--record", new=True)
    except OutputPathError as e:
        raise CliError(str(e)) from e


def _run_external_source(args: argparse.Namespace) -> int:
    """Hydra / file sources: dsg_node + policy_node only, until Ctrl-C (or --duration)."""
    from dsg_node.check import GraphFileError, load_graph_file
    from dsgnav_lab.node_graph import ExternalSpec, NodeDied, run_external, waiting_note

    src = args.dsg_source
    if src != "hydra" and not src.startswith("file:"):
        raise CliError(f"--dsg-source: {src!r} is not reveal, hydra or file:PATH")
    if src.startswith("file:"):
        try:  # what dsg_node would fail on, before it starts
            load_graph_file(src[5:])
        except GraphFileError as e:
            raise CliError(f"--dsg-source: {e}") from e
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration: must be > 0 seconds, got {args.duration}")
    if args.sensors:
        raise CliError("--sensors with --dsg-source: there is no simulator to render them")
    if args.record:
        raise CliError("--record with --dsg-source: record with dsgnav-record beside it")
    try:
        offset = tuple(float(v) for v in args.map_from_odom.split(","))
    except ValueError:
        offset = ()
    if len(offset) != 3:
        raise CliError("--map-from-odom: expected X,Y,YAW (metres, metres, radians)")
    launch, _ = _policy_launch(args, need_graph=True)
    spec = ExternalSpec(
        dsg_source=src,
        free_space=args.free_space,
        odom_topic=args.odom_topic,
        map_from_odom=offset,
        seed=args.seed,
        **launch,
    )
    print(f"dsgnav run: dsg_node ({src}) + policy_node; Ctrl-C to stop", file=sys.stderr)
    counts: dict[str, int] = {}
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        run_external(
            spec,
            args.duration,
            counts,
            on_note=lambda text: print(f"dsgnav run: {text}", file=sys.stderr),
        )
        rc = 0
    except NodeDied as e:
        print(f"dsgnav run: {e}; stopped the other nodes", file=sys.stderr)
        return EXIT_NODE_DIED
    except KeyboardInterrupt as e:
        rc = _interrupted(e)
    print(json.dumps(counts))
    if counts.get("commands", 0) == 0:  # the run did nothing: say why, never exit 0
        print(f"dsgnav run: ended with {waiting_note(spec, counts)}", file=sys.stderr)
        return rc or EXIT_NODE_DIED
    return rc

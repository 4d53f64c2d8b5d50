"""`dsgnav replay BAG`: publish a bag's messages with their original timing."""

from __future__ import annotations

import argparse
from typing import Any

from dsgnav_lab.cli.errors import CliError
from dsgnav_lab.cli.options import nonneg_float, positive_float


def register(root: Any) -> None:
    """`dsgnav replay BAG`."""
    p = root.add_parser("replay", help="publish a bag's messages with their original timing")
    p.add_argument("bag", help="bag directory (or its .mcap file)")
    p.add_argument(
        "--rate", type=positive_float, default=1.0, help="speed factor (2 = twice as fast)"
    )
    p.add_argument(
        "--topics",
        nargs="+",
        default=None,
        metavar="TOPIC",
        help="only these topics (recorded or dsgnav.topics names)",
    )
    p.add_argument("--loop", action="store_true", help="start over at the end, until Ctrl-C")
    p.add_argument(
        "--delay",
        type=nonneg_float,
        default=3.0,
        help="wait at most this many seconds for every topic to have a subscriber "
        "before the first message",
    )
    p.add_argument(
        "--domain-id",
        metavar="N",
        help="ROS domain to publish in (default: the environment's ROS_DOMAIN_ID)",
    )
    p.set_defaults(func=cmd_replay)


def cmd_replay(args: argparse.Namespace) -> int:
    import os

    from dsgnav.rosnode import DOMAIN_ENV, check_domain_id
    from record_node.bag import BagError
    from record_node.replay import run_cli

    if args.domain_id is not None:
        try:  # before replay's rclpy.init, which reads it from the environment
            os.environ[DOMAIN_ENV] = str(check_domain_id(args.domain_id))
        except ValueError as e:
            raise CliError(str(e)) from e
    try:
        return run_cli(args.bag, args.rate, args.topics, args.loop, args.delay)
    except BagError as e:
        raise CliError(str(e)) from e

"""The one `main()` of every dsgnav node: checks, init, spin, quiet shutdown.

ros2/examples style: refuse stale or missing message packages with one line, answer
`--help`, use the Fast DDS profile, init rclpy, build the node (a `ValueError`, which
covers bad parameters, config errors and unusable checkpoints, is one error line and
exit status 2), spin until Ctrl-C / SIGTERM / external shutdown, destroy the node and
shut down quietly.

Also what every node does with its parameters: a bad one raises `ParameterError` while the
node is built (one error line, exit 2), and later changes are refused with a reason
(`refuse_parameter_changes`), since each node reads its parameters once at start-up.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from typing import Any

EXIT_BAD_INPUT = 2
DOMAIN_ENV = "ROS_DOMAIN_ID"
EXECUTOR_ENV = "DSGNAV_EXECUTOR"  # "single": the single-threaded executor (make_executor)
MAX_DOMAIN_ID = 232  # the largest id whose DDS ports fit in 16 bits (ROS 2 docs)


class ParameterError(ValueError):
    """A node parameter that cannot be used (the message names it)."""


def check_domain_id(value: int | str) -> int:
    """A ROS domain id, 0..232 (ValueError naming the value otherwise)."""
    try:
        n = int(value)
    except (TypeError, ValueError):
        raise ValueError(f"--domain-id: {value!r} is not an integer") from None
    if not 0 <= n <= MAX_DOMAIN_ID:
        raise ValueError(f"--domain-id: {n} is not a ROS domain id (0..{MAX_DOMAIN_ID})")
    return n


def refuse_parameter_changes(node: Any, prog: str) -> None:
    """Make `node` refuse every later parameter change with a reason: parameters are read
    once at start-up, so a change would be accepted and silently do nothing."""
    from rcl_interfaces.msg import SetParametersResult

    def on_set_parameters(params) -> SetParametersResult:
        names = ", ".join(p.name for p in params)
        return SetParametersResult(
            successful=False, reason=f"{names}: read at start-up; restart {prog}"
        )

    node.add_on_set_parameters_callback(on_set_parameters)


def make_executor() -> Any:
    """The executor every dsgnav node spins in: rclpy's events executor (callbacks
    dispatched from C++ as events arrive) where this rclpy has it, else the
    single-threaded one. The single-threaded executor rebuilds its wait set in Python on
    every wake-up, about as much CPU per lockstep step as a node's own work on a 2-core
    machine (`dsgnav bench loop`); callbacks still run one at a time, in one thread.
    `DSGNAV_EXECUTOR=single` picks the single-threaded one (this rclpy's events executor
    cannot call subscription callbacks that take the message info)."""
    try:
        if os.environ.get(EXECUTOR_ENV, "events") == "single":
            raise ImportError(EXECUTOR_ENV)
        from rclpy.experimental import EventsExecutor
    except ImportError:
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    return EventsExecutor()


def run_node(
    prog: str, description: str, make_node: Callable[[], Any], args: list[str] | None = None
) -> int:
    """Run the node `make_node()` builds, as the entry point `prog`; returns the exit status."""
    from dsgnav.msgcheck import ensure_messages

    ensure_messages(prog)
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(
        prog=prog,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Parameters are ROS parameters: --ros-args -p name:=value ...",
    )
    parser.add_argument(
        "--domain-id",
        metavar="N",
        help=f"ROS domain id (default: the environment's {DOMAIN_ENV}, else 0)",
    )
    opts = parser.parse_args(remove_ros_args(argv)[1:])
    if opts.domain_id is not None:
        try:  # before rclpy.init, which reads the domain from the environment
            os.environ[DOMAIN_ENV] = str(check_domain_id(opts.domain_id))
        except ValueError as e:
            print(f"{prog}: error: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from dsgnav.dds import ensure_profile

    ensure_profile()
    rclpy.init(args=argv)
    try:
        node = make_node()
    except ValueError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return EXIT_BAD_INPUT
    executor = make_executor()
    try:
        executor.add_node(node)
        while rclpy.ok():  # spin_once: this rclpy's EventsExecutor.spin() misses services
            executor.spin_once(timeout_sec=1.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        from dsgnav import steptime

        steptime.dump(node.get_name())  # `dsgnav bench loop`'s breakdown, when asked for
        node.destroy_node()
        rclpy.try_shutdown()
    return 0

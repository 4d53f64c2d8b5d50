"""The `dsgnav` command: one dispatcher, subcommands owned by the packages that do the work.

Each package has a `cli` module with `register(groups)`, where `groups` maps
"root", "bench" and "plot" to argparse sub-parser collections. A subcommand sets
`func=handler` with its parser; handlers import their heavy dependencies lazily so that
`dsgnav --help` stays fast. A handler signals bad input by raising `CliError` (or
`ConfigError`, `FileNotFoundError`): the dispatcher prints one line naming the problem
and exits 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from dsgnav.config import ConfigError

# Packages that contribute subcommands, in the order their commands appear in --help.
COMMAND_MODULES = ("sim_node.cli", "dsg_node.cli", "policy_node.cli", "policy_node.cli_learning",
                   "policy_node.cli_dsg", "policy_node.cli_bench_loop", "policy_node.cli_offline",
                   "dsgnav.bag_cli", "dsgnav.launch_cli")

EXIT_USAGE = 2


class CliError(Exception):
    """Bad input from the user: printed as one line, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dsgnav",
        description="Object search on 3D scene graphs: simulator, scene graph, GNN policy, "
        "PPO training and the ROS 2 node graph.",
    )
    root = parser.add_subparsers(title="commands", metavar="COMMAND")
    bench = root.add_parser("bench", help="benchmarks (print one JSON line last)")
    bench.set_defaults(func=lambda a: bench.print_help() or 2)
    plot = root.add_parser("plot", help="figures as PNG")
    plot.set_defaults(func=lambda a: plot.print_help() or 2)
    groups = {
        "root": root,
        "bench": bench.add_subparsers(title="benchmarks", metavar="BENCH"),
        "plot": plot.add_subparsers(title="plots", metavar="PLOT"),
    }
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name == name:
                continue  # that package's commands have not landed yet
            raise
        mod.register(groups)
    return parser


def main(argv: list[str] | None = None) -> int:
    from dsgnav.msgcheck import ensure_messages

    ensure_messages("dsgnav")
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return EXIT_USAGE
    try:
        rc = args.func(args)
    except (CliError, ConfigError, FileNotFoundError) as e:
        print(f"dsgnav: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("dsgnav: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())

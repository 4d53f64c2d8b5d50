"""The `dsgnav` command: one dispatcher, one module per subcommand, named after it.

Each module of this package (`scene`, `bench`, `train`, `eval`, `experiment`, `run`,
`bag`, `replay`, `dataset`, `plot`) has `register(root)`, which adds its parser to the
root sub-parser collection and sets `func=handler`. Handlers import their heavy
dependencies lazily so that `dsgnav --help` stays fast. A handler signals bad input by
raising `CliError` (or `ConfigError`, `FileNotFoundError`): the dispatcher prints one
line naming the problem and exits 2, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import NoReturn

from dsgnav.config import ConfigError
from dsgnav_lab.cli import bag, bench, dataset, experiment, plot, replay, run, scene, train
from dsgnav_lab.cli import eval as eval_
from dsgnav_lab.cli.errors import EXIT_USAGE, CliError

# The subcommands, in the order they appear in --help.
COMMANDS = (scene, train, eval_, experiment, run, bag, replay, dataset, plot, bench)
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as a shell reports a reader that went away


def _silence_stdout() -> None:
    """Point stdout at /dev/null: the reader is gone (`| head`), and the interpreter's
    final flush must not raise again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors are one line, as every other bad input of the command line
    (`dsgnav eval: error: argument --seed: must be in [0, ...], got -1 (see dsgnav eval
    --help)`), exit status 2; its sub-parsers are of this class too."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="dsgnav",
        description="Object search on 3D scene graphs: simulator, scene graph, GNN policy, "
        "PPO training and the ROS 2 node graph.",
    )
    root = parser.add_subparsers(title="commands", metavar="COMMAND")
    for command in COMMANDS:
        command.register(root)
    return parser


def main(argv: list[str] | None = None) -> int:
    from dsgnav.msgcheck import ensure_messages

    ensure_messages("dsgnav")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or a bad argument (2, its one line printed)
        return e.code if isinstance(e.code, int) else EXIT_USAGE
    if not hasattr(args, "func"):
        parser.print_help()
        return EXIT_USAGE
    try:
        rc = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except (CliError, ConfigError, FileNotFoundError) as e:
        print(f"dsgnav: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("dsgnav: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())

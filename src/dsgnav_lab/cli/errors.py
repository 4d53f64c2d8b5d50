"""The one error of the command line: bad input, printed as one line, exit status 2."""

EXIT_USAGE = 2


class CliError(Exception):
    """Bad input from the user: printed as one line, exit status 2."""

"""The errors of bad input and how they are shown: ``CaseError`` (a case file, key or option that
is wrong), ``one_line`` (a message as one line) and ``ArgumentParser`` (argparse's errors as one
line). The command line prints the one-line message and exits with code 2."""

import argparse
import sys


class CaseError(ValueError):
    """Bad case input; ``str(err)`` is the one-line message shown to the user."""


def one_line(text) -> str:
    """``text`` with every character that could break or hide a line (newlines, controls) escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser whose usage errors are one line on stderr (``emps: error: ...``), exit 2."""

    def error(self, message):
        sys.stderr.write(f"emps: error: {one_line(message)}\n")
        raise SystemExit(2)

"""The error of bad input: ``CaseError`` (a case file, key or option that is wrong). The command
line prints its one-line message and exits with code 2."""


class CaseError(ValueError):
    """Bad case input; ``str(err)`` is the one-line message shown to the user."""

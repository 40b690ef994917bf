"""The one error type that the command line turns into a one-line message and exit code 2."""


class UsageError(ValueError):
    """Bad input from a user (a flag, a file, an environment variable), said in one line."""

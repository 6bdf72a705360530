"""User-facing errors: the CLI prints these as one line and exits non-zero."""


class RopePlanningError(Exception):
    """Base of errors caused by the user's input (files, names, shapes), not by a bug."""

"""Errors that are the user's to fix: the CLI prints ``str(err)`` as one line and exits 2."""


class UserError(ValueError):
    """Bad input: a file, a key or an option; the message names it and what was expected."""

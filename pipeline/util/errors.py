"""The one exception type users see: the CLI prints its message as a single line and exits 2."""


class UserError(Exception):
    """Bad input or an impossible request, explained in one line that says what to do instead."""

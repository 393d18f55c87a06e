"""The one exception type users see: the CLI prints its message as a single line and exits 2."""


class UserError(Exception):
    """Bad input or an impossible request, explained in one line that says what to do instead."""


#: Ends the line of ingest's refusal of an object the robot's hand cannot hold (too heavy, too
#: wide, out of reach): a verdict on the object, which a sweep lists apart from failures.
NOTHING_SEARCHED = "nothing was searched"

"""The one exception type for user mistakes.

Core raises :class:`InputError` for anything the user can fix (a bad file, a value out of range, a network
that sees nothing).  Batch turns it into one line and exit status 2; the add-on turns it into
``self.report({'ERROR'}, ...)``.  Anything else that escapes is a bug in camnet.
"""


class InputError(ValueError):
    """A user mistake: the message names the input at fault and what is wrong with it."""

"""Per-frame status values.

A status is a plain string so that it can be written to CSV/JSON unchanged.
The *hard* statuses mean that the frame itself could not be processed (missing
or corrupt file, wrong image format or size); ``lvs measure`` exits non-zero
when any frame ends with one of them.  The *soft* statuses describe a scene in
which no valid measurement could be made (no laser dots visible, too dark...),
which is a normal occurrence in a video stream.
"""

OK = "ok"
NO_DOTS = "no_dots"
ONE_DOT = "one_dot"
AMBIGUOUS = "ambiguous"
OUT_OF_RANGE = "out_of_range"
SATURATED = "saturated"
DARK = "dark"
JUMP = "jump"
BAD_SIZE = "bad_size"
GREY = "grey"
UNREADABLE = "unreadable"
MISSING = "missing"

#: Statuses meaning the frame could not be processed at all.
HARD = frozenset({BAD_SIZE, GREY, UNREADABLE, MISSING})

#: Statuses meaning the frame was processed but gave no valid measurement.
SOFT = frozenset({NO_DOTS, ONE_DOT, AMBIGUOUS, OUT_OF_RANGE, SATURATED, DARK, JUMP})

#: Every status, in the order they are documented.
ALL = (OK, NO_DOTS, ONE_DOT, AMBIGUOUS, OUT_OF_RANGE, SATURATED, DARK, JUMP,
       BAD_SIZE, GREY, UNREADABLE, MISSING)


def is_hard(status):
    """Return True if *status* means the frame could not be processed.

    Parameters
    ----------
    status : str
        One of the values in :data:`ALL`.

    Returns
    -------
    bool
    """
    return status in HARD

"""User-facing errors.

Every problem in a user's input is raised as :class:`FuzzygenError`, which knows the file,
the line and the field path it is about, so the CLI can print ``file:line: error: field: message``
without a traceback.
"""

from __future__ import annotations


class FuzzygenError(ValueError):
    """An error in user input (a controller file, a command-line argument).

    Parameters
    ----------
    message:
        What is wrong, in words a controller designer understands.
    file:
        Path of the file the error is about, if any.
    line:
        1-based line number in ``file``, if known.
    field:
        Dotted path of the offending field (``controllers.distance.inputs.e.terms.N``).
    """

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.field = field

    def __str__(self) -> str:
        where = ""
        if self.file:
            where = f"{self.file}:{self.line}: " if self.line else f"{self.file}: "
        what = f"{self.field}: " if self.field else ""
        return _printable(f"{where}error: {what}{self.message}")


def _printable(text: str) -> str:
    """Control and bidirectional-text characters (from file names or file content) escaped, so a
    message cannot rewrite the terminal or reorder itself."""
    import re

    return re.sub("[\x00-\x09\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069\u2028\u2029]",
                  lambda m: f"\\u{ord(m.group()):04x}", text)

"""The exception classes of gimbalcal: the library's ``imucal::Error`` as Python exceptions.

Every error the C++ library returns is raised as a subclass of :class:`Error`, chosen by
its code; ``str(e)`` is the library's own text (``file:line: message``).
"""

from __future__ import annotations


class Error(Exception):
    """An expected runtime failure of the library (imucal::Error).

    Attributes: ``code`` (``"io_error"``, ``"parse_error"``, ``"invalid_data"``, ...),
    ``message`` (without the location), ``file`` ("" when none), ``line`` and
    ``column`` (1-based; 0 when not applicable).
    """

    code = "unknown"

    def __init__(self, what: str, *, message: str | None = None, file: str = "", line: int = 0,
                 column: int = 0, code: str | None = None) -> None:
        super().__init__(what)
        self.message = what if message is None else message
        self.file = file
        self.line = line
        self.column = column
        if code is not None:
            self.code = code


class FileError(Error):
    """An error about a file: it names ``file`` and, where known, ``line``."""


class FileIOError(FileError):
    """The file could not be opened, read or written (``io_error``)."""

    code = "io_error"


class ParseError(FileError):
    """Malformed file content (``parse_error``); ``file``/``line`` say where."""

    code = "parse_error"


class InvalidDataError(Error, ValueError):
    """Well-formed but unusable data: missing columns, too few samples (``invalid_data``)."""

    code = "invalid_data"


class UnsupportedError(Error):
    """A format version or feature that is not supported (``unsupported``)."""

    code = "unsupported"


class FitNotUsableError(Error):
    """The fit ran but its result cannot be trusted; ``summary`` tells why."""

    code = "fit_not_usable"

    def __init__(self, what: str, summary: object = None) -> None:
        super().__init__(what)
        self.summary = summary


_BY_CODE = {
    "io_error": FileIOError,
    "parse_error": ParseError,
    "invalid_data": InvalidDataError,
    "unsupported": UnsupportedError,
}


def _from_native(code: str, message: str, file: str, line: int, column: int, what: str) -> Error:
    cls = _BY_CODE.get(code)
    if cls is None:
        cls = FileError if file else Error
    elif cls is InvalidDataError and file:
        # invalid data in a named file (e.g. a log without sensor columns) is both
        cls = _InvalidDataInFile
    return cls(what, message=message, file=file, line=line, column=column, code=code)


class _InvalidDataInFile(InvalidDataError, FileError):
    """Invalid data found in a named file."""


def _raise_fit_not_usable(what: str, summary: object) -> None:
    raise FitNotUsableError(what, summary)

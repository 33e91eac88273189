"""The root of every error masctl raises on purpose.

`MasctlError` is what a caller catches to tell masctl's refusals and failures from bugs: the
command line prints its message as one line and exits with status 2 (status 1 for a
`masctl.files.store.folder.WorkError`, a file system that failed during work). Its subclasses also
derive from the built-in error they replace (`ValueError` for bad input, `RuntimeError` for a
failure during work), so code that caught those keeps working. An interrupt (Ctrl-C, with what
a sweep or search kept) stays a `KeyboardInterrupt`. This module imports nothing.
"""

from __future__ import annotations


class MasctlError(Exception):
    """An input masctl refuses (a name, a value, a file, a folder), or work it could not do,
    with a message that names the input, the value and what is allowed."""


__all__ = ["MasctlError"]

"""The project's one user-facing error class.

Errors a user can cause (bad path, wrong file naming, unsupported encoding, mismatched
checkpoint) raise :class:`CirclatError` with a sentence that names the offending thing and the
fix; the CLI prints it in one line and exits non-zero.
"""
from __future__ import annotations


class CirclatError(Exception):
    """A problem the user can fix: the message names the file or value and what is wrong."""

"""Text from outside vibench (a server's reason phrase or status line, urllib's text about it,
archive member names, bag topics, the contents of files), made safe to show on a terminal.

A server or an archive can put carriage returns and escape sequences in what it sends; printed as
they come, they rewrite the line above ("V1_01: in place" over an error) or the terminal's state.
:func:`printable` is the one place that turns such text into one line that shows what it holds:
every control character (C0, DEL, C1, line and paragraph separators, the bidirectional overrides)
is written as a Python escape (``\\r``, ``\\x1b``, ``\\u202e``). Nothing else changes, so it can be
applied twice (to a name inside a message, then to the whole message on its way out) with the same
result.
"""

from __future__ import annotations

import unicodedata

_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
#: invisible characters that reorder what follows them (CVE-2021-42574, "Trojan Source")
_BIDI = frozenset("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")


def _escape(ch: str) -> str:
    if ch in _NAMED:
        return _NAMED[ch]
    code = ord(ch)
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def _unsafe(ch: str) -> bool:
    return ch in _BIDI or unicodedata.category(ch) in ("Cc", "Zl", "Zp")


def printable(text: object) -> str:
    """``str(text)`` on one line, its control characters escaped (see the module docstring)."""
    s = text if isinstance(text, str) else str(text)
    if s.isprintable():  # the common case: nothing to do (spaces are printable, tabs are not)
        return s
    return "".join(_escape(ch) if _unsafe(ch) else ch for ch in s)


def quoted(text: object) -> str:
    """A name from outside in a message: ``'<printable(text)>'``."""
    return f"'{printable(text)}'"

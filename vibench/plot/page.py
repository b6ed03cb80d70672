"""The HTML page of ``vibench report``: sections, notes (one per cause), inline SVG figures, and
the style sheet -- one self-contained file, no scripts, no fetches."""

from __future__ import annotations

import html
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any

from vibench import __version__
from vibench.errors import VibenchError
from vibench.plot import style as st

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:2em auto;
max-width:min(1800px,96vw);padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{font-size:1.3em;border-bottom:1px solid #ccc;margin-top:2em}
h3{font-size:1.05em;margin-top:1.5em}
table{border-collapse:collapse;margin:.5em 0 1.5em;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em}td.num{text-align:right;font-variant-numeric:tabular-nums}
th{background:#f3f3f3}td.best{font-weight:bold}td.worst{font-style:italic;color:#8a1c1c}
.avg{border-left:2px solid #888}td.ns{color:#777}
p.caption{color:#555;font-size:.9em;margin-bottom:.2em}
figure{margin:1em 0}figure svg{max-width:100%;height:auto}figcaption{color:#555;font-size:.9em}
@media (min-width:1300px){figure{display:inline-block;vertical-align:top;width:calc(50% - 1.5em);
margin-right:1em}}
details{margin:.3em 0}summary{cursor:pointer}pre{background:#f7f7f7;padding:.6em;overflow:auto;
font-size:.8em}p.note{color:#8a5a00}nav a{margin-right:1em}
"""


@dataclass
class _Note:
    """One cause and the subjects it holds for, rendered as one note."""

    cause: str
    subjects: list[str]

    def __str__(self) -> str:
        return f'<p class="note">{escape(", ".join(dict.fromkeys(self.subjects)))}: {escape(self.cause)}</p>'


@dataclass
class Page:
    title: str
    parts: list[str | _Note] = field(default_factory=list)
    toc: list[tuple[str, str]] = field(default_factory=list)

    def section(self, anchor: str, heading: str) -> None:
        self.toc.append((anchor, heading))
        self.parts.append(f'<h2 id="{anchor}">{escape(heading)}</h2>')

    def add(self, text: str) -> None:
        self.parts.append(text)

    def note(self, text: str, subject: str | None = None) -> None:
        """A note; notes of one cause for several subjects (``ate: ...``, ``are: ...``) become one
        note naming them all, where the first stood."""
        if subject is None:
            self.parts.append(f'<p class="note">{escape(text)}</p>')
            return
        for part in self.parts:
            if isinstance(part, _Note) and part.cause == text:
                part.subjects.append(subject)
                return
        self.parts.append(_Note(text, [subject]))

    def figure(self, caption: str, build: Callable[[], Any]) -> bool:
        """Draw and inline a figure; a figure that cannot be drawn becomes a note."""
        try:
            with st.rc("default"):
                svg = st.render(build(), "svg").decode("utf-8")
        except VibenchError as exc:
            self.note(f"{caption}: not drawn ({exc})")
            return False
        svg = svg[svg.index("<svg") :]
        self.parts.append(f"<figure>{svg}<figcaption>{escape(caption)}</figcaption></figure>")
        return True

    def html(self) -> str:
        nav = " ".join(f'<a href="#{a}">{escape(h)}</a>' for a, h in self.toc)
        stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="generator" content="vibench {__version__}">'
            f"<title>{escape(self.title)}</title><style>{_CSS}</style></head><body>"
            f"<h1>{escape(self.title)}</h1><p>vibench {__version__}, {stamp}</p>"
            f"<nav>{nav}</nav>" + "\n".join(str(p) for p in self.parts) + "</body></html>\n"
        )


def escape(text: Any) -> str:
    return html.escape(str(text), quote=True)

"""Where a download's bytes came from, kept beside them (``<name>.json``): the URL, the byte span
of it (a member of a remote zip) and the version the server named (ETag or Last-Modified, for
If-Range). A ``.part`` is resumed, and a complete file without a checksum reused, only for the
source recorded beside it; a file of another source is deleted and fetched again, never spliced
onto or trusted. The record moves with its file (part -> file -> ``.bad``) and goes with it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def side(path: Path) -> Path:
    """The source record of ``path``."""
    return path.with_name(path.name + ".json")


def record_source(path: Path, url: str, span: tuple[int, int] | None, validator: str | None) -> None:
    """Record that ``path``'s bytes are ``url``'s (its ``span``, of version ``validator``)."""
    from vibench.files.atomic import write_text_atomic

    meta = {"url": url, "span": list(span) if span else None, "validator": validator}
    write_text_atomic(side(path), json.dumps(meta) + "\n")


def source_of(path: Path) -> dict[str, Any]:
    """The record beside ``path`` ({} where there is none, or it cannot be read)."""
    try:
        meta = json.loads(side(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def same_source(path: Path, url: str, span: tuple[int, int] | None) -> bool:
    """Whether ``path``'s bytes are recorded as ``url``'s (and of the same ``span``)."""
    meta = source_of(path)
    return meta.get("url") == url and meta.get("span") == (list(span) if span else None)


def discard(path: Path) -> None:
    """Delete ``path`` and its record (either may be missing)."""
    path.unlink(missing_ok=True)
    side(path).unlink(missing_ok=True)


def move(path: Path, dest: Path) -> None:
    """Rename ``path`` to ``dest``, its record with it."""
    os.replace(path, dest)
    if side(path).exists():
        os.replace(side(path), side(dest))
    else:
        side(dest).unlink(missing_ok=True)


def set_aside(path: Path, dest: Path) -> Path:
    """Move ``path`` (the download of ``dest``, or ``dest`` itself) to ``<dest>.bad``, where it is
    never used again; its record goes. The ``.bad`` path."""
    bad = dest.with_name(dest.name + ".bad")
    os.replace(path, bad)
    side(path).unlink(missing_ok=True)
    return bad

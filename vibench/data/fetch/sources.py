"""Where a dataset's files come from: the ``download:`` section of a datasets.yaml entry.

The registry is data, not code. Per sequence, the files to fetch, each with its path under the
section's ``base`` URL (or a full URL), its size and checksum where the publisher gives them, and
where it goes under the dataset root::

    download:
      base: http://robotics.ethz.ch/~asl-datasets/ijrr_euroc_mav_dataset/
      about: where the URLs and checksums come from, and how they were checked
      md5_files: false      # true: the publisher puts <file>.md5 beside each file
      strip: 0              # leading folders dropped from archive members (default for every file)
      files:
        V1_01: vicon_room1/V1_01_easy/V1_01_easy.zip          # just the path ...
        V1_02: {path: vicon_room1/V1_02_medium/V1_02_medium.zip, size: 1234, md5: null}
        af:                                                    # ... or several files
          - {path: af.zip, into: visensor/af}
          - {url: https://raw.githubusercontent.com/.../pose.txt, into: ground_truth/af}

Where a publisher ships several sequences in one archive (EuRoC's Research Collection: one zip
per room), the section's ``bundles`` name those archives, and a file ``in: <bundle>`` gives its
path inside it: fetching the sequence downloads the bundle (verified against the publisher's
checksum), takes the file out of it (its CRC checked) and goes on as with a file of its own.

A file ending in ``.zip``, ``.tar``, ``.tar.gz``/``.tgz`` is unpacked into ``into`` (default: the
sequence's folder); any other file is placed there as it is. An unknown checksum is ``null``: the
first download's sha256 is recorded beside the data (trust on first use) -- never invented.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vibench.data.names import path_component
from vibench.errors import InputFileError, UnknownNameError

ARCHIVE_SUFFIXES = (".zip", ".tar", ".tar.gz", ".tgz")
_BUNDLE_KEYS = {"path", "url", "size", "sha256", "md5"}
_FILE_KEYS = {*_BUNDLE_KEYS, "into", "strip", "in"}
_SECTION_KEYS = {"base", "about", "md5_files", "strip", "files", "bundles"}
_HEX = {"sha256": 64, "md5": 32}
_URL = re.compile(r"^(https?|file)://")


def _join(base: str, path: str) -> str:
    return path if "://" in path else base.rstrip("/") + "/" + path.lstrip("/")


@dataclass(frozen=True)
class Bundle:
    """An archive a publisher ships several sequences' files in (EuRoC's ``vicon_room1.zip``)."""

    name: str
    path: str  # under base, or a full URL
    size: int | None = None
    sha256: str | None = None
    md5: str | None = None


@dataclass(frozen=True)
class RemoteFile:
    """One file of a sequence: where it is published, what it must be, where it goes."""

    sequence: str
    path: str  # under the section's base URL, a full URL, or (``bundle``) its path inside the bundle
    into: str  # folder under the dataset root ("a/b"), where it is unpacked or placed
    size: int | None = None
    sha256: str | None = None
    md5: str | None = None
    strip: int = 0
    md5_file: bool = False  # the publisher's <url>.md5 holds its md5
    bundle: Bundle | None = None

    @property
    def name(self) -> str:
        """The file's published name (``V1_01_easy.zip``): what ``--from`` looks it up by."""
        return self.path.rstrip("/").rsplit("/", 1)[-1]

    @property
    def is_archive(self) -> bool:
        return self.name.lower().endswith(ARCHIVE_SUFFIXES)

    def source(self, base: str, mirror: str | None = None) -> tuple[str, Bundle | None]:
        """The URL to fetch, and the bundle it is (None: the file itself). ``mirror`` (a base
        URL or a local folder) replaces the registry's base: a URL is asked for the file by its
        published name; a folder is searched for it by its registry path, any tail of that path
        or its name, and else for its bundle by name."""
        if mirror is not None and "://" in mirror:
            return mirror.rstrip("/") + "/" + self.name, None
        if mirror is not None:
            folder = Path(mirror).expanduser().resolve()
            parts = self.path.split("://")[-1].strip("/").split("/")
            for i in range(len(parts)):
                candidate = folder.joinpath(*parts[i:])
                if candidate.is_file():
                    return candidate.as_uri(), None
            if self.bundle is not None and (folder / self.bundle.name).is_file():
                return (folder / self.bundle.name).as_uri(), self.bundle
            return (folder / self.name).as_uri(), None
        if self.bundle is not None:
            return _join(base, self.bundle.path), self.bundle
        return _join(base, self.path), None


@dataclass(frozen=True)
class DownloadSpec:
    base: str
    files: dict[str, tuple[RemoteFile, ...]]  # sequence -> its files
    about: str = ""
    bundles: dict[str, Bundle] = field(default_factory=dict)


def _unknown(origin: str, what: str, name: str, known: Any) -> InputFileError:
    return InputFileError(origin, str(UnknownNameError(what, name, known)))


def _check_into(value: str, origin: str, where: str) -> str:
    parts = [p for p in value.strip("/").split("/") if p]
    if not parts or value.startswith("/"):
        raise InputFileError(
            origin, f"{where}: 'into' must be a folder under the dataset root, got {value!r}"
        )
    for p in parts:
        path_component(p, f"{where}: a folder of 'into'", origin)
    return "/".join(parts)


def _int(value: Any, origin: str, where: str, low: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise InputFileError(origin, f"{where} must be a whole number >= {low}, got {value!r}")
    return value


def _checksum(value: Any, kind: str, origin: str, where: str) -> str | None:
    if value is None:
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        raise InputFileError(
            origin, f"{where}.{kind} reads as a number ({value!r}): quote the checksum in the YAML file"
        )
    text = str(value).strip().lower()
    if not re.fullmatch(f"[0-9a-f]{{{_HEX[kind]}}}", text):
        raise InputFileError(origin, f"{where}.{kind} must be {_HEX[kind]} hex digits or null, got {value!r}")
    return text


def _located(raw: Any, keys: set[str], origin: str, where: str) -> tuple[dict[Any, Any], str]:
    """A file's mapping (a bare string is its path) and its path or URL, checked."""
    if isinstance(raw, str):
        raw = {"path": raw}
    if not isinstance(raw, dict):
        raise InputFileError(origin, f"{where} must be a path or a mapping with 'path' or 'url'")
    unknown = set(map(str, raw)) - keys
    if unknown:
        raise _unknown(origin, f"field in {where}", sorted(unknown)[0], keys)
    if ("path" in raw) == ("url" in raw):
        raise InputFileError(origin, f"{where} needs one of 'path' (under base) or 'url'")
    path = str(raw.get("path") or raw.get("url"))
    if "url" in raw and not _URL.match(path):
        raise InputFileError(origin, f"{where}.url must be an http, https or file URL, got {path!r}")
    if "path" in raw and ("://" in path or ".." in path.split("/") or not path.strip("/")):
        raise InputFileError(origin, f"{where}.path must be a path under base (no '..'), got {path!r}")
    return raw, path


def _sized(raw: dict[Any, Any], origin: str, where: str) -> dict[str, Any]:
    size = raw.get("size")
    return {
        "size": None if size is None else _int(size, origin, f"{where}.size", 1),
        "sha256": _checksum(raw.get("sha256"), "sha256", origin, where),
        "md5": _checksum(raw.get("md5"), "md5", origin, where),
    }


def _bundle(name: str, raw: Any, origin: str, where: str) -> Bundle:
    path_component(name, f"{where}: a bundle's name", origin)
    raw, path = _located(raw, _BUNDLE_KEYS, origin, where)
    return Bundle(name=name, path=path, **_sized(raw, origin, where))


def _file(
    seq: str,
    raw: Any,
    folder: str,
    defaults: dict[str, Any],
    bundles: dict[str, Bundle],
    origin: str,
    where: str,
) -> RemoteFile:
    raw, path = _located(raw, _FILE_KEYS, origin, where)
    bundle = None
    if "in" in raw:
        bundle = bundles.get(str(raw["in"]))
        if bundle is None:
            raise _unknown(origin, f"bundle in {where}.in", str(raw["in"]), bundles)
        if "url" in raw:
            raise InputFileError(origin, f"{where}: a file 'in' a bundle gives its 'path' inside it")
    return RemoteFile(
        sequence=seq,
        path=path,
        into=_check_into(str(raw.get("into", folder)), origin, where),
        strip=_int(raw.get("strip", defaults["strip"]), origin, f"{where}.strip"),
        md5_file=defaults["md5_files"],
        bundle=bundle,
        **_sized(raw, origin, where),
    )


def parse_download(raw: Any, sequences: dict[str, str], origin: str, where: str) -> DownloadSpec | None:
    """The ``download:`` section of an entry (None when it has none)."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise InputFileError(origin, f"{where} must be a mapping with 'base' and 'files'")
    unknown = set(map(str, raw)) - _SECTION_KEYS
    if unknown:
        raise _unknown(origin, f"field in {where}", sorted(unknown)[0], _SECTION_KEYS)
    files_raw = raw.get("files")
    if not isinstance(files_raw, dict) or not files_raw:
        raise InputFileError(origin, f"{where}.files must map sequence names to their files")
    base = str(raw.get("base") or "")
    if base and not _URL.match(base):
        raise InputFileError(origin, f"{where}.base must be an http, https or file URL, got {base!r}")
    md5_files = raw.get("md5_files", False)
    if not isinstance(md5_files, bool):
        raise InputFileError(origin, f"{where}.md5_files must be true or false, got {md5_files!r}")
    defaults = {"strip": _int(raw.get("strip", 0), origin, f"{where}.strip"), "md5_files": md5_files}
    bundles_raw = raw.get("bundles") or {}
    if not isinstance(bundles_raw, dict):
        raise InputFileError(origin, f"{where}.bundles must map archive names to their files")
    bundles = {str(n): _bundle(str(n), b, origin, f"{where}.bundles.{n}") for n, b in bundles_raw.items()}
    files: dict[str, tuple[RemoteFile, ...]] = {}
    for key, body in files_raw.items():
        seq = str(key)
        if seq not in sequences:
            raise _unknown(origin, f"sequence in {where}.files", seq, sequences)
        many = isinstance(body, list)
        files[seq] = tuple(
            _file(
                seq,
                item,
                sequences[seq],
                defaults,
                bundles,
                origin,
                f"{where}.files.{seq}" + (f"[{i}]" if many else ""),
            )
            for i, item in enumerate(body if many else [body])
        )
        for f in files[seq]:
            located = f.bundle.path if f.bundle is not None else f.path
            if not base and "://" not in located:
                raise InputFileError(origin, f"{where}.files.{seq}: a 'path' needs the section's 'base' URL")
    return DownloadSpec(base=base, files=files, about=str(raw.get("about") or ""), bundles=bundles)

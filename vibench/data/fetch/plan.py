"""What ``vibench data fetch`` would do: per sequence, each file's URL, where it goes, how it is
verified (:func:`plan`), and the record of what a root has fetched (``vibench-fetch.json``)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vibench.data.fetch.sources import Bundle, DownloadSpec, RemoteFile
from vibench.errors import VibenchError

RECORD = "vibench-fetch.json"
WORK = ".vibench-fetch"


@dataclass
class FilePlan:
    file: RemoteFile
    url: str
    download: Path  # where the download goes: the file, or the bundle holding it
    archive: Path  # the file itself (taken out of the bundle when there is one)
    on_disk: int  # bytes of the download already there (complete, or a part)
    size: int | None  # the download's, where the publisher gives it
    sha256: str | None  # expected: the registry's, else the one recorded at the first fetch
    md5: str | None  # expected: the registry's (a publisher's .md5 file is read at fetch time)
    check: str  # how it will be verified, in words
    key: str  # its entry in the record: "<sequence>/<name>", or a bundle's name
    root: Path  # the dataset root
    bundle: Bundle | None = None
    ranged: bool = False  # only the file's bytes are fetched out of the (remote zip) bundle

    @property
    def remaining(self) -> int | None:
        return None if self.size is None else max(0, self.size - self.on_disk)


@dataclass
class SequencePlan:
    sequence: str
    present: bool
    files: list[FilePlan] = field(default_factory=list)


def read_record(root: Path) -> dict[str, Any]:
    path = root / RECORD
    if not path.exists():
        return {"files": {}, "sequences": {}}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        from vibench.errors import InputFileError

        raise InputFileError(path, f"cannot be read as JSON ({exc}); move it away to fetch afresh") from None
    data.setdefault("files", {})
    data.setdefault("sequences", {})
    return data


def write_record(root: Path, record: dict[str, Any]) -> None:
    from vibench.files.atomic import write_text_atomic

    write_text_atomic(root / RECORD, json.dumps(record, indent=2, sort_keys=True) + "\n")


def spec_of(loader: Any) -> DownloadSpec:
    cfg = loader.config
    if cfg.download is None:
        raise VibenchError(
            f"dataset '{cfg.name}' has no download entry in {cfg.origin or 'datasets.yaml'}; "
            f"fetch it by hand (source: {cfg.source or 'unknown'}) or add a 'download:' section"
        )
    return cfg.download


def _on_disk(path: Path, final: Path | None = None, url: str | None = None) -> int:
    """Bytes of ``final`` (else of ``path``'s part) there; a part of another source than ``url``
    counts none (it is not resumed)."""
    from vibench.data.fetch.source_record import source_of

    part = path.with_name(path.name + ".part")
    final = final or path
    if final.exists():
        return final.stat().st_size
    if not part.exists() or (url is not None and source_of(part).get("url") != url):
        return 0
    return part.stat().st_size


def plan(
    loader: Any, sequences: list[str] | None = None, mirror: str | None = None, whole_bundles: bool = False
) -> list[SequencePlan]:
    """What fetching ``sequences`` (all with files by default) would do, without doing it. A file
    inside a remote zip bundle is fetched alone (HTTP Range, CRC-checked) unless ``whole_bundles``
    (the whole bundle, checked against the publisher's checksum). A sequence's own files download
    to ``downloads/<sequence>/`` (names repeat across sequences: PennCOSYVIO's ``pose.txt``), a
    bundle to ``downloads/``, shared."""
    spec = spec_of(loader)
    cfg = loader.config
    root: Path = cfg.root
    names = list(sequences) if sequences else list(spec.files)
    record = read_record(root)
    downloads = root / WORK / "downloads"
    plans = []
    for seq in names:
        cfg.folder(seq)  # an unknown sequence: one error with the names it has
        if seq not in spec.files:
            raise VibenchError(
                f"sequence '{seq}' of dataset '{cfg.name}' has no published file in the registry "
                f"(it lists: {', '.join(spec.files)})"
            )
        sp = SequencePlan(seq, loader.is_present(seq))
        for f in spec.files[seq]:
            url, bundle = f.source(spec.base, mirror)
            own = downloads / seq / f.name
            key = f"{seq}/{f.name}"
            if bundle is not None and not whole_bundles and _rangeable(url, bundle):
                recorded = record["files"].get(key, {}).get("sha256")
                raw = own.with_name(f.name + ".zipped")
                check = f"CRC-32 from {bundle.name}'s directory; sha256 " + (
                    "recorded at the first fetch" if recorded else "recorded (trust on first use)"
                )
                sp.files.append(
                    FilePlan(
                        f,
                        url,
                        raw,
                        own,
                        _on_disk(raw, own),
                        f.size,
                        f.sha256 or recorded,
                        None,
                        check,
                        key,
                        root,
                        bundle,
                        ranged=True,
                    )
                )
                continue
            published: Any = bundle or f  # what is downloaded: its name, size, checksums
            key = bundle.name if bundle is not None else key
            target = downloads / bundle.name if bundle is not None else own
            recorded = record["files"].get(key, {}).get("sha256")
            check = (
                "sha256 (registry)"
                if published.sha256
                else "md5 (registry)"
                if published.md5
                else "sha256 (recorded at the first fetch)"
                if recorded
                else "md5 (the publisher's .md5 file)"
                if f.md5_file
                else "none published: sha256 recorded (trust on first use)"
            )
            sp.files.append(
                FilePlan(
                    f,
                    url,
                    target,
                    own,
                    _on_disk(target, url=url),
                    published.size,
                    published.sha256 or recorded,
                    published.md5,
                    check,
                    key,
                    root,
                    bundle,
                )
            )
        plans.append(sp)
    return plans


def is_zip(bundle: Bundle) -> bool:
    return bundle.name.lower().endswith(".zip")


def _rangeable(url: str, bundle: Bundle) -> bool:
    return url.startswith(("http://", "https://")) and is_zip(bundle)

"""Issue #32, "Offline and slow paths": `vibench data fetch` without a network. For every dataset
with a ``download:`` section, a host whose name does not resolve and a host that refuses the
connection stop the fetch at once (no retries, no waits) with one line that names the host and
the command to fetch from a local copy (``--from``), and the root is left as it was; the dry run
shows the registry's sizes and every URL whole; `vibench data check` says how to fetch an absent
sequence.

No test here reaches the network: names are answered by a stub resolver (``nonexistent.invalid``
never resolves, RFC 6761, and so is every name but 127.0.0.1's here), and a refused connection is
a closed port on 127.0.0.1."""

from __future__ import annotations

import shutil
import socket
from pathlib import Path
from typing import Any

import pytest
import yaml
from test_fetch import MICRO, one_line_error

from conftest import shared
from plot_fixtures import run

REGISTRY = Path(__file__).resolve().parents[1] / "vibench" / "datasets.yaml"
SHIPPED: dict[str, Any] = yaml.safe_load(REGISTRY.read_text(encoding="utf-8"))["datasets"]
FETCHABLE = sorted(name for name, entry in SHIPPED.items() if entry.get("download"))
SEQUENCES = [(name, seq) for name in FETCHABLE for seq in SHIPPED[name]["download"]["files"]]
NOWHERE = "nonexistent.invalid"


def test_every_published_dataset_is_covered():
    assert {"euroc", "tumvi", "penncosyvio"} <= set(FETCHABLE)


@pytest.fixture(autouse=True)
def offline(monkeypatch):
    """No name resolves but 127.0.0.1's (as without a network), and no retry waits: the names
    asked for and the sleeps asked for are recorded."""
    real = socket.getaddrinfo
    asked: list[str] = []
    slept: list[float] = []

    def getaddrinfo(host: Any, *args: Any, **kwargs: Any) -> Any:
        if host in ("127.0.0.1", b"127.0.0.1"):
            return real(host, *args, **kwargs)
        asked.append(str(host))
        raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")

    monkeypatch.setattr(socket, "getaddrinfo", getaddrinfo)
    import vibench.data.fetch.download as dl

    monkeypatch.setattr(dl.time, "sleep", slept.append)
    return asked, slept


@pytest.fixture
def closed_port() -> int:
    """A port on 127.0.0.1 that nothing listens on: a connection there is refused at once."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _moved(url: str, host: str) -> str:
    scheme, _, rest = url.partition("://")
    return f"http://{host}/{rest.partition('/')[2]}"


def registry_at(tmp_path: Path, host: str) -> Path:
    """The shipped entries with a download section, every URL of theirs moved to ``host``."""
    entries: dict[str, Any] = {}
    for name in FETCHABLE:
        entry = yaml.safe_load(yaml.safe_dump(SHIPPED[name]))
        dl = entry["download"]
        dl["base"] = _moved(dl["base"], host)
        for files in dl["files"].values():
            for f in files if isinstance(files, list) else [files]:
                if isinstance(f, dict) and "url" in f:
                    f["url"] = _moved(f["url"], host)
        for bundle in (dl.get("bundles") or {}).values():
            if isinstance(bundle, dict) and "url" in bundle:
                bundle["url"] = _moved(bundle["url"], host)
        entries[name] = entry
    path = tmp_path / f"at-{host.replace(':', '-')}.yaml"
    path.write_text(yaml.safe_dump({"version": 1, "datasets": entries}), encoding="utf-8")
    return path


def tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def assert_stopped_at_once(res, offline, *fragments: str) -> str:
    """One error line with ``fragments``, and no retry: no "trying again", no wait."""
    one_line_error(res, *fragments)
    _, slept = offline
    assert "trying again" not in res.stderr and slept == [], res.stderr
    return res.stderr.strip().splitlines()[-1]


# ----------------------------------------------------------------------------- unreachable hosts


@pytest.mark.parametrize(("kind", "why"), [("dns", "name not resolved"), ("refused", "connection refused")])
@pytest.mark.parametrize(("dataset", "sequence"), SEQUENCES)
def test_an_unreachable_host_stops_at_once_with_one_line_naming_from(
    dataset, sequence, kind, why, offline, closed_port, tmp_path
):
    """Each sequence's first request (a remote zip's directory for EuRoC, the publisher's .md5 for
    most TUM-VI rooms, a tar or a pinned ground-truth file for PennCOSYVIO) meets a host that
    cannot be reached: the same line for all, and the root as it was."""
    host = NOWHERE if kind == "dns" else f"127.0.0.1:{closed_port}"
    root = tmp_path / "root"
    root.mkdir()
    (root / "notes.txt").write_text("mine\n")
    before = tree(root)
    res = run(
        "data", "fetch", dataset, "-s", sequence, "--root", root, "--datasets", registry_at(tmp_path, host)
    )
    line = assert_stopped_at_once(
        res,
        offline,
        f"cannot reach {host} ({why}) for http://{host}/",
        f"fetch from a local copy: vibench data fetch {dataset} -s {sequence} --from DIR",
    )
    assert "`" not in line  # in the command line's words (`mirror` is --from)
    assert tree(root) == before


@pytest.mark.parametrize("dataset", FETCHABLE)
def test_a_whole_dataset_offline_names_the_whole_fetch_and_leaves_no_root(dataset, offline, tmp_path):
    root = tmp_path / dataset
    res = run("data", "fetch", dataset, "--root", root, "--datasets", registry_at(tmp_path, NOWHERE))
    line = assert_stopped_at_once(
        res, offline, f"cannot reach {NOWHERE}", f"vibench data fetch {dataset} --from DIR"
    )
    assert " -s " not in line  # every sequence was asked for: the same command, from a copy
    assert not root.exists()  # the root the refused fetch made is gone again


@pytest.mark.parametrize("dataset", FETCHABLE)
def test_a_mirror_that_refuses_is_the_same_one_line(dataset, offline, closed_port, tmp_path):
    """`--from URL` of a mirror that is not running, with the shipped registry."""
    sequence = next(iter(SHIPPED[dataset]["download"]["files"]))
    mirror = f"http://127.0.0.1:{closed_port}/"
    res = run("data", "fetch", dataset, "-s", sequence, "--root", tmp_path / "r", "--from", mirror)
    assert_stopped_at_once(
        res,
        offline,
        f"cannot reach 127.0.0.1:{closed_port} (connection refused) for {mirror}",
        f"vibench data fetch {dataset} -s {sequence} --from DIR",
    )
    assert not (tmp_path / "r").exists()


def test_the_transfer_calls_do_not_retry_an_unreachable_host(offline, closed_port, tmp_path):
    from vibench.data.fetch.download import TransientError, UnreachableError, download
    from vibench.data.fetch.remote_zip import find_member
    from vibench.data.fetch.transfers import publisher_md5

    said: list[str] = []
    for url in (f"http://{NOWHERE}/a.zip", f"http://127.0.0.1:{closed_port}/a.zip"):
        with pytest.raises(UnreachableError) as err:
            download(url, tmp_path / "a.zip", retries=3, on_retry=said.append)
        assert not isinstance(err.value, TransientError) and url in str(err.value)
        with pytest.raises(UnreachableError):
            publisher_md5(url, said.append, retries=3)
        with pytest.raises(UnreachableError):
            find_member(url, "a/b.zip")
    assert said == [] and offline[1] == []
    assert not any(tmp_path.iterdir())  # not even a part


# ----------------------------------------------------------------------------- the dry run


def _size_text(n: int) -> str:
    from vibench.data.fetch.download import size_text

    return size_text(n)


@pytest.mark.parametrize("dataset", FETCHABLE)
def test_the_dry_run_shows_the_registrys_sizes_and_whole_urls_at_80_columns(
    dataset, offline, tmp_path, monkeypatch
):
    monkeypatch.setenv("TERMINAL_WIDTH", "80")
    res = run("data", "fetch", dataset, "--dry-run", "--root", tmp_path / dataset)
    assert res.exit_code == 0, res.output
    asked, _ = offline
    assert asked == []  # a dry run touches no network: the sizes are the registry's
    lines = res.stdout.splitlines()
    table = [line for line in lines if line[:1] in "┏┃┡│└"]
    assert table and all(len(line) <= 80 for line in table)
    spec = SHIPPED[dataset]["download"]
    bundles = spec.get("bundles") or {}
    cells = [c.strip() for line in table for c in line.split("│")]
    unsized = 0
    for files in spec["files"].values():
        for f in files if isinstance(files, list) else [files]:
            f = f if isinstance(f, dict) else {"path": f}
            bundle = bundles.get(f.get("in"), {})
            size = f.get("size") or bundle.get("size")
            if size:
                assert _size_text(size) in res.stdout
            else:
                unsized += 1
            url = f.get("url") or spec["base"] + (bundle.get("path") or f["path"])
            numbered = [line for line in lines if line.endswith(f"] {url}")]
            assert len(numbered) == 1, url  # whole, on a line of its own, once
            ref = numbered[0].split(" ", 1)[0]  # "[n]", as the table's file names it
            assert any(line.rstrip(" │").endswith(ref) or f" {ref} " in line for line in table)
    assert cells.count("unknown") == unsized  # only what the registry gives no size for
    if unsized:
        assert "unknown: the registry gives no size" in res.stdout
    assert "would fetch" in lines[-1]


def test_the_dry_run_of_euroc_says_each_file_is_part_of_its_room_zip(offline, tmp_path, monkeypatch):
    monkeypatch.setenv("TERMINAL_WIDTH", "80")
    res = run("data", "fetch", "euroc", "-s", "MH_01,V1_01", "--dry-run", "--root", tmp_path / "e")
    assert res.exit_code == 0, res.output
    assert "part of 12.68 GB" in res.stdout and "part of 6.04 GB" in res.stdout
    assert "unknown" not in res.stdout  # the room zips' sizes are in the registry
    summary = "would fetch 2 file(s) for 2 sequence(s), 2 out of remote zips (sized when fetched); 0 present"
    assert summary in res.stdout


# ----------------------------------------------------------------------------- data check


@pytest.mark.parametrize("dataset", FETCHABLE)
def test_data_check_says_how_to_fetch_an_absent_sequence(dataset, tmp_path, monkeypatch):
    monkeypatch.setenv("TERMINAL_WIDTH", "80")
    root = tmp_path / "root"
    root.mkdir()
    first, second = list(SHIPPED[dataset]["download"]["files"])[:2]
    res = run("data", "check", dataset, "-s", first, "-s", second, "--data-root", root)
    assert res.exit_code == 1
    lines = res.stdout.splitlines()
    for seq in (first, second):
        assert f"{seq}: not downloaded: vibench data fetch {dataset} -s {seq} --data-root {root}" in lines
    assert "data.csv" not in res.stdout and "pose.txt" not in res.stdout  # no wrapped csv path
    assert res.stderr.strip().splitlines() == [
        f"error: 2 of 2 sequences of '{dataset}' are not on disk ({first}, {second}; see above)"
    ]


def test_data_check_without_a_download_section_says_where_it_looked(tmp_path):
    root = tmp_path / "mine"
    root.mkdir()
    user = tmp_path / "d.yaml"
    user.write_text(f"datasets:\n  mine:\n    loader: euroc\n    root: {root}\n    sequences: {{a: a_x}}\n")
    res = run("data", "check", "mine", "--datasets", user)
    assert res.exit_code == 1
    assert f"a: not present under {root}" in res.stdout.splitlines()
    assert "vibench data fetch" not in res.output


def test_data_check_tables_the_present_and_lists_the_absent(tmp_path, monkeypatch):
    monkeypatch.setenv("TERMINAL_WIDTH", "80")
    root = tmp_path / "euroc"
    shutil.copytree(shared(MICRO), root / "V1_01_easy")
    res = run("data", "check", "euroc", "-s", "V1_01", "-s", "V1_02", "--data-root", root)
    assert res.exit_code == 1
    table = [line for line in res.stdout.splitlines() if line.startswith("│")]
    assert any("V1_01" in line for line in table) and not any("V1_02" in line for line in table)
    assert f"V1_02: not downloaded: vibench data fetch euroc -s V1_02 --data-root {root}" in res.stdout
    assert "1 of 2 sequences of 'euroc' are not on disk (V1_02; see above)" in res.stderr

"""Fetch throughput against a local server, beside a plain ``curl`` of the same file, in one run.

    python benchmarks/bench_fetch.py                 # a 256 MB file, 3 repetitions
    python benchmarks/bench_fetch.py --mb 1024 --reps 5

The server is ``python -m http.server`` in its own process on 127.0.0.1 (one core of the two);
each client downloads the same file into a fresh folder:

- ``curl``: ``curl -sS -o FILE URL`` (the transfer alone);
- ``vibench download``: :func:`vibench.data.fetch.download.download` -- the transfer through a
  ``.part``, fsync, then the sha256 of the whole file read back and checked, then the rename;
- ``vibench download + md5``: the same with the publisher's md5 checked as well (TUM-VI, EuRoC).

With ``../shared/data/euroc/V1_01_easy_micro`` present it also times the whole ``vibench data
fetch euroc`` of that sequence's zip (download, verify, unpack, place, check) beside ``curl`` +
``unzip`` of the same zip. Medians of ``--reps`` runs; the page cache is warm (a local server
measures the client's own cost, not a network's).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vibench.data.fetch.download import download  # noqa: E402
from vibench.quickstart import probe_gflops  # noqa: E402

MICRO = ROOT.parent / "shared" / "data" / "euroc" / "V1_01_easy_micro"


def _serve(folder: Path) -> tuple[subprocess.Popen, str]:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1", "--directory", str(folder)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    url = f"http://127.0.0.1:{port}"
    for _ in range(100):
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.1):
                return proc, url
        except OSError:
            time.sleep(0.05)
    raise SystemExit("the local server did not start")


def _median_s(fn, reps: int, work: Path) -> float:
    times = []
    for i in range(reps):
        dest = work / f"rep{i}"
        dest.mkdir()
        t0 = time.perf_counter()
        fn(dest)
        times.append(time.perf_counter() - t0)
        shutil.rmtree(dest)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mb", type=int, default=256, help="size of the served file in MB")
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    if shutil.which("curl") is None:
        raise SystemExit("curl is not installed (apt-get install curl)")
    with tempfile.TemporaryDirectory(prefix="vibench-bench-fetch-") as tmp:
        tmp_path = Path(tmp)
        served = tmp_path / "served"
        served.mkdir()
        blob = served / "blob.bin"
        with open(blob, "wb") as fh:
            for _ in range(args.mb):
                fh.write(os.urandom(1 << 20))
        size = blob.stat().st_size
        sha = hashlib.sha256(blob.read_bytes()).hexdigest()
        md5 = hashlib.md5(blob.read_bytes()).hexdigest()  # noqa: S324 -- what publishers give
        micro_zip = None
        if MICRO.is_dir():
            micro_zip = served / "V1_01_easy.zip"
            with zipfile.ZipFile(micro_zip, "w", zipfile.ZIP_STORED) as zf:
                for p in sorted(MICRO.rglob("*")):
                    zf.write(p, p.relative_to(MICRO).as_posix())
        server, url = _serve(served)
        work = tmp_path / "work"
        work.mkdir()
        rows = []
        try:
            env = {**os.environ, "VIBENCH_FSYNC": os.environ.get("VIBENCH_FSYNC", "1")}
            curl = _median_s(
                lambda d: subprocess.run(
                    ["curl", "-sS", "-o", str(d / "blob.bin"), f"{url}/blob.bin"], check=True
                ),
                args.reps,
                work,
            )
            ours = _median_s(
                lambda d: download(f"{url}/blob.bin", d / "blob.bin", size=size, sha256=sha), args.reps, work
            )
            ours_md5 = _median_s(
                lambda d: download(f"{url}/blob.bin", d / "blob.bin", size=size, sha256=sha, md5=md5),
                args.reps,
                work,
            )
            mb = size / 1e6
            rows += [
                ("curl -o", curl, f"{mb / curl:.0f} MB/s", "1.00x"),
                ("vibench download (sha256 checked)", ours, f"{mb / ours:.0f} MB/s", f"{ours / curl:.2f}x"),
                (
                    "vibench download (sha256 + md5)",
                    ours_md5,
                    f"{mb / ours_md5:.0f} MB/s",
                    f"{ours_md5 / curl:.2f}x",
                ),
            ]
            if micro_zip is not None:

                def curl_unzip(d: Path) -> None:
                    subprocess.run(
                        ["curl", "-sS", "-o", str(d / "V1_01_easy.zip"), f"{url}/V1_01_easy.zip"], check=True
                    )
                    with zipfile.ZipFile(d / "V1_01_easy.zip") as zf:
                        zf.extractall(d / "V1_01_easy")

                def fetch(d: Path) -> None:
                    subprocess.run(
                        [
                            sys.executable,
                            "-m",
                            "vibench",
                            "data",
                            "fetch",
                            "euroc",
                            "-s",
                            "V1_01",
                            "--root",
                            str(d),
                            "--from",
                            url,
                        ],
                        check=True,
                        env=env,
                        stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL,
                    )

                startup = _median_s(
                    lambda d: subprocess.run(
                        [sys.executable, "-m", "vibench", "--help"], check=True, stdout=subprocess.DEVNULL
                    ),
                    args.reps,
                    work,
                )
                ref = _median_s(curl_unzip, args.reps, work)
                full = _median_s(fetch, args.reps, work)
                zmb = micro_zip.stat().st_size / 1e6
                rows += [
                    (f"curl + unzip ({zmb:.0f} MB micro zip)", ref, f"{zmb / ref:.0f} MB/s", "1.00x"),
                    (
                        "vibench data fetch (+ verify, place, check)",
                        full,
                        f"{zmb / full:.0f} MB/s",
                        f"{full / ref:.2f}x",
                    ),
                    ("  of which: python -m vibench --help (start-up)", startup, "", f"{startup / ref:.2f}x"),
                ]
        finally:
            server.terminate()
            server.wait()
    print(
        f"fetch throughput, {args.mb} MB file from python -m http.server on 127.0.0.1, "
        f"median of {args.reps}; fp32 matmul {probe_gflops(2.0):.0f} GFLOP/s (this run)"
    )
    print(f"{'client':48s} {'seconds':>8s} {'rate':>10s} {'vs reference':>13s}")
    for name, sec, rate, ratio in rows:
        print(f"{name:48s} {sec:8.2f} {rate:>10s} {ratio:>13s}")


if __name__ == "__main__":
    main()

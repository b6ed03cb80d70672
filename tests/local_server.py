"""A local HTTP server for the download and fetch tests (127.0.0.1 only)."""

from __future__ import annotations

import hashlib
import http.server
import threading
import time


class RangeServer:
    """An HTTP server on 127.0.0.1 serving ``files`` (path -> bytes) with Range support; it can be
            told to drop the connection after ``drop_after`` body bytes (once, in the first response longer
    than that), to ignore Range, or to
            send slowly (``delay_s`` per ``CHUNK`` bytes). ``ranges`` records each request's Range header,
        ``sent`` the body bytes served in all."""

    CHUNK = 64 * 1024

    def __init__(self, files: dict[str, bytes] | None = None) -> None:
        self.files: dict[str, bytes] = dict(files or {})
        self.drop_after: int | None = None  # body bytes sent before the connection drops
        self.ignore_range = False
        self.delay_s = 0.0
        self.ranges: list[str | None] = []
        self.sent = 0
        self.busy = 0  # answer this many requests with 429 Too Many Requests (Retry-After: 0)
        self.if_ranges: list[str | None] = []  # each request's If-Range (a file's ETag is its hash)
        self.trickle_s = 0.0  # > 0: the next response sends one byte per trickle_s (at most 40)
        self.status: tuple[int, str] | None = None  # answer every request with this code and reason
        self.raw_status: bytes | None = None  # send this line instead of an HTTP status line
        self.redirect_loop = False  # answer 302 to the same URL (with ``status``'s reason if set)
        self.endless = False  # no Content-Length: the body, then zeros until the client goes (64 MiB at most)
        owner = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args: object) -> None:
                pass

            def do_GET(self) -> None:  # noqa: N802 -- http.server's name
                body = owner.files.get(self.path)
                rng = self.headers.get("Range")
                owner.ranges.append(rng)
                if owner.raw_status is not None:
                    self.wfile.write(owner.raw_status)
                    return
                if owner.redirect_loop:
                    self.send_response(302, owner.status[1] if owner.status else None)
                    self.send_header("Location", self.path)
                    self.send_header("Content-Length", "0")
                    self.end_headers()
                    return
                if owner.status is not None:
                    self.send_response(*owner.status)
                    self.send_header("Content-Length", "0")
                    self.end_headers()
                    return
                if body is not None and owner.endless:
                    self.send_response(200)
                    self.end_headers()
                    self._send_endless(body)
                    return
                if body is None:
                    self.send_error(404)
                    return
                if owner.busy:
                    owner.busy -= 1
                    self.send_response(429)
                    self.send_header("Retry-After", "0")
                    self.send_header("Content-Length", "0")
                    self.end_headers()
                    return
                etag = '"' + hashlib.sha1(body).hexdigest()[:16] + '"'  # noqa: S324 -- a tag
                if_range = self.headers.get("If-Range")
                owner.if_ranges.append(if_range)
                if if_range is not None and if_range != etag:
                    rng = None  # the file changed since: RFC 9110, send it whole
                start, end = 0, len(body) - 1
                if rng and not owner.ignore_range:
                    first, _, last = rng.split("=")[1].partition("-")
                    start = int(first)
                    end = min(int(last), len(body) - 1) if last else len(body) - 1
                    if start >= len(body):
                        self.send_error(416)
                        return
                    self.send_response(206)
                    self.send_header("Content-Range", f"bytes {start}-{end}/{len(body)}")
                else:
                    self.send_response(200)
                self.send_header("ETag", etag)
                chunk = body[start : end + 1]
                owner.sent += len(chunk)
                self.send_header("Content-Length", str(len(chunk)))
                self.end_headers()
                if owner.trickle_s:
                    every, owner.trickle_s = owner.trickle_s, 0.0  # this response only
                    self._trickle(chunk[:40], every)
                    return
                if owner.drop_after is not None and len(chunk) > owner.drop_after:
                    chunk = chunk[: owner.drop_after]
                    owner.drop_after = None
                    self.wfile.write(chunk)
                    self.wfile.flush()
                    self.connection.shutdown(2)  # the server goes away midway
                    return
                for i in range(0, len(chunk), owner.CHUNK):
                    if owner.delay_s:
                        time.sleep(owner.delay_s)
                    try:
                        self.wfile.write(chunk[i : i + owner.CHUNK])
                    except (BrokenPipeError, ConnectionResetError):
                        return

            def _trickle(self, data: bytes, every_s: float) -> None:
                for i in range(len(data)):  # bounded: the client gives up long before
                    time.sleep(every_s)
                    try:
                        self.wfile.write(data[i : i + 1])
                        self.wfile.flush()
                    except OSError:
                        return

            def _send_endless(self, body: bytes) -> None:
                block = bytes(owner.CHUNK)
                try:
                    self.wfile.write(body)
                    for _ in range((64 << 20) // owner.CHUNK):
                        self.wfile.write(block)
                except OSError:
                    return

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()

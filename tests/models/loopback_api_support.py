"""A loopback HTTP server for the API editors' tests: it answers each POST with the next canned ``Reply``
and keeps every request it was sent (``Seen``), so that a test can check what the real SDK put on the wire."""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


@dataclasses.dataclass
class Reply:
    status: int = 200
    body: dict | None = None
    headers: dict = dataclasses.field(default_factory=dict)
    delay_s: float = 0.0  # sleep before answering (a timeout when above the client's limit)


@dataclasses.dataclass
class Seen:
    path: str
    headers: dict
    body: bytes


class FakeAPI:
    """Serves ``replies`` in order (the last one again after that); keeps every request seen."""

    def __init__(self, replies: list[Reply]):
        self.replies, self.seen, self.lock = list(replies), [], threading.Lock()
        api = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args):  # quiet
                pass

            def do_POST(self):
                if self.headers.get("Transfer-Encoding", "").lower() == "chunked":
                    body = b""
                    while (size := int(self.rfile.readline().strip(), 16)) > 0:
                        body += self.rfile.read(size)
                        self.rfile.readline()
                    self.rfile.readline()
                else:
                    body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
                with api.lock:
                    api.seen.append(Seen(self.path, {k.lower(): v for k, v in self.headers.items()}, body))
                    reply = api.replies[min(len(api.seen), len(api.replies)) - 1]
                if reply.delay_s:
                    time.sleep(reply.delay_s)
                data = json.dumps(reply.body or {}).encode()
                try:
                    self.send_response(reply.status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    for k, v in reply.headers.items():
                        self.send_header(k, v)
                    self.end_headers()
                    self.wfile.write(data)
                except OSError:  # the client gave up (a timeout test)
                    pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.server.block_on_close = False
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}"

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()

"""A real ``impactbench serve`` on a free 127.0.0.1 port, for the service tests."""

from __future__ import annotations

import http.client
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
FAKE_ENGINES = "sleeper=tests.service.fake_engines:Sleeper,aborter=tests.service.fake_engines:Aborter"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@dataclass
class Live:
    """A running server: its process and port."""

    process: subprocess.Popen[bytes]
    port: int

    def request(
        self, method: str, path: str, body: Any = None, *, timeout: float = 30, headers: Mapping[str, str] | None = None
    ) -> tuple[int, Any, dict[str, str]]:
        """(status, decoded JSON or raw bytes, headers) over a new connection."""
        connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        data = None if body is None else json.dumps(body).encode()
        try:
            connection.request(method, path, data, {"Content-Type": "application/json", **(headers or {})})
            reply = connection.getresponse()
            raw = reply.read()
            kind = reply.getheader("content-type", "")
            return reply.status, json.loads(raw) if "json" in kind else raw, dict(reply.getheaders())
        finally:
            connection.close()

    def children(self) -> list[int]:
        """Pids of the server's replay workers (its spawned children, not multiprocessing's resource tracker)."""
        path = Path(f"/proc/{self.process.pid}/task/{self.process.pid}/children")
        try:
            pids = [int(pid) for pid in path.read_text().split()]
        except OSError:
            return []
        workers = []
        for pid in pids:
            try:
                command = Path(f"/proc/{pid}/cmdline").read_bytes()
            except OSError:
                continue
            if b"spawn_main" in command and b"resource_tracker" not in command:
                workers.append(pid)
        return workers


@contextmanager
def live_server(env: Mapping[str, str]) -> Iterator[Live]:
    """Start ``python -m impactbench.cli serve`` with ``env`` added; stop it (SIGTERM, then SIGKILL) after."""
    port = free_port()
    command = [sys.executable, "-m", "impactbench.cli", "serve", "--host", "127.0.0.1", "--port", str(port)]
    environ = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    process = subprocess.Popen(command, cwd=ROOT, env=environ, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    live = Live(process, port)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                status, body, _ = live.request("GET", "/healthz", timeout=2)
                if status == 200 and body["workers"] >= int(env.get("IMPACTBENCH_WORKERS", "1")):
                    break
            except OSError:
                pass
            if process.poll() is not None:
                raise RuntimeError(f"the server exited: {process.stderr.read().decode() if process.stderr else ''}")
            if time.monotonic() > deadline:
                raise TimeoutError("the server did not become ready in 60 s")
            time.sleep(0.2)
        yield live
    finally:
        if process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        if process.stderr:
            process.stderr.close()

"""The real server on loopback: compare budgets, worker kill, crash isolation, 413, SIGTERM.

The misbehaving engines come from ``tests/service/fake_engines.py`` through
IMPACTBENCH_ENGINES, which the server's worker processes inherit.
"""

from __future__ import annotations

import signal
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from .fake_engines import LAST_WORDS
from .live import FAKE_ENGINES, Live, live_server

BUDGET_S = 2.0
BODY_LIMIT = 50_000
ENV = {
    "IMPACTBENCH_ENGINES": FAKE_ENGINES,
    "IMPACTBENCH_COMPARE_BUDGET_S": str(BUDGET_S),
    "IMPACTBENCH_WORKERS": "2",
    "IMPACTBENCH_MAX_BODY_BYTES": str(BODY_LIMIT),
}
SLEEPER = {"scenario": "rod-drop-40deg", "engines": ["sleeper"]}


@pytest.fixture(scope="module")
def live() -> Iterator[Live]:
    with live_server(ENV) as server:
        yield server


def _in_thread(live: Live, body: Any) -> tuple[threading.Thread, dict[str, Any]]:
    out: dict[str, Any] = {}

    def run() -> None:
        t0 = time.monotonic()
        try:
            out["status"], out["body"], _ = live.request("POST", "/compare", body)
        except OSError as error:
            out["error"] = error
        out["seconds"] = time.monotonic() - t0

    thread = threading.Thread(target=run)
    thread.start()
    return thread, out


def _healthz_seconds(live: Live) -> float:
    t0 = time.monotonic()
    status, body, _ = live.request("GET", "/healthz", timeout=5)
    assert status == 200 and body["status"] == "ok"
    return time.monotonic() - t0


def test_a_replay_past_the_budget_is_killed_with_504_and_healthz_answers_throughout(live: Live) -> None:
    workers_before = set(live.children())
    thread, out = _in_thread(live, SLEEPER)
    time.sleep(0.3)
    # While the worker sleeps, the event loop answers at once (0.5 s leaves room for a loaded machine).
    slowest = max(_healthz_seconds(live) for _ in range(10))
    thread.join(timeout=30)
    assert out["status"] == 504
    assert f"budget of {BUDGET_S:g} s" in out["body"]["detail"] and "killed" in out["body"]["detail"]
    assert BUDGET_S <= out["seconds"] < BUDGET_S + 3
    assert slowest < 0.5
    # The killed worker was replaced: the same number of workers, one pid new.
    deadline = time.monotonic() + 30
    while live.request("GET", "/healthz")[1]["workers"] < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    workers_after = set(live.children())
    assert len(workers_after) == len(workers_before) == 2
    assert workers_after != workers_before


def test_a_crashing_engine_gives_502_with_its_last_words_and_the_server_stays_up(live: Live) -> None:
    status, body, _ = live.request("POST", "/compare", {"scenario": "rod-drop-40deg", "engines": ["aborter"]})
    assert status == 502
    assert "SIGABRT" in body["detail"]
    assert LAST_WORDS in body["detail"]  # the engine's own stderr
    assert "Fatal Python error: Aborted" in body["detail"]  # faulthandler's stack of the worker
    assert _healthz_seconds(live) < 0.5
    # The pool is whole again: a real engine answers.
    status, body, _ = live.request("POST", "/compare", {"scenario": "rod-drop-40deg", "engines": ["pymunk"]})
    assert status == 200 and "bodies" in body["engines"]["pymunk"]


def test_a_declared_content_length_over_the_limit_is_refused_before_any_body_is_sent(live: Live) -> None:
    with socket.create_connection(("127.0.0.1", live.port), timeout=5) as sock:
        sock.sendall(
            b"POST /solve HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            + f"Content-Length: {10**9}\r\n\r\n".encode()
        )
        reply = b""
        while chunk := sock.recv(65536):  # the server closes the connection after the answer
            reply += chunk
    assert reply.decode().startswith("HTTP/1.1 413")
    assert "IMPACTBENCH_MAX_BODY_BYTES" in reply.decode()


def test_a_chunked_body_is_refused_as_soon_as_it_passes_the_limit(live: Live) -> None:
    """Chunks of 10 kB, each followed by a pause in which the answer may arrive: the 413 comes
    within a chunk or two of the limit, long before the 100 x limit this client would send."""
    chunk = b"x" * 10_000
    reply, sent = "", 0
    with socket.create_connection(("127.0.0.1", live.port), timeout=5) as sock:
        sock.sendall(
            b"POST /solve HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n"
        )
        sock.settimeout(0.2)
        while sent < 100 * BODY_LIMIT and not reply:
            try:
                sock.sendall(f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n")
            except (BrokenPipeError, ConnectionResetError):  # closed after answering: read the answer
                pass
            sent += len(chunk)
            try:
                reply = sock.recv(65536).decode()
            except TimeoutError:
                continue
            except ConnectionResetError:
                break
    assert reply.startswith("HTTP/1.1 413"), reply[:200]
    assert sent <= BODY_LIMIT + 2 * len(chunk)


def test_sigterm_stops_the_server_within_5_s_cancelling_a_running_replay() -> None:
    with live_server(ENV) as live:
        workers = live.children()
        assert len(workers) == 2
        thread, out = _in_thread(live, SLEEPER)
        time.sleep(0.5)  # the replay is running in a worker
        t0 = time.monotonic()
        live.process.send_signal(signal.SIGTERM)
        live.process.wait(timeout=10)
        stopped = time.monotonic() - t0
        thread.join(timeout=10)
    assert stopped < 5.0
    assert out.get("status") == 503 or "error" in out  # cancelled: 503, or the connection closed under it
    if out.get("status") == 503:
        assert "shutting down" in out["body"]["detail"]
    for pid in workers:  # no worker outlives the server
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text()


def test_two_compares_run_at_once_in_two_workers(live: Live) -> None:
    """Both replays sleep past the budget; run side by side, both end at about one budget, not two."""
    deadline = time.monotonic() + 30
    while live.request("GET", "/healthz")[1]["workers"] < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    t0 = time.monotonic()
    runs = [_in_thread(live, SLEEPER) for _ in range(2)]
    for thread, _ in runs:
        thread.join(timeout=30)
    elapsed = time.monotonic() - t0
    assert [out["status"] for _, out in runs] == [504, 504]
    assert elapsed < 2 * BUDGET_S


def test_a_client_that_leaves_cancels_its_replay(live: Live) -> None:
    """The worker is killed when the client disconnects, well before the budget would end it."""
    deadline = time.monotonic() + 30
    while live.request("GET", "/healthz")[1]["workers"] < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    before = set(live.children())
    body = b'{"scenario": "rod-drop-40deg", "engines": ["sleeper"]}'
    with socket.create_connection(("127.0.0.1", live.port), timeout=5) as sock:
        sock.sendall(
            b"POST /compare HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            + f"Content-Length: {len(body)}\r\n\r\n".encode()
            + body
        )
        time.sleep(0.3)
    t0 = time.monotonic()
    while set(live.children()) >= before and time.monotonic() - t0 < BUDGET_S:
        time.sleep(0.05)
    assert time.monotonic() - t0 < 0.7 * BUDGET_S  # replaced on the disconnect, not by the budget


def _post_in_thread(live: Live, path: str, body: Any) -> tuple[threading.Thread, dict[str, Any]]:
    out: dict[str, Any] = {}

    def run() -> None:
        t0 = time.monotonic()
        out["status"], out["body"], _ = live.request("POST", path, body)
        out["seconds"] = time.monotonic() - t0

    thread = threading.Thread(target=run)
    thread.start()
    return thread, out


def _wait_for_workers(live: Live, count: int = 2) -> None:
    deadline = time.monotonic() + 30
    while live.request("GET", "/healthz")[1]["workers"] < count and time.monotonic() < deadline:
        time.sleep(0.2)


@pytest.mark.parametrize("path", ["/probe", "/compare"])
def test_a_3d_replay_past_the_budget_is_killed_with_504(live: Live, path: str) -> None:
    """/probe and a 3-D /compare run in the same pool, under the same budget, as a planar compare."""
    from impactbench.service.schemas import SPHERE_SPIN

    _wait_for_workers(live)
    thread, out = _post_in_thread(live, path, {"scene": SPHERE_SPIN, "engines": ["sleeper"]})
    time.sleep(0.3)
    slowest = max(_healthz_seconds(live) for _ in range(5))
    thread.join(timeout=30)
    assert out["status"] == 504, out
    assert f"budget of {BUDGET_S:g} s" in out["body"]["detail"]
    assert BUDGET_S <= out["seconds"] < BUDGET_S + 3
    assert slowest < 0.5


def test_a_probe_whose_engine_crashes_gives_502_with_its_last_words(live: Live) -> None:
    from impactbench.service.schemas import SPHERE_SPIN

    _wait_for_workers(live)
    status, body, _ = live.request("POST", "/probe", {"scene": SPHERE_SPIN, "engines": ["aborter"]})
    assert status == 502 and "SIGABRT" in body["detail"] and LAST_WORDS in body["detail"]
    status, body, _ = live.request("POST", "/probe", {"scene": SPHERE_SPIN, "engines": ["aborter"]})
    assert status == 502  # the replaced worker crashes again the same way: the pool stays whole
    status, body, _ = live.request("POST", "/solve", {"scene": SPHERE_SPIN})
    assert status == 200 and body["truth"]["regime"] == "sticking"

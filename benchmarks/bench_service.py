"""Load benchmark of the HTTP service, from a client in a second process.

Run ``python benchmarks/bench_service.py [--quick] [--write]``. It starts
``impactbench serve`` on a free 127.0.0.1 port, drives it from this process
over keep-alive connections, and measures beside each figure the same work
done in-process (no HTTP), in the same run:

- ``/solve``: sequential requests/s and p50/p99 latency; in-process ``impactbench.solve``;
- ``/solve/batch`` column-wise JSON, NPZ and list form: rows/s end to end
  (client encoding, request, server, response, client decoding); in-process
  ``solve_batch`` on the same rows;
- ``/compare``: 8 requests in a row against the same 8 at once, and their ratio, for two
  compares: a light one (``rod-drop-40deg`` in pymunk, PyBullet and MuJoCo, default
  presets: a few milliseconds, so the dispatch to the workers weighs in it) and a
  representative one (``rod-drop-40deg`` in every registered engine under the
  ``accurate`` presets, what ``{"scenario": ..., "preset": "accurate"}`` asks: tens
  of milliseconds); beside each, the same compare in-process and the CPU time of
  the server's event-loop thread per compare (its dispatch cost: HTTP, parsing,
  pickling, pipes, wake-ups), read from ``/proc``.

Times are medians of repeats. ``--write`` stores the figures in
``benchmarks/service_results.json`` and renders the table in README.md
between the ``service-bench`` markers (``tests/service/test_bench_readme.py``
checks that the two agree).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import re
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import orjson

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "service_results.json"
README = ROOT / "README.md"
START, END = "<!-- service-bench:start -->", "<!-- service-bench:end -->"

ROD = {"mass": 2.0, "k": 0.3, "x": 0.1, "y": 0.5, "u": 1.0, "v": -2.0, "omega": 0.0}
SOLVE = {"body1": ROD, "body2": {"fixed": True}, "e": 0.5, "mu": 0.3}
COMPARE = {"scenario": "rod-drop-40deg", "engines": ["pymunk", "pybullet", "mujoco"]}
"""The light compare: a few milliseconds of replays, so dispatch weighs in it."""
COMPARE_REPRESENTATIVE = {"scenario": "rod-drop-40deg", "preset": "accurate"}
"""The representative compare: every registered engine (the request's default) under its accurate preset."""


class Client:
    """A minimal HTTP/1.1 keep-alive client on one socket (its own cost is a few us per request)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port))
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.buffer = bytearray()  # grows in place: no quadratic copying of large answers

    def request(
        self, method: str, path: str, body: bytes = b"", content_type: str = "application/json"
    ) -> tuple[int, bytes]:
        head = (
            f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: {content_type}\r\n"
            f"Content-Length: {len(body)}\r\n\r\n"
        ).encode()
        self.sock.sendall(head + body)
        while b"\r\n\r\n" not in self.buffer:
            self._fill()
        end = self.buffer.index(b"\r\n\r\n")
        lines = bytes(self.buffer[:end]).split(b"\r\n")
        del self.buffer[: end + 4]
        status = int(lines[0].split()[1])
        length = next(int(line.split(b":")[1]) for line in lines[1:] if line.lower().startswith(b"content-length"))
        while len(self.buffer) < length:
            self._fill()
        payload = bytes(self.buffer[:length])
        del self.buffer[:length]
        return status, payload

    def _fill(self) -> None:
        chunk = self.sock.recv(1 << 20)
        if not chunk:
            raise ConnectionError("server closed the connection")
        self.buffer += chunk

    def close(self) -> None:
        self.sock.close()


async def trivial_app(scope: dict[str, Any], receive: Any, send: Any) -> None:
    """The cheapest ASGI app: reads the request, answers 15 bytes (the baseline for /solve)."""
    if scope["type"] != "http":
        return
    while (await receive()).get("more_body"):
        pass
    headers = [(b"content-type", b"application/json"), (b"content-length", b"15")]
    await send({"type": "http.response.start", "status": 200, "headers": headers})
    await send({"type": "http.response.body", "body": b'{"status":"ok"}'})


TRIVIAL = (
    "import sys, uvicorn; sys.path.insert(0, 'benchmarks'); import bench_service; "
    "uvicorn.run(bench_service.trivial_app, host='127.0.0.1', port={port}, log_level='warning', access_log=False)"
)


def start_server(env: dict[str, str], *, trivial: bool = False) -> tuple[subprocess.Popen[bytes], int]:
    """``impactbench serve`` (or the trivial app under uvicorn) on a free loopback port, once it answers."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = int(sock.getsockname()[1])
    command = [sys.executable, "-m", "impactbench.cli", "serve", "--host", "127.0.0.1", "--port", str(port)]
    if trivial:
        command = [sys.executable, "-c", TRIVIAL.replace("{port}", str(port))]
    server = subprocess.Popen(command, env={**os.environ, **env}, cwd=ROOT)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            client = Client(port)
            status, _ = client.request("GET", "/healthz")
            client.close()
            if status == 200:
                return server, port
        except OSError:
            time.sleep(0.2)
    server.kill()
    raise RuntimeError("the server did not start")


def sequential_rate(port: int, path: str, body: bytes, n: int, repeat: int) -> tuple[float, np.ndarray]:
    """Median requests/s of ``n`` sequential POSTs on one keep-alive connection, and that run's latencies (s)."""
    client = Client(port)
    for _ in range(500):
        assert client.request("POST", path, body)[0] == 200
    rates, latencies = [], []
    for _ in range(repeat):
        times = np.empty(n)
        start = time.perf_counter()
        for i in range(n):
            t0 = time.perf_counter()
            client.request("POST", path, body)
            times[i] = time.perf_counter() - t0
        rates.append(n / (time.perf_counter() - start))
        latencies.append(times)
    client.close()
    return statistics.median(rates), latencies[int(np.argsort(rates)[len(rates) // 2])]


def bench_solve(port: int, n: int, repeat: int) -> dict[str, float]:
    import impactbench as ib

    rate, best = sequential_rate(port, "/solve", orjson.dumps(SOLVE), n, repeat)
    trivial, trivial_port = start_server({}, trivial=True)
    try:
        baseline, _ = sequential_rate(trivial_port, "/", b"{}", n, repeat)
    finally:
        trivial.terminate()
        trivial.wait(timeout=10)
    b1, b2 = ib.Body(**ROD), ib.Body.fixed()
    in_process = _median(lambda: [ib.solve(b1, b2, e=0.5, mu=0.3) for _ in range(2000)], repeat) / 2000
    return {
        "requests_per_s": rate,
        "trivial_app_requests_per_s": baseline,
        "p50_ms": float(np.percentile(best, 50) * 1e3),
        "p99_ms": float(np.percentile(best, 99) * 1e3),
        "in_process_solve_us": in_process * 1e6,
    }


def batch_columns(rows: int) -> dict[str, Any]:
    """Random approaching impacts on the ground: arrays for the velocities, e and mu."""
    rng = np.random.default_rng(1)
    zeros = np.zeros(rows)
    return {
        "m1": 2.0, "k1": 0.3, "x1": 0.1, "y1": 0.5,
        "u1": rng.uniform(-2, 2, rows), "v1": rng.uniform(-3, -0.5, rows), "w1": rng.uniform(-5, 5, rows),
        "m2": None, "k2": 1.0, "u2": zeros, "v2": zeros, "w2": zeros,
        "e": rng.uniform(0, 1, rows), "mu": rng.uniform(0, 1, rows),
    }  # fmt: skip


def bench_batch(port: int, rows: int, repeat: int) -> dict[str, float]:
    import impactbench as ib

    columns = batch_columns(rows)
    client = Client(port)

    parts: dict[str, list[float]] = {"encode": [], "round_trip": [], "decode": []}

    def json_form() -> None:
        t0 = time.perf_counter()
        body = orjson.dumps({"columns": columns, "law": "poisson"}, option=orjson.OPT_SERIALIZE_NUMPY)
        t1 = time.perf_counter()
        status, payload = client.request("POST", "/solve/batch", body)
        t2 = time.perf_counter()
        assert status == 200, payload[:300]
        assert orjson.loads(payload)["count"] == rows
        for name, seconds in zip(parts, (t1 - t0, t2 - t1, time.perf_counter() - t2)):
            parts[name].append(seconds)

    def npz_form() -> None:
        out = io.BytesIO()
        np.savez(out, **{k: np.inf if v is None else v for k, v in columns.items()})
        status, payload = client.request("POST", "/solve/batch", out.getvalue(), "application/x-npz")
        assert status == 200, payload[:300]
        with np.load(io.BytesIO(payload)) as answer:
            assert answer["I_N"].shape == (rows,)

    impacts = [
        {"body1": {**ROD, "u": float(columns["u1"][i]), "v": float(columns["v1"][i]), "omega": float(columns["w1"][i])},
         "body2": {"fixed": True}, "e": float(columns["e"][i]), "mu": float(columns["mu"][i])}
        for i in range(min(rows, 10_000))
    ]  # fmt: skip

    def list_form() -> None:
        status, payload = client.request("POST", "/solve/batch", orjson.dumps({"impacts": impacts}))
        assert status == 200, payload[:300]

    arrays = {k: np.inf if v is None else v for k, v in columns.items()}
    ib.solve_batch(**arrays)
    json_form(), npz_form(), list_form()  # warm up
    figures = {
        "rows": rows,
        "json_rows_per_s": rows / _median(json_form, repeat),
        "json_client_encode_s": statistics.median(parts["encode"]),
        "json_round_trip_s": statistics.median(parts["round_trip"]),
        "json_client_decode_s": statistics.median(parts["decode"]),
        "npz_rows_per_s": rows / _median(npz_form, repeat),
        "list_rows": len(impacts),
        "list_rows_per_s": len(impacts) / _median(list_form, max(1, repeat // 2)),
        "in_process_rows_per_s": rows / _median(lambda: ib.solve_batch(**arrays), repeat),
    }
    client.close()
    return figures


def bench_compare(port: int, server_pid: int, request: dict[str, Any], n: int, repeat: int) -> dict[str, Any]:
    """8 compares in a row and at once (each on its own connection), the same compare in-process,
    and the CPU seconds of the server's event-loop thread per compare."""
    from impactbench.compare import compare
    from impactbench.registry import scenario

    body = orjson.dumps(request)

    def one() -> None:
        client = Client(port)
        status, payload = client.request("POST", "/compare", body)
        client.close()
        assert status == 200, payload[:300]

    def in_a_row() -> None:
        for _ in range(n):
            one()

    def at_once() -> None:
        threads = [threading.Thread(target=one) for _ in range(n)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()

    at_once()  # warm every worker
    cpu_before = _cpu_seconds(server_pid)
    row = _median(in_a_row, repeat)
    server_cpu = (_cpu_seconds(server_pid) - cpu_before) / (n * repeat)
    together = _median(at_once, repeat)
    scene, engines = scenario(request["scenario"]), request.get("engines")
    preset = request.get("preset", "default")
    compare(scene, engines=engines, preset=preset)
    in_process = _median(lambda: compare(scene, engines=engines, preset=preset), repeat)
    return {
        "request": request,
        "n": n,
        "in_a_row_s": row,
        "at_once_s": together,
        "ratio": together / row,
        "in_process_compare_s": in_process,
        "server_cpu_per_compare_s": server_cpu,
    }


def _cpu_seconds(pid: int) -> float:
    """CPU time of the main thread of process ``pid`` (the server's event loop), s, from Linux's
    ``/proc/PID/schedstat`` (nanoseconds, unlike the clock ticks of ``/proc/PID/stat``)."""
    return int(Path(f"/proc/{pid}/schedstat").read_text().split()[0]) * 1e-9


def _median(fn: Any, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def render_table(results: dict[str, Any]) -> str:
    """The README table of ``results`` (the JSON this script writes)."""
    s, b, c = results["solve"], results["batch"], results["compare"]
    rows = [
        ("`/solve`, sequential keep-alive", f"{s['requests_per_s']:,.0f} requests/s",
         f"p50 {s['p50_ms']:.2f} ms, p99 {s['p99_ms']:.2f} ms",
         f"`solve()` {s['in_process_solve_us']:.1f} us/call; a trivial ASGI app under uvicorn "
         f"{s['trivial_app_requests_per_s']:,.0f} requests/s"),
        (f"`/solve/batch` column-wise JSON, {b['rows']:,} rows", f"{b['json_rows_per_s']:,.0f} rows/s",
         f"end to end: client encodes {b['json_client_encode_s'] * 1e3:.0f} ms, request and answer "
         f"{b['json_round_trip_s'] * 1e3:.0f} ms, client decodes {b['json_client_decode_s'] * 1e3:.0f} ms",
         f"`solve_batch` {b['in_process_rows_per_s']:,.0f} rows/s"),
        (f"`/solve/batch` NPZ, {b['rows']:,} rows", f"{b['npz_rows_per_s']:,.0f} rows/s", "end to end", ""),
        (f"`/solve/batch` list form, {b['list_rows']:,} impacts", f"{b['list_rows_per_s']:,.0f} rows/s", "end to end", ""),
        (f"`/compare` x {c['n']}, at once vs in a row", f"{c['at_once_s']:.2f} s vs {c['in_a_row_s']:.2f} s",
         f"ratio {c['ratio']:.2f}", f"{results['workers']} worker processes"),
    ]  # fmt: skip
    if "compare_representative" in results:
        rows[-1] = _compare_row("light compare (3 engines, default presets)", c, results["workers"])
        rows.append(_compare_row("representative compare (every engine, accurate presets)",
                                 results["compare_representative"], results["workers"]))  # fmt: skip
    lines = ["| what | figure | detail | beside it |", "|---|---|---|---|"]
    lines += [f"| {' | '.join(row)} |" for row in rows]
    lines.append(
        f"\nMeasured {results['date']} on {results['machine']} by `python benchmarks/bench_service.py --write`, "
        f"1-minute load average {results['load_before']:g} before and {results['load_after']:g} after (other "
        "processes on the machine slow both columns alike: compare each figure with the one beside it)."
    )
    return "\n".join(lines)


def _compare_row(what: str, c: dict[str, Any], workers: int) -> tuple[str, str, str, str]:
    return (
        f"`/compare` x {c['n']}, {what}: at once vs in a row",
        f"{c['at_once_s'] * 1e3:.0f} ms vs {c['in_a_row_s'] * 1e3:.0f} ms",
        f"ratio {c['ratio']:.2f}; {workers} worker processes",
        f"in-process compare {c['in_process_compare_s'] * 1e3:.1f} ms; "
        f"server CPU {c['server_cpu_per_compare_s'] * 1e3:.2f} ms per compare",
    )


def write_readme(results: dict[str, Any]) -> None:
    text = README.read_text()
    block = f"{START}\n{render_table(results)}\n{END}"
    pattern = re.compile(re.escape(START) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"README.md has no {START} ... {END} block")
    README.write_text(pattern.sub(lambda _: block, text))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--write", action="store_true", help="store the JSON and render the README table")
    parser.add_argument("--compare-only", action="store_true", help="only the two /compare figures (no --write)")
    args = parser.parse_args()
    if args.write and args.compare_only:
        parser.error("--write needs every figure: drop --compare-only")
    repeat = 3 if args.quick else 5
    workers = os.cpu_count() or 1
    server, port = start_server({"IMPACTBENCH_WORKERS": str(workers)})
    results: dict[str, Any] = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "workers": workers,
        "load_before": round(os.getloadavg()[0], 2),
    }
    try:
        if not args.compare_only:
            results["solve"] = bench_solve(port, 2000 if args.quick else 5000, repeat)
            results["batch"] = bench_batch(port, 100_000, repeat)
        results["compare"] = bench_compare(port, server.pid, COMPARE, 8, 3 * repeat)  # milliseconds: many repeats
        results["compare_representative"] = bench_compare(port, server.pid, COMPARE_REPRESENTATIVE, 8, repeat)
    finally:
        server.terminate()
        server.wait(timeout=10)
    results["load_after"] = round(os.getloadavg()[0], 2)
    print(json.dumps(results, indent=2))
    if args.compare_only:
        return
    print(render_table(results))
    if args.write:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(results, indent=2) + "\n")
        write_readme(results)


if __name__ == "__main__":
    main()

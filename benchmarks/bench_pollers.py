"""Whether web-monitor and PHD2 clients slow the guide loop of ``guide --simulate``.

The real guider (simulated mount and camera, its web monitor and PHD2-compatible server
on ephemeral ports of 127.0.0.1) runs in a child process, a frame every ``--cadence`` s
(0.2 s: the smallest the command allows). Each ``Guider.step`` is timed there. Rounds
alternate without and with ``--pollers`` clients (A B A B ...), each with a fresh guider,
so that the machine's load falls on both alike. The clients run in one other process,
one thread each, without pause (``--pause``: seconds between a client's rounds):
``GET /api/frames?since=0``, ``/api/status``, ``/api/frame.png``, and PHD2 JSON-RPC
``get_app_state`` and ``get_lock_position`` on a connection kept open; each also reads
``/api/events`` (server-sent events) all along.

Printed: per round, the frames saved by the camera and measured per second (fewer measured
than saved: the guider skipped stale ones), the step's median and 95th percentile (ms), the
lag from the end of each exposure to the end of its step, and the clients' answered
requests and events per second (and 503s); then the medians of the rounds of each kind and
their ratio.

Run by hand from the repository's root::

    PYTHONPATH=$PWD/src python benchmarks/bench_pollers.py [--seconds 30] [--rounds 2]
        [--pollers 4] [--pause 0] [--cadence 0.2] [--warmup 5] [--control] [--switch MS]

``--control`` adds rounds with one core kept busy and no clients (A B C ...): what the
machine's load alone does. ``--switch`` sets the guider process's thread switch interval.
"""

from __future__ import annotations

import argparse
import http.client
import json
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

__all__ = ["main"]

_ROUTES = ("/api/frames?since=0", "/api/status", "/api/frame.png")
_RPC = ("get_app_state", "get_lock_position")
_KINDS = ("none", "clients", "spin")
"""What runs beside the guider in a round: nothing, the clients, one core kept busy."""


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


# --- the guider's side (the child process) ---------------------------------------------


def _serve(out: Path, cadence: float, phd2_port: int, monitor_port: int, switch: float) -> None:
    """Guide the simulated night with each step timed; the times written to
    ``out/steps.json`` once stopped (SIGTERM). ``switch``: the interpreter's thread
    switch interval (s; 0: Python's own)."""
    from donutguide.commands.guide import guide
    from donutguide.guide.loop import Guider

    steps: list[tuple[float, ...]] = []  # wall at end, step s, lag s, step CPU s, process CPU s
    original = Guider.step

    def timed(self, frame, start, exposure, **options):
        begun, cpu = time.perf_counter(), time.thread_time()
        try:
            return original(self, frame, start, exposure, **options)
        finally:
            ended, took = time.time(), time.perf_counter() - begun
            used = time.thread_time() - cpu
            steps.append((ended, took, ended - start - exposure, used, time.process_time()))

    Guider.step = timed
    if switch > 0:
        sys.setswitchinterval(switch)
    try:
        guide(
            simulate=True,
            cadence=cadence,
            out=out,
            phd2_port=phd2_port,
            monitor_port=monitor_port,
            host="127.0.0.1",
        )
    finally:
        (out / "steps.json").write_text(json.dumps(steps))


# --- the clients (the pollers' process) --------------------------------------------------


class _Counts:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.answered = 0
        self.refused = 0
        self.events = 0

    def add(self, answered: int = 0, refused: int = 0, events: int = 0) -> None:
        with self.lock:
            self.answered += answered
            self.refused += refused
            self.events += events


def _get(port: int, route: str) -> int:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        connection.request("GET", route)
        response = connection.getresponse()
        response.read()
        return response.status
    finally:
        connection.close()


def _rpc(stream, method: str, number: int) -> None:
    """One JSON-RPC call on the PHD2 connection; its events read past until the answer."""
    stream.write(json.dumps({"method": method, "id": number}).encode() + b"\r\n")
    stream.flush()
    while True:
        line = stream.readline()
        if not line:
            raise ConnectionError("the PHD2 server closed the connection")
        if json.loads(line).get("id") == number:
            return


def _events(port: int, counts: _Counts, stop: threading.Event) -> None:
    """Read the monitor's event stream until ``stop``, counting its events."""
    with socket.create_connection(("127.0.0.1", port), timeout=2) as sock:
        sock.sendall(b"GET /api/events?since=0 HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        while not stop.is_set():
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            if not data:
                return
            counts.add(events=data.count(b"\nevent: ") + data.startswith(b"event: "))


def _poll(monitor: int, phd2: int, counts: _Counts, stop: threading.Event, pause: float) -> None:
    """One client: the monitor's routes, then two PHD2 calls, again after ``pause`` s."""
    streaming = threading.Thread(target=_events, args=(monitor, counts, stop), daemon=True)
    streaming.start()
    with socket.create_connection(("127.0.0.1", phd2), timeout=10) as sock:
        stream = sock.makefile("rwb")
        number = 0
        while not stop.is_set():
            for route in _ROUTES:
                status = _get(monitor, route)
                counts.add(answered=status in (200, 404), refused=status == 503)
            for method in _RPC:
                number += 1
                _rpc(stream, method, number)
                counts.add(answered=1)
            stop.wait(pause)


def _pollers(monitor: int, phd2: int, clients: int, pause: float, seconds: float) -> None:
    """Run ``clients`` pollers for ``seconds``; print their counts as JSON."""
    counts, stop = _Counts(), threading.Event()
    threads = [
        threading.Thread(target=_poll, args=(monitor, phd2, counts, stop, pause), daemon=True)
        for _ in range(clients)
    ]
    begun = time.time()
    for thread in threads:
        thread.start()
    stop.wait(seconds)
    stop.set()
    lasted = time.time() - begun
    print(json.dumps({"answered": counts.answered / lasted, "refused": counts.refused,
                      "events": counts.events / lasted}))  # fmt: skip


def _spin(seconds: float) -> None:
    """Keep one core busy for ``seconds``: the load of the clients' process without them."""
    ending, count = time.time() + seconds, 0
    while time.time() < ending:
        count += sum(range(1000))
    print(json.dumps({}))


# --- the rounds ---------------------------------------------------------------------------


def _wait_for_frames(port: int, frames: int, limit: float = 90.0) -> None:
    """Wait until the monitor answers and has seen ``frames`` frames."""
    deadline = time.time() + limit
    while time.time() < deadline:
        try:
            connection = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
            connection.request("GET", "/api/status")
            if json.loads(connection.getresponse().read()).get("frames", 0) >= frames:
                return
        except (OSError, ValueError):
            pass
        time.sleep(0.5)
    msg = f"the guider's monitor on port {port} showed no {frames} frames in {limit:g} s"
    raise RuntimeError(msg)


def _child(*arguments: str, log: Path | None = None) -> subprocess.Popen:
    output = open(log, "w") if log is not None else subprocess.PIPE
    return subprocess.Popen(
        [sys.executable, __file__, *arguments], stdout=output, stderr=subprocess.STDOUT
    )


def _round(options: argparse.Namespace, kind: str, folder: Path) -> dict:
    """One guider run with ``kind`` (`_KINDS`) through its measured window."""
    monitor, phd2 = _free_port(), _free_port()
    arguments = ["--serve", str(folder), str(options.cadence), str(phd2), str(monitor)]
    arguments.append(str(options.switch / 1e3))
    guider = _child(*arguments, log=folder.with_suffix(".log"))
    try:
        _wait_for_frames(monitor, 3)
        time.sleep(options.warmup)
        begun = time.time()
        answered = {}
        if kind == "none":
            time.sleep(options.seconds)
        else:
            clients = ("--poll", str(monitor), str(phd2), str(options.pollers), str(options.pause))
            loader = _child(*(clients if kind == "clients" else ("--spin",)), str(options.seconds))
            try:
                answered = json.loads(loader.communicate(timeout=options.seconds + 60)[0])
            finally:
                loader.kill()  # nothing if it has ended; else it is stopped with the round
        ended = time.time()
    finally:
        guider.send_signal(signal.SIGTERM)
        guider.wait(timeout=60)
    return _measured(folder, begun, ended) | answered


def _measured(folder: Path, begun: float, ended: float) -> dict:
    """The guider's numbers inside the window [begun, ended]."""
    steps = np.array(json.loads((folder / "steps.json").read_text())).reshape(-1, 5)
    inside = steps[(steps[:, 0] >= begun) & (steps[:, 0] <= ended)]
    saved = [path.stat().st_mtime for path in (folder / "frames").glob("*.fits")]
    written = sum(begun <= t <= ended for t in saved)
    return {
        "fps": len(inside) / (ended - begun),
        "written": written / (ended - begun),
        "step_median": 1e3 * float(np.median(inside[:, 1])),
        "step_p95": 1e3 * float(np.percentile(inside[:, 1], 95)),
        "lag_median": float(np.median(inside[:, 2])),
        "step_cpu": 1e3 * float(np.median(inside[:, 3])),
        "guider_cpu": 100 * (inside[-1, 4] - inside[0, 4]) / (inside[-1, 0] - inside[0, 0]),
    }


def _table(rounds: list[tuple[str, dict]]) -> None:
    head = f"{'load':>7} {'saved/s':>7} {'frames/s':>8} {'step med':>9} {'step p95':>9}"
    print(f"{head} {'step CPU':>9} {'guider CPU':>10} {'lag med':>8} {'answered/s':>10}", end="")
    print(f" {'events/s':>8} {'503s':>5}")
    for kind, row in rounds:
        print(
            f"{kind:>7} {row['written']:7.2f} {row['fps']:8.2f} {row['step_median']:7.1f}ms "
            f"{row['step_p95']:7.1f}ms {row['step_cpu']:7.1f}ms {row['guider_cpu']:9.0f}% "
            f"{row['lag_median']:7.2f}s {row.get('answered', 0):10.1f} "
            f"{row.get('events', 0):8.1f} {row.get('refused', 0):5d}"
        )
    kinds = [kind for kind in _KINDS if any(kind == done for done, _ in rounds)]
    print(f"\nmedian of rounds {''.join(f'{kind:>10}' for kind in kinds)}  ratio to none")
    for key, name in (("fps", "frames/s"), ("step_median", "step med ms"),
                      ("step_p95", "step p95 ms"), ("step_cpu", "step CPU ms"),
                      ("lag_median", "lag med s")):  # fmt: skip
        medians = [statistics.median(row[key] for done, row in rounds if done == k) for k in kinds]
        ratios = " ".join(f"{value / medians[0]:5.2f}" for value in medians[1:])
        print(f"{name:<16} {''.join(f'{value:10.3f}' for value in medians)}  {ratios}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="measured per round")
    parser.add_argument("--rounds", type=int, default=2, help="pairs of rounds (A B)")
    parser.add_argument("--pollers", type=int, default=4, help="clients in the busy rounds")
    parser.add_argument("--cadence", type=float, default=0.2, help="s from frame to frame")
    parser.add_argument(
        "--pause", type=float, default=0.0, help="s each client waits between its rounds"
    )
    parser.add_argument("--warmup", type=float, default=5.0, help="s before measuring")
    parser.add_argument(
        "--control", action="store_true", help="also rounds with one core kept busy ('spin')"
    )
    parser.add_argument(
        "--switch", type=float, default=0.0, help="the guider's thread switch interval, ms"
    )
    options = parser.parse_args(argv)
    cycle = _KINDS if options.control else _KINDS[:2]
    rounds = []
    with tempfile.TemporaryDirectory(prefix="bench-pollers-") as temporary:
        for k in range(len(cycle) * options.rounds):
            kind = cycle[k % len(cycle)]
            rounds.append((kind, _round(options, kind, Path(temporary) / f"run{k}")))
            print(f"round {k + 1}: {kind}, {rounds[-1][1]['fps']:.2f} frames/s", file=sys.stderr)
    print(
        f"cadence {options.cadence:g} s, {options.seconds:g} s a round, in the order run; "
        f"clients: {options.pollers}, pausing {options.pause:g} s; switch interval "
        f"{f'{options.switch:g} ms' if options.switch > 0 else 'Python default (5 ms)'}"
    )
    _table(rounds)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--serve"]:
        folder, cadence, phd2, monitor, switch = sys.argv[2:7]
        _serve(Path(folder), float(cadence), int(phd2), int(monitor), float(switch))
    elif sys.argv[1:2] == ["--spin"]:
        _spin(float(sys.argv[2]))
    elif sys.argv[1:2] == ["--poll"]:
        monitor, phd2, clients, pause, seconds = sys.argv[2:7]
        _pollers(int(monitor), int(phd2), int(clients), float(pause), float(seconds))
    else:
        main()

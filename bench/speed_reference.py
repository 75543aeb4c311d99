#!/usr/bin/env python3
"""How fast this machine is right now, in the two kinds of work the live graph is made of.

This machine's speed drifts (the same live run has cost a node 29 % of a core one hour and 47 % the next,
with nothing else running), so a CPU figure means little without the speed it was taken at. Two fixed
workloads, measured in CPU time (what the live targets count), best of three:

  * ``python``: a pure-Python loop of float arithmetic, tuples, lists and calls, the kind of code a node
    runs per sample (no numpy, no I/O), ms of CPU;
  * ``wake-up``: a UDP ping-pong on 127.0.0.1 between this process and a child process, each blocking in
    ``recv`` between messages, as DDS's receive threads do: µs of CPU (both processes) per message, the
    syscalls, the loopback network stack and the two wake-ups a delivered message costs.

Both grow when the machine is slow; a figure from ``bench_live.py`` is comparable with another one taken
at a similar reference. ``bench_live.py`` prints this at its start and end. Run alone:
``python bench/speed_reference.py``. NETWORK RULE: 127.0.0.1 only.
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time

_ECHO = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
sys.stdout.write(str(s.getsockname()[1]) + "\\n"); sys.stdout.flush()
while True:
    data, peer = s.recvfrom(2048)
    if data == b"end":
        break
    s.sendto(data, peer)
"""


def _python_work() -> float:
    """One pass of the interpreter workload; returns a value so that nothing is optimised away."""
    acc = 0.0
    rows: list[tuple[float, float]] = []
    for i in range(300_000):
        x = i * 0.001
        y = math.sqrt(x * x + 1.0) - x
        rows.append((x, y))
        if len(rows) == 64:
            acc += sum(b for _, b in rows)
            rows.clear()
    return acc


def python_ms(repeats: int = 5) -> float:
    """CPU ms of :func:`_python_work`, best of ``repeats``."""
    best = math.inf
    for _ in range(repeats):
        t = time.process_time()
        _python_work()
        best = min(best, time.process_time() - t)
    return best * 1e3


def _child_cpu_s(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return math.nan


def wakeup_us(round_trips: int = 4000, repeats: int = 3) -> float:
    """CPU µs per delivered message (both processes) of a loopback UDP ping-pong, best of ``repeats``."""
    child = subprocess.Popen([sys.executable, "-c", _ECHO], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        port = int(child.stdout.readline())
        best = math.inf
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            sock.settimeout(5.0)
            payload = b"x" * 300  # about an Imu message
            for _ in range(repeats):
                c0, p0 = _child_cpu_s(child.pid), time.process_time()
                for _ in range(round_trips):
                    sock.sendto(payload, ("127.0.0.1", port))
                    sock.recv(2048)
                cpu = time.process_time() - p0 + _child_cpu_s(child.pid) - c0
                best = min(best, cpu / (2 * round_trips))
            sock.sendto(b"end", ("127.0.0.1", port))
        child.wait(timeout=5)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    return best * 1e6


def reference() -> str:
    """One line: both workloads and the load average."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    return (f"machine speed reference: python {python_ms():.1f} ms CPU, wake-up {wakeup_us():.1f} us CPU per "
            f"loopback message (lower is faster; load average {load:.1f})")


if __name__ == "__main__":
    print(reference())

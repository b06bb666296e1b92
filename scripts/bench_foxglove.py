#!/usr/bin/env python3
"""What the Foxglove live view costs the graph: `cinecopter fly` (lockstep, real-time factor unbounded) without
`--foxglove`, with it and no client, and with one client subscribed to every channel (the `websockets` client of
test/foxglove_client.py, reading everything), in this process at normal priority and again on SCHED_IDLE (a ground
station runs its client on its own computer: there its decoding takes no CPU from the flight, here it takes what the
flight leaves). A flight's live view is served by its recorder (nodes/recorder_node.py), so the recorder's CPU is
printed apart. Runs are interleaved (one of each per round), so the machine's load drifts over all modes alike; the
ratio of medians is the cost. Not a test: the numbers depend on the machine and its load (printed with them).
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Subscriber(threading.Thread):
    """Connects as soon as the bridge listens, subscribes to every channel advertised, reads until stopped."""

    def __init__(self, port: int, idle: bool = False):
        super().__init__(daemon=True)
        self.port, self.stop, self.messages, self.channels, self.error = port, threading.Event(), 0, 0, None
        self.idle = idle

    def run(self) -> None:
        from foxglove_client import FoxgloveClient
        if self.idle:
            # Linux schedules threads: pid 0 is this thread alone, the flight's processes keep their policy
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        client = None
        while not self.stop.is_set() and client is None:
            try:
                client = FoxgloveClient(f"ws://127.0.0.1:{self.port}", open_timeout=2)
            except OSError:
                time.sleep(0.2)
        if client is None:
            return
        subscribed: set = set()
        try:
            while not self.stop.is_set():
                client.pump(0.2)
                new = [c for c in client.channels if c not in subscribed]
                if new:
                    client.subscribe(new)
                    subscribed |= set(new)
                self.channels = len(subscribed)
                self.messages += sum(len(v) for v in client.messages.values())
                client.messages.clear()
        except Exception as exc:  # noqa: BLE001 - the bridge goes away with the flight
            self.error = exc
        finally:
            try:
                client.close()
            except Exception:  # noqa: BLE001
                pass


def fly(plan: str, mode: str, real_time_factor: float = 0.0) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "cinecopter_ros.cli.main", "fly", str(ROOT / "config/plans" / plan),
               "--bag", f"{tmp}/b.mcap", "--json", "--real-time-factor", str(real_time_factor)]
        sub = None
        if mode != "none":
            port = free_port()
            cmd += ["--foxglove", str(port)]
            if mode in ("client", "client_idle"):
                sub = Subscriber(port, idle=mode == "client_idle")
                sub.start()
        cpu0 = time.process_time()
        out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        # this process only waits for the flight meanwhile: its CPU is the client's (its threads and the websockets
        # library's), what the client itself took from the two cores
        client_cpu = time.process_time() - cpu0
        if sub is not None:
            sub.stop.set()
            sub.join(5)
        if out.returncode != 0:
            return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}"}
        d = json.loads(out.stdout)
        d["client_messages"] = sub.messages if sub else 0
        d["client_channels"] = sub.channels if sub else 0
        d["client_cpu_s"] = client_cpu if sub else 0.0
        return d


def late(d: dict) -> int:
    """Periods a live reference topic delivered late (the simulator's count, paced runs only)."""
    return int(d.get("summary", {}).get("late_periods") or 0)


def recorder_cpu(d: dict) -> float:
    """CPU seconds of the recorder, which serves the live view of a flight (`fly --foxglove`)."""
    return d["node_cpu_s"].get("recorder") or 0.0


def graph_cpu(d: dict) -> float:
    """CPU seconds of the flight's other nodes (start-up included)."""
    return sum(v for k, v in d["node_cpu_s"].items() if v is not None and k != "recorder")


def forwarding_cost(frames: int = 30000) -> float:
    """CPU of this process per frame forwarded (the callback's share, the sender thread and the SDK's threads) to one
    client in another process, at about a lockstep flight's pace (12 frames per 2 ms)."""
    from rosbags.typesys import Stores, get_typestore

    sys.path.insert(0, str(ROOT))
    from cinecopter_ros.viz.foxglove_server import FoxgloveLive

    store = get_typestore(Stores.ROS2_JAZZY)
    payload = bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data="x" * 150), "std_msgs/msg/String"))
    live = FoxgloveLive(port=free_port(), queue_size=2000)
    live.advertise("/chatter", "std_msgs/msg/String")
    client = subprocess.Popen([sys.executable, "-c", f"""
import sys, time; sys.path.insert(0, {str(ROOT / 'test')!r})
from foxglove_client import FoxgloveClient
c = FoxgloveClient('ws://127.0.0.1:{live.port}')
c.wait_for(lambda: c.channel('/chatter'), 10)
c.subscribe([c.channel('/chatter')['id']])
end = time.monotonic() + 20
while time.monotonic() < end and sum(len(v) for v in c.messages.values()) < {frames}:
    c.pump(0.2)
print(sum(len(v) for v in c.messages.values()))
c.close()
"""], stdout=subprocess.PIPE, text=True)
    try:
        while not live.wanted():
            time.sleep(0.05)
        forward = live.forwarder("/chatter")

        def paced(send: bool) -> float:
            c0 = time.process_time()
            for i in range(frames):
                if send:
                    forward(payload, i)
                if i % 12 == 11:
                    time.sleep(0.002)
            return time.process_time() - c0
        with_frames = paced(True)
        time.sleep(0.1)
        without = paced(False)  # the pacing loop's own CPU
        received = client.communicate(timeout=30)[0].strip()
    finally:
        live.close()
    print(f"forwarding: {(with_frames - without) / frames * 1e6:.1f} us of CPU per frame, {frames} frames, "
          f"{received} received by the client")
    return (with_frames - without) / frames


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plan", default="example1.yaml")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--real-time-factor", type=float, default=0.0,
                    help="0: lockstep, as fast as the graph goes (the cost is the real-time factor lost); 1: paced "
                         "at real time, as a drone flies (the cost is CPU and the periods a node delivered late)")
    ap.add_argument("--forwarding", action="store_true",
                    help="only the forwarding path's CPU per frame, without a graph")
    args = ap.parse_args()
    if args.forwarding:
        forwarding_cost()
        return 0
    modes = ("none", "idle", "client", "client_idle")
    print(f"plan {args.plan}, real-time factor {args.real_time_factor or 'unbounded (lockstep)'}; load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    runs: dict = {m: [] for m in modes}
    for r in range(args.rounds):
        for m in modes:
            d = fly(args.plan, m, args.real_time_factor)
            if "error" in d:
                print(f"round {r + 1} {m}: failed: {d['error']}")
                continue
            runs[m].append(d)
            print(f"round {r + 1} {m:<11} x real {d['real_time_factor']:.2f}  late periods {late(d)}  "
                  f"graph CPU {graph_cpu(d):.1f} s  "
                  f"recorder CPU {recorder_cpu(d):.1f} s  client: {d['client_channels']} channels, "
                  f"{d['client_messages']} messages, {d['client_cpu_s']:.2f} CPU s  (load {os.getloadavg()[0]:.1f})", flush=True)
    base = statistics.median(d["real_time_factor"] for d in runs["none"]) if runs["none"] else float("nan")
    print(f"\n{'mode':<30} {'median x real':>13} {'vs no view':>13} {'late periods':>12} {'graph CPU s':>11} "
          f"{'recorder CPU s':>14}  all")
    labels = {"none": "no live view", "idle": "live view, no client", "client": "live + 1 client (all topics)",
              "client_idle": "same, client on SCHED_IDLE"}
    for m in modes:
        if not runs[m]:
            continue
        f = [d["real_time_factor"] for d in runs[m]]
        med = statistics.median(f)
        print(f"{labels[m]:<30} {med:13.2f} {med / base:13.3f} {statistics.median(late(d) for d in runs[m]):12.0f} "
              f"{statistics.median(graph_cpu(d) for d in runs[m]):11.1f} "
              f"{statistics.median(recorder_cpu(d) for d in runs[m]):14.1f}  [{', '.join(f'{x:.2f}' for x in f)}]")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

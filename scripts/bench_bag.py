#!/usr/bin/env python3
"""Benchmark of the bag recorder and player over real DDS (not a test; prints tables).

1. No loss: publishers send std_msgs/Float64 on 10 topics at 1 kHz and 10 kHz in total for --seconds
   (default 30); the recorder node records them. Prints published vs recorded per run and the recorder's
   CPU use (psutil, user+system over the publishing window, in % of one core).
2. Replay fidelity: plays the 1 kHz bag at rate 1.0 to a subscriber and compares each received
   inter-message gap with the bag's log_time gap (per topic): median, p95, p99, max error in ms.

Usage: PYTHONPATH=. .venv/bin/python scripts/bench_bag.py [--seconds 30] [--rates 1000,10000]
       [--executor events|single] [--depth N (recorder)] [--pub-depth N (publisher, contract: 10)]

The machine is shared: the load average printed first matters. The recorder needs about a third of a
core at 10 kHz; when other processes leave it less than that, it falls behind and its subscription
histories overflow.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
PY = sys.executable

PUBLISHER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64
    topics, rate, seconds, depth = json.loads(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    pubs = [node.create_publisher(Float64, t, QoSProfile(depth=depth)) for t in topics]
    end = time.time() + 60
    while time.time() < end and not all(p.get_subscription_count() > 0 for p in pubs):
        time.sleep(0.05)
    time.sleep(1.5)  # the publisher sees the match first; let the recorder's side match too
    print("MATCHED", flush=True)
    msg = Float64()
    counts = [0] * len(pubs)
    period = len(pubs) / rate          # one message per topic per tick
    t0 = time.perf_counter()
    k = 0
    while True:
        due = t0 + k * period
        if due >= t0 + seconds:
            break
        d = due - time.perf_counter()
        if d > 0:
            time.sleep(d)
        for j, p in enumerate(pubs):
            msg.data = float(counts[j])
            p.publish(msg)
            counts[j] += 1
        k += 1
    elapsed = time.perf_counter() - t0
    print("DONE " + json.dumps({"counts": dict(zip(topics, counts)), "elapsed": elapsed}), flush=True)
    time.sleep(1.0)
""")

SUBSCRIBER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import Float64
    topics, expect, timeout = json.loads(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("bench_subscriber")
    got = {t: [] for t in topics}
    subs = [node.create_subscription(Float64, t, lambda m, t=t: got[t].append((time.monotonic(), int(m.data))),
                                     QoSProfile(depth=1000)) for t in topics]
    ex = EventsExecutor()
    ex.add_node(node)
    print("READY", flush=True)
    end = time.monotonic() + timeout
    while time.monotonic() < end and sum(len(v) for v in got.values()) < expect:
        ex.spin_once(timeout_sec=0.1)
    print("RESULT " + json.dumps(got), flush=True)
""")


def _env() -> dict:
    e = dict(os.environ)
    e.update(ROS_DOMAIN_ID=str(random.randint(100, 200)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
             PYTHONPATH=str(ROOT), RCUTILS_LOGGING_BUFFERED_STREAM="0")
    e.pop("ROS_LOCALHOST_ONLY", None)
    return e


def _readline(proc, prefix: str, timeout: float) -> str:
    end = time.time() + timeout
    while time.time() < end:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            raise RuntimeError(f"process ended before {prefix!r}: {proc.stderr.read()[-2000:]}")
        if line.startswith(prefix):
            return line[len(prefix):].strip()
    raise RuntimeError(f"timeout waiting for {prefix!r}")


def _cpu(proc: psutil.Process) -> float:
    t = proc.cpu_times()
    return t.user + t.system


def record_run(rate: float, seconds: float, ntopics: int, out: Path, env: dict, executor: str,
               depth: int, pub_depth: int) -> dict:
    topics = [f"/bench/t{i}" for i in range(ntopics)]
    rec = subprocess.Popen([PY, "-m", "cinecopter_ros.nodes.recorder_node", "--ros-args",
                            "-p", f"output:={out}", "-p", "regex:=/bench/.*", "-p", f"executor:={executor}",
                            "-p", f"depth:={depth}"],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    pub = subprocess.Popen([PY, "-c", PUBLISHER, json.dumps(topics), str(rate), str(seconds), str(pub_depth)], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    prec = psutil.Process(rec.pid)
    ppub = psutil.Process(pub.pid)
    _readline(pub, "MATCHED", 60)
    c0, p0, w0 = _cpu(prec), _cpu(ppub), time.monotonic()
    done = json.loads(_readline(pub, "DONE ", seconds + 60))
    time.sleep(0.5)  # let the last samples arrive
    c1, p1, w1 = _cpu(prec), _cpu(ppub), time.monotonic()
    rec.send_signal(signal.SIGINT)
    _out, err = rec.communicate(timeout=60)
    pub.wait(timeout=30)
    if rec.returncode != 0:
        raise RuntimeError(f"recorder failed: {err[-2000:]}")
    from cinecopter_ros.bag.info import read_info
    info = read_info(out)
    recorded = {t.name: t.count for t in info.topics if t.name.startswith("/bench/")}
    published = done["counts"]
    return {
        "rate_goal": rate, "seconds": seconds, "published": sum(published.values()),
        "achieved_rate": sum(published.values()) / done["elapsed"],
        "recorded": sum(recorded.values()),
        "lost": sum(published.values()) - sum(recorded.get(t, 0) for t in published),
        "per_topic_equal": all(recorded.get(t, 0) == n for t, n in published.items()),
        "recorder_cpu_pct": 100.0 * (c1 - c0) / (w1 - w0),
        "publisher_cpu_pct": 100.0 * (p1 - p0) / (w1 - w0),
        "bag_mb": out.stat().st_size / 1e6,
    }


def replay_fidelity(bag: Path, env: dict, max_seconds: float) -> dict:
    """Gap error between received messages and the bag's log_time gaps, rate 1.0."""
    import numpy as np
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64
    log = {}
    with open(bag, "rb") as f:
        reader = make_reader(f)
        start = reader.get_summary().statistics.message_start_time
        for _s, ch, m in reader.iter_messages(log_time_order=True):
            if not ch.topic.startswith("/bench/"):
                continue
            if m.log_time - start > max_seconds * 1e9:
                break
            log.setdefault(ch.topic, {})[int(deserialize_message(m.data, Float64).data)] = m.log_time
    topics = sorted(log)
    expect = sum(len(v) for v in log.values())
    sub = subprocess.Popen([PY, "-c", SUBSCRIBER, json.dumps(topics), str(expect), str(max_seconds + 60)],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    _readline(sub, "READY", 60)
    player = subprocess.Popen([PY, "-m", "cinecopter_ros.nodes.player_node", "--ros-args", "-p", f"bag:={bag}",
                               "-p", "wait_for_subscribers:=20.0", "-p", "delay:=1.0", "-p", f"topics:=[{','.join(topics)}]"],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    got = json.loads(_readline(sub, "RESULT ", max_seconds + 120))
    player.send_signal(signal.SIGINT)
    _o, perr = player.communicate(timeout=60)
    sub.wait(timeout=30)
    errors = []
    received = 0
    for t in topics:
        seq = got.get(t, [])
        received += len(seq)
        for (wa, ia), (wb, ib) in zip(seq, seq[1:]):
            if ia in log[t] and ib in log[t]:
                errors.append(abs((wb - wa) - (log[t][ib] - log[t][ia]) / 1e9))
    e = np.array(errors) * 1e3
    return {"messages_in_window": expect, "received": received, "gaps": len(e),
            "median_ms": float(np.median(e)), "p95_ms": float(np.percentile(e, 95)),
            "p99_ms": float(np.percentile(e, 99)), "max_ms": float(e.max()),
            "within_5ms_pct": float(100.0 * np.mean(e <= 5.0)),
            "player_log": [ln for ln in perr.splitlines() if "published" in ln][-1:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=30.0, help="publishing time per rate (default 30)")
    ap.add_argument("--rates", default="1000,10000", help="total message rates, comma-separated")
    ap.add_argument("--topics", type=int, default=10)
    ap.add_argument("--executor", choices=["events", "single"], default="events")
    ap.add_argument("--depth", type=int, default=1000, help="recorder subscription depth")
    ap.add_argument("--pub-depth", type=int, default=10,
                    help="publisher history depth (the contract's is 10)")
    ap.add_argument("--replay-seconds", type=float, default=10.0, help="bag seconds replayed for the gap check")
    args = ap.parse_args()
    env = _env()
    tmp = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; executor {args.executor}, "
          f"recorder depth {args.depth}, publisher depth {args.pub_depth}; "
          f"{args.topics} topics, std_msgs/Float64; {args.seconds:g} s per rate", flush=True)
    runs = []
    for rate in [float(r) for r in args.rates.split(",")]:
        out = tmp / f"bench_{int(rate)}.mcap"
        runs.append((out, record_run(rate, args.seconds, args.topics, out, env, args.executor, args.depth,
                                    args.pub_depth)))
        r = runs[-1][1]
        print(f"  {int(rate)} Hz done: published {r['published']}, recorded {r['recorded']}", flush=True)
    print()
    print("| total rate goal | achieved | published | recorded | lost | recorder CPU | publisher CPU | bag MB |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for _out, r in runs:
        print(f"| {r['rate_goal']:.0f} Hz | {r['achieved_rate']:.0f} Hz | {r['published']} | {r['recorded']} | "
              f"{r['lost']} | {r['recorder_cpu_pct']:.0f} % | {r['publisher_cpu_pct']:.0f} % | {r['bag_mb']:.2f} |")
    print()
    print("replay at rate 1.0, error of each received inter-message gap (per topic) against the bag's:")
    print("| bag | messages replayed | received | gaps | median | p95 | p99 | max | within 5 ms | player max lateness |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for bag, _r in runs:
        fid = replay_fidelity(bag, env, args.replay_seconds)
        late = fid["player_log"][0].split("max lateness ")[-1] if fid["player_log"] else "?"
        print(f"| {bag.name} (first {args.replay_seconds:g} s) | {fid['messages_in_window']} | {fid['received']} | "
              f"{fid['gaps']} | {fid['median_ms']:.3f} ms | {fid['p95_ms']:.3f} ms | {fid['p99_ms']:.3f} ms | "
              f"{fid['max_ms']:.3f} ms | {fid['within_5ms_pct']:.2f} % | {late} |", flush=True)
    print(f"\nbags kept in {tmp}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

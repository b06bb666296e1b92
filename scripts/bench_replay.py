#!/usr/bin/env python3
"""Replay fidelity: how closely the player reproduces the bag's inter-message gaps (goal: within 5 ms at rate 1.0).

Plays a bag (default bags/example1.mcap) with the player node as its own process on a private ROS domain and
subscribes to every topic (raw, no deserialization). For each received message the DDS source timestamp (when the
player's writer sent it) and the reception timestamp are kept; messages are matched to the bag's by their bytes, in
order. Per topic, the gap error of message i is (t_i − t_{i−1}) − (log_i − log_{i−1}) / rate, for t = source time
(the player's schedule) and t = reception time (what a subscriber sees, DDS delivery included). The schedule error
of message i is (t_i − t_0) − (log_i − log_0) / rate over all topics (drift). Prints a table; --json writes the numbers.

    PYTHONPATH=. .venv/bin/python scripts/bench_replay.py [--bag B] [--rate 1.0] [--json OUT]
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def recorded_messages(bag: Path) -> dict:
    from mcap.reader import make_reader
    out: dict = {}
    with open(bag, "rb") as f:
        for _s, channel, message in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return out


def align(recorded: list, received: list) -> list:
    """(log_time, source_ns, received_ns) for received messages matched in order to the recorded ones by bytes."""
    out, j = [], 0
    for data, src, rcv in received:
        k = j
        while k < len(recorded) and recorded[k][1] != data:
            k += 1
        if k == len(recorded):
            continue  # not from the bag (e.g. the player's own /rosout lines)
        out.append((recorded[k][0], src, rcv))
        j = k + 1
    return out


def stats_ms(values_ns: np.ndarray) -> dict:
    v = np.abs(np.asarray(values_ns, dtype=float)) / 1e6
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "p99": float(np.percentile(v, 99)), "max": float(v.max()), "within_5ms": float(np.mean(v <= 5.0))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bag", type=Path, default=ROOT / "bags" / "example1.mcap")
    ap.add_argument("--rate", type=float, default=1.0)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(201, 230))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from cinecopter_ros.bag.info import read_info
    from cinecopter_ros.bag.ros_types import message_class

    info = read_info(args.bag)
    topics = {t.name: t for t in info.topics if t.count}
    recorded = recorded_messages(args.bag)
    rclpy.init()
    node = rclpy.create_node("bench_replay", start_parameter_services=False)
    received: dict = {name: [] for name in topics}
    for name, t in topics.items():
        latched = any(p.get("durability") == "transient_local" for p in t.offered_qos_profiles)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        node.create_subscription(
            message_class(t.type), name,
            lambda m, i, n=name: received[n].append((bytes(m), i["source_timestamp"], i["received_timestamp"])),
            qos, raw=True)
    log = tempfile.NamedTemporaryFile(prefix="bench_replay_player.", suffix=".log", delete=False)
    cmd = [sys.executable, "-m", "cinecopter_ros.nodes.player_node", "--ros-args", "-p", f"bag:={args.bag}",
           "-p", f"rate:={args.rate}", "-p", "wait_for_subscribers:=15.0",
           "-p", "topics:=[" + ",".join(f"'{n}'" for n in topics) + "]"]
    player = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, env=dict(os.environ))
    started = time.monotonic()
    print(f"playing {args.bag.name} ({info.duration_s:.1f} s, {info.message_count} messages) at rate {args.rate} "
          f"on ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}", file=sys.stderr)
    try:
        while player.poll() is None and time.monotonic() - started < 30 + info.duration_s / args.rate + 30:
            rclpy.spin_once(node, timeout_sec=0.05)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        if player.poll() is None:
            player.terminate()
            player.wait(10)
        node.destroy_node()
        rclpy.shutdown()
    player_log = Path(log.name).read_text(errors="replace")
    load = os.getloadavg()  # the machine is shared: fidelity depends on how busy it was

    rows, all_sched, all_gap_src, all_gap_rcv = [], [], [], []
    merged = []
    for name in topics:
        matched = align(recorded[name], received[name])
        merged += matched
        a = np.array(matched, dtype=np.int64).reshape(-1, 3)
        gap_src = np.diff(a[:, 1]) - np.diff(a[:, 0]) / args.rate if len(a) > 1 else np.zeros(0)
        gap_rcv = np.diff(a[:, 2]) - np.diff(a[:, 0]) / args.rate if len(a) > 1 else np.zeros(0)
        all_gap_src.append(gap_src)
        all_gap_rcv.append(gap_rcv)
        rows.append({"topic": name, "bag": topics[name].count, "received": len(matched),
                     "gap_source": stats_ms(gap_src), "gap_received": stats_ms(gap_rcv)})
    m = np.array(sorted(merged), dtype=np.int64).reshape(-1, 3)
    if len(m):
        sched = (m[:, 1] - m[0, 1]) - (m[:, 0] - m[0, 0]) / args.rate
        all_sched = sched - np.median(sched)  # a constant offset is not an error of the gaps
    total = {"gap_source": stats_ms(np.concatenate(all_gap_src)), "gap_received": stats_ms(np.concatenate(all_gap_rcv)),
             "schedule_source": stats_ms(all_sched)}

    print(f"\n{'topic':28s} {'bag':>6s} {'recv':>6s} | gap error vs bag, source time (ms): median  p95   p99   max  "
          f"<=5ms | received time: median  p95   p99   max")
    for r in rows:
        s, q = r["gap_source"], r["gap_received"]
        if s.get("n"):
            print(f"{r['topic']:28s} {r['bag']:6d} {r['received']:6d} | {s['median']:41.3f} {s['p95']:5.2f} "
                  f"{s['p99']:5.2f} {s['max']:5.1f} {100 * s['within_5ms']:5.1f}% | {q['median']:21.3f} "
                  f"{q['p95']:5.2f} {q['p99']:5.2f} {q['max']:5.1f}")
        else:
            print(f"{r['topic']:28s} {r['bag']:6d} {r['received']:6d} | (fewer than 2 messages)")
    for key, label in (("gap_source", "all gaps, source time"), ("gap_received", "all gaps, received time"),
                       ("schedule_source", "schedule error (drift), source time")):
        s = total[key]
        print(f"{label:40s} n={s['n']:6d} median {s['median']:.3f} ms, p95 {s['p95']:.2f}, p99 {s['p99']:.2f}, "
              f"max {s['max']:.1f} ms, within 5 ms: {100 * s['within_5ms']:.2f} %")
    lost = sum(r["bag"] - r["received"] for r in rows)
    print(f"messages: bag {sum(r['bag'] for r in rows)}, received {sum(r['received'] for r in rows)} (lost {lost}); "
          f"player exit {player.returncode}; {player_log.strip().splitlines()[-1] if player_log.strip() else ''}")
    print(f"load average during the run (1/5/15 min): {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    if args.json:
        args.json.write_text(json.dumps({"bag": str(args.bag), "rate": args.rate, "topics": rows, "total": total,
                                         "lost": lost, "player_exit": player.returncode,
                                         "load_average": load}, indent=2))
    return 0 if player.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())

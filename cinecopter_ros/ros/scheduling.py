"""The CPU scheduling policy of a node process (no rclpy: the launchers import it too)."""
from __future__ import annotations

import os

#: The CPU scheduling policy a node process puts itself on, named by its launcher (`cinecopter fly` in lockstep).
SCHEDULING_ENV = "CINECOPTER_SCHEDULING"
SCHEDULING_POLICIES = {"normal": os.SCHED_OTHER, "batch": os.SCHED_BATCH, "idle": os.SCHED_IDLE}


def apply_scheduling(policy: str | None = None) -> str:
    """Put this process on the scheduling policy ``policy`` (default: $CINECOPTER_SCHEDULING); without a name it keeps
    the policy it was started with (``chrt`` stays in effect) and returns "inherited".

    Call it before rclpy starts, so that Fast DDS's receive and event threads inherit it.

    Why "batch" (SCHED_BATCH) for a graph in lockstep: under SCHED_OTHER a node woken by a message preempts the
    publisher in the middle of its publication (wake-up preemption), and every 10 ms step fans ~20 messages out over
    two cores, so the nodes mostly preempt each other. SCHED_BATCH keeps the fair share and only drops that
    preemption: a woken node runs when the running one blocks, which is soon (after its callback); the gain on the
    lockstep graph is in docs/benchmarks.md. Latency-bound graphs (real time) keep "normal".

    "idle" (SCHED_IDLE) is for a process that only watches, the Foxglove bridge: it runs on the CPU time the
    flight leaves, so a viewer never slows the graph; starved, it falls behind and its frames are dropped, counted.
    """
    name = (policy if policy is not None else os.environ.get(SCHEDULING_ENV, "")).strip()
    if not name:
        return "inherited"
    if name not in SCHEDULING_POLICIES:
        raise ValueError(f"{SCHEDULING_ENV}={name!r}: expected one of {', '.join(SCHEDULING_POLICIES)}")
    # every thread there is (the BLAS pool numpy's import started too); the ones created later inherit it
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(tid), SCHEDULING_POLICIES[name], os.sched_param(0))
        except ProcessLookupError:  # a thread that ended meanwhile
            pass
    return name


def scheduling_error() -> str | None:
    """``apply_scheduling()`` from the environment; the error message if the name is wrong, else None."""
    try:
        apply_scheduling()
    except ValueError as exc:
        return str(exc)
    return None

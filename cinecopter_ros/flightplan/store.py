"""Durable store of accepted flight plans: what the flight-plan server serves after a restart or a kill -9.

Every change is one atomic write (temporary file, fsync, rename, fsync of the directory), so a crash at any instant
leaves either the old or the new state on disk, never a torn one. The index is written last: a plan file that the
index does not name yet was never acknowledged to a client, and is ignored.
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

INDEX = "index.json"
_ID_RE = re.compile(r"^plan-\d{4,}$")


class StoreError(RuntimeError):
    """The store directory cannot be read or written (named in the message)."""


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old or the new content, never a mix."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


@dataclass
class StoredPlan:
    plan_id: str
    name: str
    text: str


@dataclass
class PlanStore:
    """Plans by id, in submission order, and the active plan id ('' when none)."""

    directory: Path
    plans: dict[str, StoredPlan] = field(default_factory=dict)
    active_plan_id: str = ""
    next_number: int = 1

    @classmethod
    def open(cls, directory: str | os.PathLike) -> "PlanStore":
        directory = Path(directory)
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"plan store {directory}: cannot create: {exc}") from exc
        store = cls(directory)
        index_path = directory / INDEX
        if not index_path.exists():
            return store
        try:
            index = json.loads(index_path.read_text(encoding="utf-8"))
            for entry in index["plans"]:
                plan_id, name = entry["plan_id"], entry["name"]
                text = (directory / f"{plan_id}.plan").read_text(encoding="utf-8")
                store.plans[plan_id] = StoredPlan(plan_id, name, text)
            store.active_plan_id = index.get("active_plan_id", "")
            store.next_number = int(index.get("next_number", len(store.plans) + 1))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise StoreError(f"plan store {index_path}: unreadable: {exc}") from exc
        if store.active_plan_id and store.active_plan_id not in store.plans:
            store.active_plan_id = ""
        return store

    def _write_index(self) -> None:
        index = {
            "plans": [{"plan_id": p.plan_id, "name": p.name} for p in self.plans.values()],
            "active_plan_id": self.active_plan_id,
            "next_number": self.next_number,
        }
        atomic_write(self.directory / INDEX, json.dumps(index, indent=1).encode())

    def add(self, name: str, text: str, activate: bool = False) -> str:
        """Store an accepted plan, optionally make it active; return its new id."""
        plan_id = f"plan-{self.next_number:04d}"
        atomic_write(self.directory / f"{plan_id}.plan", text.encode("utf-8"))
        self.plans[plan_id] = StoredPlan(plan_id, name, text)
        self.next_number += 1
        previous = self.active_plan_id
        if activate:
            self.active_plan_id = plan_id
        try:
            self._write_index()
        except OSError:
            del self.plans[plan_id]
            self.next_number -= 1
            self.active_plan_id = previous
            raise
        return plan_id

    def activate(self, plan_id: str) -> None:
        if plan_id not in self.plans:
            raise KeyError(plan_id)
        previous, self.active_plan_id = self.active_plan_id, plan_id
        try:
            self._write_index()
        except OSError:
            self.active_plan_id = previous
            raise

    def get(self, plan_id: str) -> StoredPlan | None:
        return self.plans.get(plan_id)

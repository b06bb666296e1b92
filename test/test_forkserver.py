"""The fork server (nodes/forkserver.py) that starts a graph's node processes from one interpreter: each child is what
`python -m MODULE --ros-args ...` would be (own session, log, working directory, argv), a module that cannot be
imported is left to an interpreter of its own, and how each child ended is written at the end of its log.

These run small stand-in modules instead of nodes: what the fork server promises is about processes, and the graph
tests (every `fly`, `graph up`) start their nodes through it."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import wait_until

from cinecopter_ros.cli.graph import NodeSpec, _alive, node_pid, start_forked, start_nodes, stop_nodes
from cinecopter_ros.nodes.forkserver import MODULE, own_command

#: A stand-in node: reports what its process looks like, then exits with the code its parameters name, or waits.
PROBE = '''
import json, os, sys, time


def main():
    args = sys.argv[1:]
    code = int(args[args.index("-p") + 1].split(":=")[1]) if "-p" in args else 0
    print(json.dumps({"argv": sys.argv[1:], "argv0": sys.argv[0], "cwd": os.getcwd(), "pid": os.getpid(),
                      "sid": os.getsid(0), "pgid": os.getpgid(0), "name": __name__,
                      "stdin": os.read(0, 10).decode(), "run_dir": os.environ.get("CINECOPTER_RUN_DIR")}), flush=True)
    print("to stderr", file=sys.stderr, flush=True)
    if code < 0:
        time.sleep(60)
    return code


if __name__ == "__main__":
    sys.exit(main())
'''


@pytest.fixture
def probes(tmp_path, monkeypatch):
    """A package of stand-in node modules on the children's path; the run directory."""
    pkg = tmp_path / "lib" / "probes"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "probe.py").write_text(PROBE)
    (pkg / "broken.py").write_text("raise ImportError('this module cannot be imported')\n")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path / "lib"), os.environ.get("PYTHONPATH", "")]))
    run = tmp_path / "run"
    run.mkdir()
    return run


def _report(run: Path, name: str) -> dict:
    text = wait_until(lambda: (run / f"{name}.log").read_text() if (run / f"{name}.log").exists()
                      and "[forkserver]" in (run / f"{name}.log").read_text() else None, timeout=30)
    assert text, f"{name} never ended"
    return json.loads(text.splitlines()[0])


def test_each_forked_node_is_the_process_its_own_interpreter_would_be(probes):
    specs = [(NodeSpec("alpha", "probes.probe", "alpha.yaml"), ["-p", "code:=0"]),
             (NodeSpec("beta", "probes.probe", "beta.yaml"), ["-p", "code:=3"])]
    pids = start_forked(probes, specs, dict(os.environ))
    assert set(pids) == {"alpha", "beta"} and len(set(pids.values())) == 2, pids
    for name, pid in pids.items():
        assert (probes / f"{name}.pid").read_text() == f"{pid}\n"
    for (spec, ros_args), code in zip(specs, (0, 3)):
        r = _report(probes, spec.name)
        assert r["pid"] == pids[spec.name]
        assert r["sid"] == r["pid"] == r["pgid"], "a node leads its own session (Ctrl-C in a terminal skips it)"
        assert r["argv"][:4] == ["--ros-args", "-r", f"__node:={spec.name}", "--params-file"]
        assert r["argv"][4].endswith(f"/{spec.params}") and r["argv"][5:] == ros_args
        assert r["argv0"].endswith("probe.py") and r["name"] == "__main__"
        assert r["cwd"] == str(probes) and r["run_dir"] == str(probes) and r["stdin"] == ""
        log = (probes / f"{spec.name}.log").read_text()
        assert "to stderr" in log
        assert log.rstrip().endswith(f"[forkserver] {spec.name} (pid {pids[spec.name]}) exited with code {code}")


def test_a_module_that_cannot_be_imported_is_started_alone_and_logs_its_traceback(probes):
    specs = [(NodeSpec("good", "probes.probe", "good.yaml"), []),
             (NodeSpec("bad", "probes.broken", "bad.yaml"), [])]
    pids = start_forked(probes, specs, dict(os.environ))
    assert set(pids) == {"good"}, pids  # the caller starts "bad" on its own
    # start_nodes does that: the broken node gets an interpreter of its own, whose log names the error
    pids = start_nodes(probes, specs, dict(os.environ))
    assert wait_until(lambda: node_pid(probes, specs[1][0]) is None, timeout=30)
    assert "this module cannot be imported" in wait_until(
        lambda: (probes / "bad.log").read_text() if "ImportError" in (probes / "bad.log").read_text() else None)


def test_a_killed_child_is_reported_and_the_server_leaves_with_its_last_child(probes):
    specs = [(NodeSpec(n, "probes.probe", f"{n}.yaml"), ["-p", "code:=-1"]) for n in ("one", "two")]
    pids = start_forked(probes, specs, dict(os.environ))
    assert wait_until(lambda: all((probes / f"{n}.log").exists() and (probes / f"{n}.log").read_text()
                                  for n in pids), timeout=30)
    server = {_parent(pid) for pid in pids.values()}
    assert len(server) == 1 and MODULE.encode() in _cmdline(next(iter(server))), server
    server = server.pop()
    os.killpg(pids["one"], signal.SIGKILL)
    assert wait_until(lambda: "killed by signal 9" in (probes / "one.log").read_text(), timeout=30)
    assert _alive(server), "the server waits for its other child"
    stopped = stop_nodes(probes, [spec for spec, _ in specs], timeout=10)
    assert stopped == {"one": False, "two": True}
    assert wait_until(lambda: not _alive(server), timeout=30), "the server ends with its last child"
    assert "exited with code" in (probes / "two.log").read_text() or "killed by signal" in (
        probes / "two.log").read_text()


def test_a_forked_node_restarts_in_an_interpreter_of_its_own(probes):
    """What scripts/chaos_flights.py does to kill and restart one node of `fly`'s forked graph."""
    specs = [(NodeSpec(n, "probes.probe", f"{n}.yaml"), ["-p", "code:=-1"]) for n in ("one", "two")]
    pids = start_forked(probes, specs, dict(os.environ))
    assert wait_until(lambda: all((probes / f"{n}.log").exists() and (probes / f"{n}.log").read_text()
                                  for n in pids), timeout=30)
    cmdline = [c.decode() for c in _cmdline(pids["two"]).split(b"\0")[:-1]]
    assert cmdline[1:3] == ["-m", MODULE]
    own = own_command(cmdline, "two")
    assert own[1:3] == ["-m", "probes.probe"] and own[3:7] == ["--ros-args", "-r", "__node:=two", "--params-file"]
    assert own[-2:] == ["-p", "code:=-1"] and "one" not in " ".join(own)
    assert own_command(own, "two") == own  # a node's own command line is left as it is
    stop_nodes(probes, [spec for spec, _ in specs], timeout=10)
    alone = subprocess.run(own[:-1] + ["code:=5"], cwd=probes, capture_output=True, text=True, timeout=60)
    assert alone.returncode == 5 and json.loads(alone.stdout.splitlines()[0])["argv"][2] == "__node:=two"


def test_fork_server_can_be_turned_off(probes):
    specs = [(NodeSpec(n, "probes.probe", f"{n}.yaml"), []) for n in ("one", "two")]
    env = dict(os.environ, CINECOPTER_FORK="0")
    pids = start_nodes(probes, specs, env)
    for name, pid in pids.items():
        r = _wait_line(probes / f"{name}.log")
        assert r["pid"] == pid
    assert not (probes / "forkserver.log").exists()


def test_bad_arguments_exit_2_with_the_reason():
    r = subprocess.run([sys.executable, "-m", MODULE, "--node", "x"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "needs NAME MODULE PARAMS_FILE" in r.stderr


def _wait_line(log: Path) -> dict:
    text = wait_until(lambda: log.read_text() if log.exists() and log.read_text().strip() else None, timeout=30)
    return json.loads(text.splitlines()[0])


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def _parent(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])

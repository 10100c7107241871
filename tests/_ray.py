"""Private Ray instances for tests: each in a loopback-only network namespace (``../shared/notes/ray-here.md``), with
its own token file and temp dir, its processes killed when the test ends (test_tune, tests/compat/test_rllib)."""

from __future__ import annotations

import os
import secrets
import shlex
import signal
import subprocess
import tempfile
from pathlib import Path

import pytest
from _extras import need_netns


@pytest.fixture
def ray_env():
    """Environment of a private Ray instance: its own token file and a short temp dir (Unix socket paths)."""
    need_netns()
    tmp = Path(tempfile.mkdtemp(prefix="rt", dir="/tmp"))
    token = tmp / "auth_token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token), "RAY_TMPDIR": str(tmp), "RAY_USAGE_STATS_ENABLED": "0",
           "PYTHONUNBUFFERED": "1"}
    env.pop("RAY_ADDRESS", None)
    try:
        yield tmp, env
    finally:
        left = ray_processes(tmp)
        for pid in left:  # only the processes of this test's instance (their command lines name its temp dir)
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        subprocess.run(["rm", "-rf", str(tmp)], check=False)


def cmdline(pid: int | str) -> str:
    """The command line of ``pid`` (empty if it is gone or unreadable)."""
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def ray_processes(tmp: Path) -> list[int]:
    """Pids of live processes whose command line names ``tmp`` (the Ray instance's temp dir)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and d.name != str(os.getpid()):
            cmd = cmdline(d.name)
            if str(tmp) in cmd and "ray" in cmd:
                out.append(int(d.name))
    return out


def instance_processes(tmp: Path) -> list[int]:
    """Pids of live processes of the Ray instance in ``tmp``: its command line or its environment names ``tmp`` (Ray
    renames some processes, e.g. ``ray::DashboardAgent``, so the command line alone misses them)."""
    out = set(ray_processes(tmp))
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if f"RAY_TMPDIR={tmp}".encode() in (d / "environ").read_bytes().split(b"\0"):
                    state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
                    if state not in ("Z", "X"):
                        out.add(int(d.name))
            except OSError:
                continue
    return sorted(out)


def netns(script: str) -> list[str]:
    """The command that runs the bash ``script`` in a new network namespace holding only loopback (up)."""
    return ["unshare", "-n", "bash", "-c", "ip link set lo up && " + script]


def cluster_script(python: str, ray: str, tmp: Path, command: str) -> str:
    """A bash script that starts a Ray head on 127.0.0.1 at a free port (``$PORT`` in ``command``) with 2 CPUs
    using ``ray`` (the CLI of the interpreter ``python``), runs ``command``, stops the cluster (``STOP_RC=`` its
    exit code) and exits with ``command``'s code (90: the head did not start)."""
    port = (f"$({shlex.quote(python)} -c 'import socket; s = socket.socket(); s.bind((\"127.0.0.1\", 0)); "
            "print(s.getsockname()[1])')")
    ray = shlex.quote(ray)
    return (f"PORT={port}; {ray} start --head --node-ip-address=127.0.0.1 --port=$PORT --num-cpus=2 "
            f"--include-dashboard=false --disable-usage-stats --temp-dir={tmp} > {tmp}/start.log 2>&1 "
            f"|| {{ cat {tmp}/start.log; exit 90; }}; "
            f"{command}; rc=$?; {ray} stop > {tmp}/stop.log 2>&1; echo STOP_RC=$?; exit $rc")

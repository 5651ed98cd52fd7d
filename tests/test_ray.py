"""Sweeps on a real Ray cluster, started by the tests on 127.0.0.1 and torn down by the
pids they started: the file equals the threaded sweep's byte for byte, a killed worker
costs nothing, Ctrl-C keeps the rows and a resume (on threads) finishes the same file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import free_port

RAY_VERSION = tuple(int(x) for x in pytest.importorskip("ray").__version__.split(".")[:2])
pytestmark = pytest.mark.ray

CLI = [sys.executable, "-m", "xsycon_env.cli"]


def sweep_file(tmp_path: Path, max_ticks: int, seeds: int) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(
        f"max_ticks = {max_ticks}\nde_quota = 0\n[sweep]\nseeds = {seeds}\n[sweep.grid]\n"
        "num_carriers = [10, 25]\nkappa = [0.5, 1.6]\n"
    )
    return p


def threaded(spec: Path, tmp_path: Path, *args: str) -> bytes:
    out = tmp_path / "threads.csv"
    subprocess.run([*CLI, "sweep", str(spec), "--out", str(out), "--jobs", "2", *args], check=True, capture_output=True)
    return out.read_bytes()


def test_ray_local_sweep_equals_the_threaded_one(tmp_path):
    spec = sweep_file(tmp_path, 300, 4)
    out = tmp_path / "ray.csv"
    r = subprocess.run(
        [*CLI, "sweep", str(spec), "--out", str(out), "--ray", "local", "--jobs", "2", "--set", "hazard=0.28"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "on Ray (2 CPUs)" in r.stderr and "16 runs written" in r.stdout
    assert out.read_bytes() == threaded(spec, tmp_path, "--set", "hazard=0.28")
    assert out.read_bytes() != threaded(spec, tmp_path, "--force"), "the override reached the runs on Ray"


def test_an_address_where_no_cluster_answers_is_one_line_at_once(tmp_path):
    spec = sweep_file(tmp_path, 100, 1)
    port = free_port()  # nothing listens there
    t0 = time.monotonic()
    r = subprocess.run(
        [*CLI, "sweep", str(spec), "--out", str(tmp_path / "x.csv"), "--ray", f"127.0.0.1:{port}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and time.monotonic() - t0 < 30, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no Ray head node answers" in lines[0], r.stderr


def test_auto_without_a_cluster_is_one_line_and_leaves_no_file(tmp_path):
    spec = sweep_file(tmp_path, 100, 1)
    out = tmp_path / "x.csv"
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    r = subprocess.run(
        [*CLI, "sweep", str(spec), "--out", str(out), "--ray", "auto"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists(), "a failed connection leaves no file behind"


def descendants(pid: int) -> set[int]:
    """Every process started, directly or not, by ``pid`` (read from /proc)."""
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def worker_pids(head_pid: int) -> list[int]:
    """Pids of the Ray workers of our cluster (descendants of the head we started) that
    are running a batch of runs."""
    pids = []
    for pid in descendants(head_pid):
        try:
            title = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if "_run_batch" in title:
            pids.append(pid)
    return pids


def test_a_killed_worker_is_retried_and_loses_nothing(cluster, tmp_path):
    address, head_pid = cluster
    spec = sweep_file(tmp_path, 3000, 8)
    out = tmp_path / "ray.csv"
    if RAY_VERSION >= (2, 61):
        # The cluster wants its token (conftest.cluster): a driver without one (no
        # RAY_AUTH_TOKEN, a home with no ~/.ray/auth_token) is told in one line.
        bare = {k: v for k, v in os.environ.items() if k != "RAY_AUTH_TOKEN"} | {"HOME": str(tmp_path)}
        r = subprocess.run(
            [*CLI, "sweep", str(spec), "--out", str(out), "--ray", address],
            capture_output=True,
            text=True,
            timeout=120,
            env=bare,
        )
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "no token" in lines[0], r.stderr
        assert not out.exists()
    sweep = subprocess.Popen(
        [*CLI, "sweep", str(spec), "--out", str(out), "--ray", address],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    killed = None
    deadline = time.monotonic() + 120
    while killed is None and time.monotonic() < deadline and sweep.poll() is None:
        pids = worker_pids(head_pid)
        if pids:
            killed = pids[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.2)
    stdout, stderr = sweep.communicate(timeout=600)
    assert killed is not None, "saw a worker to kill"
    assert sweep.returncode == 0, stderr
    assert "32 runs written" in stdout
    assert out.read_bytes() == threaded(spec, tmp_path)


def test_ctrl_c_on_ray_keeps_rows_and_threads_finish_the_same_file(tmp_path):
    spec = sweep_file(tmp_path, 4000, 12)
    out = tmp_path / "ray.csv"
    p = subprocess.Popen(
        [*CLI, "sweep", str(spec), "--out", str(out), "--ray", "local", "--jobs", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and (not out.exists() or len(out.read_text().splitlines()) < 4):
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    _, stderr = p.communicate(timeout=60)
    assert p.returncode == 130, stderr
    assert "--resume" in stderr.strip().splitlines()[-1]
    kept = len(out.read_text().splitlines()) - 1
    assert 3 <= kept < 48
    r = subprocess.run([*CLI, "sweep", str(spec), "--out", str(out), "--resume"], capture_output=True, text=True)
    assert r.returncode == 0 and f"{kept} kept from before" in r.stdout, r.stdout + r.stderr
    assert out.read_bytes() == threaded(spec, tmp_path)

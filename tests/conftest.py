from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
REFERENCE = ROOT.parent / "shared" / "reference" / "netlogo_runs_calibration.csv"


@pytest.fixture(autouse=True, scope="session")
def sb3_log_dir(tmp_path_factory):
    """SB3 makes a folder for its default logger (tempdir/SB3-<date>) whenever a model
    learns without one set; keep those inside pytest's own temporary folders (the test
    processes and their CLI subprocesses inherit the variable)."""
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3-logs"))
    yield


def pytest_collection_modifyitems(items):
    """The groups of `--dist loadgroup` (pytest-xdist, `addopts` in pyproject.toml): a test
    file's tests run on one worker, so that its module-scoped fixtures (a trained model, a
    view server) are made once; every test that starts a Ray cluster runs on one worker,
    one cluster at a time, as in a serial run."""
    for item in items:
        group = "ray" if item.get_closest_marker("ray") else item.path.name
        item.add_marker(pytest.mark.xdist_group(group))


def env_config_files() -> list[Path]:
    """Every env/model config in configs/ (sweep, training and study files excluded)."""
    files = []
    for p in sorted(CONFIGS.rglob("*.toml")):
        text = p.read_text()
        if "[sweep]" in text or p.parent.name in ("train", "study"):
            continue
        files.append(p)
    return files


@pytest.fixture
def reference_path() -> Path:
    if not REFERENCE.exists():
        # A checkout without shared/ may skip; CI must not pass without the fidelity check.
        if os.environ.get("CI"):
            pytest.fail(f"CI: the reference table is missing at {REFERENCE}")
        pytest.skip(f"reference table not present at {REFERENCE}")
    return REFERENCE


# Property tests: a fast, repeatable profile for CI and everyday runs; a thorough one on
# demand (HYPOTHESIS_PROFILE=thorough).
try:
    from hypothesis import HealthCheck, settings

    settings.register_profile(
        "ci", max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
    )
    settings.register_profile("thorough", max_examples=2000, deadline=None)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
except ImportError:  # hypothesis is in the test extra; without it the property tests skip
    pass


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path, monkeypatch):
    """A Ray head node on 127.0.0.1 with 2 CPUs, in the foreground (`--block`) so that
    the test owns its pid; stopped by that pid (its process group) at the end.

    Ray 2.61 and later start clusters with token authentication: the cluster gets a
    token of its own in RAY_AUTH_TOKEN, which the head, the test and the commands it
    runs all inherit (the user's ~/.ray token file is neither read nor written)."""
    import secrets
    import shutil
    import tempfile

    monkeypatch.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))
    port = free_port()
    # A short folder: Ray's unix socket paths live under it (at most 107 characters).
    temp = tempfile.mkdtemp(prefix="xsr", dir="/tmp")
    head = subprocess.Popen(
        [
            "ray",
            "start",
            "--head",
            "--block",
            "--node-ip-address=127.0.0.1",
            f"--port={port}",
            "--num-cpus=2",
            "--include-dashboard=false",
            "--disable-usage-stats",
            f"--temp-dir={temp}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        executable=str(Path(sys.executable).with_name("ray")),
        # Ray 2.61's head drains for 30 s on SIGTERM (for Serve replicas); a test cluster
        # has nothing to drain.
        env={**os.environ, "RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S": "0"},
    )
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            probe = subprocess.run(
                [
                    sys.executable,
                    "-c",
                    f"import ray; ray.init(address='{address}', log_to_driver=False); ray.shutdown()",
                ],
                capture_output=True,
                timeout=90,
            )
            if probe.returncode == 0:
                break
            assert head.poll() is None and time.monotonic() < deadline, "the Ray head did not come up"
            time.sleep(1)
        yield address, head.pid
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait(timeout=30)
        shutil.rmtree(temp, ignore_errors=True)

"""RLlib's multi-agent PPO through `xsycon train` (a config with an [rllib] table) on a
real Ray cluster the test starts on 127.0.0.1 (the `cluster` fixture of conftest.py), and
its checkpoint through `xsycon eval`."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

pytestmark = pytest.mark.ray
pytest.importorskip("ray.rllib")
ROOT = Path(__file__).resolve().parents[1]


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    r = subprocess.run(
        [sys.executable, "-m", "xsycon_env.cli", *args], capture_output=True, text=True, timeout=900, cwd=cwd
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def test_rllib_trains_on_a_cluster_saves_and_evaluates(cluster, tmp_path):
    address, _ = cluster
    out = tmp_path / "run"
    # The shipped config with 256-tick episodes, so that some end within the budget.
    shipped = (ROOT / "configs" / "train" / "rllib_ppo.toml").read_text()
    base = (ROOT / "configs" / "paper.toml").resolve()
    config = tmp_path / "rllib.toml"
    config.write_text(shipped.replace('base = "../paper.toml"', f'base = "{base}"\nmax_ticks = 256'))
    r = cli("train", str(config), "--timesteps", "25600", "--out", str(out), "--ray", address, cwd=tmp_path)
    assert "model:" in r.stdout
    checkpoint = out / "checkpoint"
    assert (checkpoint / "learner_group" / "learner" / "rl_module" / "shared").is_dir()
    with open(out / "progress.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and int(rows[-1]["agent_steps"]) >= 25600
    # Episodes of 256 ticks ended within the 1,024 ticks: their SPEC metrics are logged.
    assert 0.0 <= float(rows[-1]["miss_rate"]) <= 1.0 and float(rows[-1]["mean_latency"]) > 0
    assert (out / "learning_curve.png").is_file()
    env = tomllib.loads((out / "env.toml").read_text())
    assert env["observation"]["scale"] == "normalized" and env["kappa"] == 1.2 and env["max_ticks"] == 256
    ev = tmp_path / "ev"
    cli(
        "eval",
        str(ROOT / "configs" / "baseline.toml"),
        "--policy",
        "greedy",
        "--policy",
        str(out),  # the run's folder: its final checkpoint
        "--episodes",
        "1",
        "--set",
        "max_ticks=200",
        "--out",
        str(ev),
        cwd=tmp_path,
    )
    with open(f"{ev}.csv", newline="") as f:
        policies = {row["policy"] for row in csv.DictReader(f)}
    assert policies == {"greedy", "run"}
    # The checkpoint folder itself loads too, and acts on a batch of observations.
    import numpy as np

    from baselines.learned import LearnedPolicy

    policy = LearnedPolicy(checkpoint)
    assert policy.observation["scale"] == "normalized"
    actions = policy(np.zeros((5, 21), dtype=np.float32))
    assert actions.shape == (5,) and ((0 <= actions) & (actions < 7)).all()


def test_an_unknown_rllib_key_is_named(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[env]\nbase = "../paper.toml"\n[rllib]\nnum_env_runner = 1\n')
    r = subprocess.run(
        [sys.executable, "-m", "xsycon_env.cli", "train", str(bad)], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 2 and "num_env_runner" in r.stderr and "Traceback" not in r.stderr

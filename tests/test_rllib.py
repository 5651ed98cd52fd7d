"""RLlib's multi-agent PPO through `xsycon train` (a config with an [rllib] table) on a
real Ray cluster the test starts on 127.0.0.1 (the `cluster` fixture of conftest.py), and
its checkpoint through `xsycon eval`."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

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
    # The shipped config with 256-tick episodes, so that four end within the budget (1,024
    # ticks of 25 carriers), and 5-tick services, so that each has a demand served and so a
    # mean_latency: with the paper's 60-119 ticks, 24% of 256-tick episodes of an untrained
    # (uniform) policy serve none; with 5 ticks none of 3,000 did (tolerance: under 1e-3 an
    # episode, so under 1e-12 that all four of a route have no mean_latency).
    shipped = (ROOT / "configs" / "train" / "rllib_ppo.toml").read_text()
    base = (ROOT / "configs" / "paper.toml").resolve()
    config = tmp_path / "rllib.toml"
    short = "max_ticks = 256\nrequired_time_base = 5\nrequired_time_spread = 1"
    config.write_text(shipped.replace('base = "../paper.toml"', f'base = "{base}"\n{short}'))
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
        "run",  # the run's folder, relative to the working directory: its final checkpoint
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
    # The native route (RLlib's MultiAgentEnv over the Rust world) trains the same way;
    # chosen by --set over the same file, which the run's folder records.
    assert 'env = "pettingzoo"' in config.read_text()
    nat = ["--set", "rllib.env=native", "--timesteps", "25600", "--out", str(tmp_path / "nat"), "--ray", address]
    cli("train", str(config), *nat, cwd=tmp_path)
    assert json.loads((tmp_path / "nat" / "overrides.json").read_text()) == {"rllib": {"env": "native"}}
    with open(tmp_path / "nat" / "progress.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert int(rows[-1]["agent_steps"]) >= 25600 and float(rows[-1]["mean_latency"]) > 0
    assert LearnedPolicy(tmp_path / "nat")(np.zeros((3, 21), dtype=np.float32)).shape == (3,)


def test_native_rllib_env_is_the_parallel_env():
    """RLlib's MultiAgentEnv over the Rust world gives the ParallelEnv's observations,
    rewards, ends and metrics for the same seed and actions, across an episode's end."""
    import numpy as np

    import xsycon_env as xs
    from xsycon_env.rllib_env import XSyconMultiAgentEnv

    cfg = xs.load_config(max_ticks=30, num_carriers=6)
    native = XSyconMultiAgentEnv({"config": cfg.to_toml(), "seed": 4})
    pz = xs.parallel_env(cfg)
    a, _ = native.reset()
    b, _ = pz.reset(seed=4)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(70):
        for k in b:
            np.testing.assert_array_equal(a[k], b[k])
        acts = {k: int(rng.integers(0, 7)) for k in native.possible_agents}
        a, ra, ta, tra, ia = native.step(acts)
        b, rb, tb, trb, ib = pz.step(acts)
        assert ra == pytest.approx(rb, abs=0) and ta["__all__"] == all(tb.values())
        assert tra["__all__"] == (all(trb.values()) and not all(tb.values()))
        if tra["__all__"] or ta["__all__"]:
            ends += 1
            assert ia["carrier_0"]["metrics"] == ib["carrier_0"]["metrics"]
            a, _ = native.reset()  # both continue their seed chains
            b, _ = pz.reset()
    assert ends == 2


def test_an_unknown_rllib_key_is_named(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[env]\nbase = "../paper.toml"\n[rllib]\nnum_env_runner = 1\n')
    r = subprocess.run(
        [sys.executable, "-m", "xsycon_env.cli", "train", str(bad)], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 2 and "num_env_runner" in r.stderr and "Traceback" not in r.stderr


def test_an_unknown_rllib_env_route_is_named(tmp_path):
    base = (ROOT / "configs" / "paper.toml").resolve()
    bad = tmp_path / "bad.toml"
    bad.write_text(f'[env]\nbase = "{base}"\n[rllib]\nenv = "gym"\n')
    r = subprocess.run(
        [sys.executable, "-m", "xsycon_env.cli", "train", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 2 and "env = 'gym': expected one of native, pettingzoo" in r.stderr
    assert "Traceback" not in r.stderr


def test_undefined_metrics_are_not_averaged_in():
    """SPEC 10's -1 (no demand ended) must not pull the logged mean below zero."""
    from baselines.rllib_train import log_spec_metrics

    class Episode:
        def __init__(self, m):
            self.m = m

        def get_infos(self, _):
            return {"carrier_0": {"metrics": self.m}}

    class Logger:
        def __init__(self):
            self.values = {}

        def log_value(self, k, v):
            self.values.setdefault(k, []).append(v)

    log = Logger()
    for m in (
        {"miss_rate": 0.0, "mean_latency": -1.0, "mean_ttfr": -1.0, "service_throughput": 0.0},
        {"miss_rate": 0.1, "mean_latency": 80.0, "mean_ttfr": 20.0, "service_throughput": 0.03},
    ):
        log_spec_metrics(episode=Episode(m), metrics_logger=log)
    assert log.values["episode/mean_latency"] == [80.0] and log.values["episode/mean_ttfr"] == [20.0]
    assert log.values["episode/miss_rate"] == [0.0, 0.1]

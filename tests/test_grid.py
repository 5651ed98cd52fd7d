"""Learning across the grid: settings drawn per episode, the evaluation over a sweep's
grid, the full-information oracle and the distilled rule."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from collections import deque
from pathlib import Path

import numpy as np
import pytest

import xsycon_env as xs
from baselines.distill import (
    BEHAVIOURS,
    FEATURES,
    FORMAT,
    DistilledPolicy,
    behaviour_actions,
    behaviour_labels,
    features,
)
from baselines.evaluate import run_episodes
from baselines.grid_eval import grid_settings, paired, read_grid, run_grid
from baselines.oracle import completion_times
from xsycon_env import _core
from xsycon_env.settings import SettingsVecEnv
from xsycon_env.vector import VecEnv

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "results" / "ppo_baseline_40M" / "model.zip"
DIST = {
    "num_carriers": [5, 8],
    "p_new_de": {"low": 0.02, "high": 0.06},
    "hazard": {"low": 0.1, "high": 0.28},
    "beacon_bonus": [4.0, 0.0],
}


def cli(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, "-m", "xsycon_env.cli", *args], capture_output=True, text=True, timeout=600)
    if check:
        assert r.returncode == 0, r.stdout + r.stderr
    return r


# ---- settings drawn per episode --------------------------------------------------------


def test_settings_env_draws_each_episode_within_the_table_and_reproducibly():
    def run(seed):
        env = SettingsVecEnv(None, DIST, num_worlds=3, seed=seed, max_ticks=30)
        assert env.world_carriers == [5, 8, 5] and env.num_agents == 18
        obs = env.reset().copy()
        seen, trace = [list(env.settings)], [obs]
        rng = np.random.default_rng(0)
        for _ in range(95):  # three episodes per world
            o, r, te, tr, infos = env.step(rng.integers(0, 7, env.num_agents))
            trace.append(o.copy())
            for e in infos:
                assert e["settings"] == seen[-1][e["world"]]  # the ended episode's own settings
                assert e["final_observation"].shape == (env.world_carriers[e["world"]], o.shape[1])
                assert te[env.agents_of(e["world"])].all() or tr[env.agents_of(e["world"])].all()
            if infos:
                seen.append(list(env.settings))
        return seen, trace

    seen, trace = run(4)
    draws = [s for row in seen for s in row]
    assert len(seen) == 4  # the initial draw and one per episode end (all worlds end together)
    for s in draws:
        assert 0.02 <= s["p_new_de"] <= 0.06 and 0.1 <= s["hazard"] <= 0.28 and s["beacon_bonus"] in (4.0, 0.0)
    assert len({s["p_new_de"] for s in draws}) == len(draws)  # redrawn every episode
    again, trace2 = run(4)
    assert again == seen and all(np.array_equal(a, b) for a, b in zip(trace, trace2))
    assert run(5)[0] != seen


def test_settings_env_world_is_the_vecenv_at_its_drawn_settings():
    env = SettingsVecEnv(None, DIST, num_worlds=2, seed=1, max_ticks=50)
    obs = env.reset()
    w = env.world(1)
    s = env.settings[1]
    assert w.config.hazard == s["hazard"] and w.config.num_carriers == 8
    ref = VecEnv(w.config, num_worlds=1, seed=w.episode_seed)
    np.testing.assert_array_equal(obs[env.agents_of(1)], ref.reset())


@pytest.mark.parametrize(
    "table, message",
    [
        ({"num_carriers": {"low": 5, "high": 9}}, "num_carriers: expected a list"),
        ({"hazzard": [0.1]}, "hazzard: not a config key"),
        ({"hazard": {"low": 0.3, "high": 0.1}}, "expected low <= high"),
        ({"hazard": [1.5]}, "hazard = 1.5"),
        ({"p_new_de": {"low": "a", "high": 0.1}}, "must be numbers"),
        ({"p_new_de": []}, "at least one value"),
        ({"p_new_de": 0.03}, "expected a list of values or"),
    ],
)
def test_bad_distribution_tables_are_named(table, message):
    with pytest.raises(ValueError, match=message):
        SettingsVecEnv(None, table, num_worlds=2)


def test_train_on_a_distribution_from_a_model(tmp_path):
    paper = xs.config_path("paper.toml")
    first = tmp_path / "a.toml"
    first.write_text(
        f'[env]\nbase = "{paper}"\nmax_ticks = 40\nnum_carriers = 5\n[vec]\nnum_worlds = 2\n'
        "[ppo]\nn_steps = 20\nbatch_size = 100\nn_epochs = 1\nnet_arch = [16]\n[train]\ntotal_timesteps = 200\n"
    )
    cli("train", str(first), "--out", str(tmp_path / "a"))
    grid = tmp_path / "b.toml"
    grid.write_text(
        first.read_text().replace(
            "[vec]", "[distribution]\nnum_carriers = [4, 6]\nhazard = { low = 0.1, high = 0.2 }\n[vec]"
        )
        + f'init = "{tmp_path / "a" / "model.zip"}"\n'
    )
    cli("train", str(grid), "--out", str(tmp_path / "b"))
    assert (tmp_path / "b" / "model.zip").exists()
    # A model of another network cannot be the start.
    bad = tmp_path / "c.toml"
    bad.write_text(grid.read_text().replace("net_arch = [16]", "net_arch = [8]"))
    r = cli("train", str(bad), "--out", str(tmp_path / "c"), check=False)
    assert r.returncode == 2 and "not a model of this network" in r.stderr and "Traceback" not in r.stderr


def test_scenarios_in_the_distribution_lay_their_tables_per_episode(tmp_path):
    scen = xs.config_path("paper.toml").parent / "scenarios"
    table = {"scenario": ["none", str(scen / "wind.toml"), str(scen / "obstacle_map.toml")], "hazard": [0.1, 0.2]}
    env = SettingsVecEnv(None, table, num_worlds=6, seed=3, max_ticks=20, num_carriers=5)
    seen = set()
    for _ in range(3):
        env.reset()
        for w in range(env.num_worlds):
            s, world = env.settings[w], env.world(w)
            seen.add(s["scenario"])
            tables = world.config.to_dict()
            assert ("wind" in tables) == s["scenario"].endswith("wind.toml")
            walls = world.scenario.get("walls")
            assert (walls is not None and walls.any()) == s["scenario"].endswith("obstacle_map.toml")
            # Only the tables: the file's own hazard (0.15) is not taken, the drawn one is.
            assert world.config.hazard == s["hazard"] and world.config.num_carriers == 5
    assert len(seen) == 3  # 18 draws of 3 entries: every one came up
    # Paths relative to the file of the table (base_dir), as a training config writes them.
    from xsycon_env.settings import SettingsDistribution

    d = SettingsDistribution({"scenario": ["../scenarios/wind.toml"]}, xs.load_config(), base_dir=scen.parent / "train")
    assert "wind" in d.apply(xs.load_config(), {"scenario": "../scenarios/wind.toml"}).to_dict()


@pytest.mark.parametrize(
    "entries, message",
    [
        (["nowhere.toml"], "scenario 'nowhere.toml': no such config file"),
        ([3], "expected paths to scenario configs"),
        ("wind.toml", "expected a list of scenario configs"),
        (["../paper.toml"], "has no scenario table"),
        (["large.toml"], "large.toml"),  # 129 x 129 rows of map on a 33 x 33 world
    ],
)
def test_bad_scenario_entries_are_named(entries, message):
    from xsycon_env.settings import SettingsDistribution

    with pytest.raises(ValueError, match=message):
        SettingsDistribution(
            {"scenario": entries}, xs.load_config(), base_dir=xs.config_path("paper.toml").parent / "scenarios"
        )


# ---- evaluation over a grid -----------------------------------------------------------


def test_the_env_does_not_depend_on_kappa_under_external_actions():
    """What lets the grid evaluation run a non-greedy policy once for every kappa."""
    runs = []
    for kappa in (0.5, 1.6):
        v = VecEnv(num_worlds=2, seed=9, kappa=kappa, max_ticks=300)
        rng = np.random.default_rng(3)
        trace = [v.reset().copy()]
        for _ in range(300):
            o, r, *_ = v.step(rng.integers(0, 7, v.num_agents))
            trace.append((o.copy(), r.copy()))
        runs.append(trace)
    assert all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) for a, b in zip(runs[0][1:], runs[1][1:]))


def small_sweep(tmp_path: Path) -> Path:
    spec = tmp_path / "grid.toml"
    spec.write_text("max_ticks = 400\n[sweep]\nseeds = 1\n[sweep.grid]\nnum_carriers = [10, 25]\nkappa = [0.5, 1.6]\n")
    return spec


def test_grid_run_pairs_episodes_and_shares_kappa_only_for_non_greedy(tmp_path):
    config, keys, settings = grid_settings(small_sweep(tmp_path))
    assert keys == ["num_carriers", "kappa"] and len(settings) == 4 and config.max_ticks == 400
    greedy = run_grid(config, settings, "greedy", 3, 100, progress=False)
    rand = run_grid(config, settings, "random", 3, 100, progress=False)
    assert len(greedy) == len(rand) == 12
    by = lambda rows, c, k: [r for r in rows if r["num_carriers"] == c and r["kappa"] == k]  # noqa: E731
    # Greedy reads kappa; the random walkers' episodes are the same for both kappas.
    assert [r["mean_latency"] for r in by(greedy, 25, 0.5)] != [r["mean_latency"] for r in by(greedy, 25, 1.6)]
    assert [r["mean_latency"] for r in by(rand, 25, 0.5)] == [r["mean_latency"] for r in by(rand, 25, 1.6)]
    # Each setting's episodes are those of run_episodes at that setting (same seeds).
    one = run_episodes(config.replace(num_carriers=10, kappa=1.6), "greedy", 3, 100, progress=False)
    assert [r["mean_latency"] for r in one] == [r["mean_latency"] for r in by(greedy, 10, 1.6)]


def test_eval_grid_cli_writes_the_table_heat_maps_and_keeps_other_policies(tmp_path):
    spec = small_sweep(tmp_path)
    out = tmp_path / "g"
    r = cli("eval", "--grid", str(spec), "--policy", "random", "--episodes", "2", "--out", str(out))
    assert "| random | 4 |" in r.stdout
    rows = read_grid(out.with_suffix(".csv"))
    assert {r["policy"] for r in rows} == {"greedy", "random"} and len(rows) == 16
    assert out.with_suffix(".png").stat().st_size > 10_000
    cli("eval", "--grid", str(spec), "--policy", "oracle", "--episodes", "2", "--out", str(out))
    rows = read_grid(out.with_suffix(".csv"))
    assert {r["policy"] for r in rows} == {"greedy", "random", "oracle"} and len(rows) == 24
    assert len(paired(rows, "oracle")) == 4
    bad = cli("eval", str(spec), "--grid", str(spec), "--policy", "random", check=False)
    assert bad.returncode == 2 and "--grid takes its settings" in bad.stderr


# ---- the oracle -----------------------------------------------------------------------


def bfs(obstructed: np.ndarray, targets: list[int]) -> np.ndarray:
    h, w = obstructed.shape
    dist = np.full(h * w, -1)
    q = deque(targets)
    for t in targets:
        dist[t] = 0
    while q:
        p = q.popleft()
        y, x = divmod(p, w)
        for ny, nx in (((y + 1) % h, x), (y, (x + 1) % w), ((y - 1) % h, x), (y, (x - 1) % w)):
            n = ny * w + nx
            if dist[n] < 0 and not obstructed[ny, nx]:
                dist[n] = dist[p] + 1
                q.append(n)
    return dist.reshape(h, w)


def test_grid_distances_are_breadth_first_around_obstructions():
    rng = np.random.default_rng(0)
    for _ in range(30):
        h, w = rng.integers(3, 12, 2)
        mask = rng.random((h, w)) < 0.3
        targets = list(rng.choice(h * w, size=rng.integers(1, 4), replace=False))
        np.testing.assert_array_equal(_core.grid_distances(mask, targets), bfs(mask, targets))
    with pytest.raises(ValueError, match="targets: patch index 99"):
        _core.grid_distances(np.zeros((3, 3), bool), [99])


def test_completion_times_are_the_water_level():
    rng = np.random.default_rng(1)
    for _ in range(200):
        work = float(rng.uniform(1, 120))
        arrivals = np.sort(rng.uniform(0, 40, rng.integers(0, 6)))
        cand = rng.uniform(0, 60, 5)
        got = completion_times(work, arrivals, cand)
        for c, t in zip(cand, got):
            starts = np.append(arrivals, c)
            # The level T solves sum(max(0, T - t_i)) = work: check it by bisection.
            lo, hi = 0.0, 400.0
            for _ in range(80):
                mid = (lo + hi) / 2
                lo, hi = (mid, hi) if np.maximum(0, mid - starts).sum() < work else (lo, mid)
            assert t == pytest.approx(lo, abs=1e-6)


def test_oracle_beats_greedy_at_the_baseline():
    """Paired over 4 seeded episodes; the oracle's time in system is about 20 ticks and
    greedy's about 170, so a margin of half greedy's is far outside episode noise."""
    cfg = xs.load_config(xs.config_path("baseline.toml"), max_ticks=2000)
    oracle = run_episodes(cfg, "oracle", 4, 1000, progress=False)
    greedy = run_episodes(cfg, "greedy", 4, 1000, progress=False)
    for o, g in zip(oracle, greedy):
        assert o["mean_latency"] < 0.5 * g["mean_latency"] and o["miss_rate"] <= g["miss_rate"]


def test_oracle_finds_its_way_around_walls():
    cfg = xs.load_config(xs.config_path("scenarios/obstacle_map.toml"), max_ticks=1500)
    oracle = run_episodes(cfg, "oracle", 2, 7, progress=False)
    greedy = run_episodes(cfg, "greedy", 2, 7, progress=False)
    assert sum(o["mean_latency"] for o in oracle) < sum(g["mean_latency"] for g in greedy)
    assert all(o["served"] > 0 for o in oracle)


def test_oracle_refuses_observations_and_turns():
    from baselines.oracle import OraclePolicy

    with pytest.raises(TypeError, match="full state"):
        OraclePolicy()(np.zeros((3, 21), np.float32))
    with pytest.raises(ValueError, match="sequential turns"):
        run_episodes(xs.load_config(max_ticks=10), "oracle", 1, 0, progress=False, turns="sequential")


# ---- the distilled rule ---------------------------------------------------------------


def test_behaviour_labels_give_back_the_actions():
    v = VecEnv(num_worlds=4, seed=2, max_ticks=400, observation={"scale": "normalized"})
    obs = v.reset()
    rng = np.random.default_rng(5)
    seen = set()
    for _ in range(200):
        a = rng.integers(0, 7, v.num_agents)
        labels = behaviour_labels(obs, a)
        _, best = features(obs)
        np.testing.assert_array_equal(behaviour_actions(labels, best), a)
        seen |= set(labels.tolist())
        obs = v.step(a)[0]
    assert seen == set(range(len(BEHAVIOURS)))


@pytest.mark.skipif(not MODEL.exists(), reason="the committed baseline model")
def test_distil_a_model_then_run_the_rule(tmp_path):
    from sklearn.tree import DecisionTreeClassifier

    spec = small_sweep(tmp_path)
    out = tmp_path / "rule.json"
    r = cli("distill", str(MODEL), "--out", str(out), "--grid", str(spec), "--leaves", "6", "--ticks", "150")
    assert "-> " in r.stdout and "agreement" in r.stdout
    assert "distill: watching the model in" in r.stderr and "100%" in r.stderr, "long work shows progress"
    doc = json.loads(out.read_text())
    leaves = [n for n in doc["nodes"] if "behaviour" in n]
    assert 2 <= len(leaves) <= 6 and 0.3 < doc["agreement"] <= 1.0
    pol = DistilledPolicy(out)
    assert pol.observation == {"scale": "normalized", "heading": False, "demands_nearby": False, "field_noise": 0.0}
    # The JSON rule acts exactly as a tree fitted the same way would.
    from baselines.distill import collect

    cfg, _, settings = grid_settings(spec)
    obs, act, _ = collect(str(MODEL), [{"num_carriers": 10}, {"num_carriers": 25}], cfg, 150, 2, 5000)
    x, best = features(obs)
    tree = DecisionTreeClassifier(max_leaf_nodes=6, random_state=0).fit(x, behaviour_labels(obs, act))
    np.testing.assert_array_equal(pol(obs), behaviour_actions(tree.predict(x), best))
    ev = tmp_path / "ev"
    env = tmp_path / "env.toml"
    env.write_text("max_ticks = 200\n")
    cli("eval", str(env), "--policy", str(out), "--episodes", "2", "--out", str(ev))
    with open(ev.with_suffix(".csv"), newline="") as f:
        assert {r["policy"] for r in csv.DictReader(f)} == {"rule"}


def test_bad_rule_files_are_named(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{}")
    with pytest.raises(ValueError, match="not a distilled rule"):
        DistilledPolicy(p)
    p.write_text("{")
    with pytest.raises(ValueError, match="not valid JSON"):
        DistilledPolicy(p)
    with pytest.raises(FileNotFoundError, match="no such file"):
        DistilledPolicy(tmp_path / "none.json")
    # The right format with a broken tree: named by node, never a KeyError or a walk that
    # does not end (a child pointing back up).
    leaf = {"behaviour": "climb"}
    split = {"feature": FEATURES[0], "threshold": 0.5, "left": 1, "right": 2}
    for nodes, words in [
        (None, '"nodes": expected a non-empty list'),
        ([], '"nodes": expected a non-empty list'),
        ([3], "node 0: expected an object"),
        ([{"behaviour": "fly"}], "node 0: behaviour 'fly'"),
        ([{**split, "feature": "x"}, leaf, leaf], "node 0: feature 'x'"),
        ([{**split, "threshold": float("nan")}, leaf, leaf], "node 0: threshold nan"),
        ([{**split, "threshold": "1"}, leaf, leaf], "node 0: threshold '1'"),
        ([{**split, "left": 0}, leaf, leaf], "node 0: left 0: expected the index of a later node"),
        ([{**split, "right": 3}, leaf, leaf], "node 0: right 3"),
        ([{**split, "right": True}, leaf, leaf], "node 0: right True"),
    ]:
        p.write_text(json.dumps({"format": FORMAT, "nodes": nodes}))
        with pytest.raises(ValueError, match=re.escape(words)):
            DistilledPolicy(p)
    # A well-formed tree still loads and walks: de_here <= 0.5 goes left, to climb.
    p.write_text(
        json.dumps({"format": FORMAT, "nodes": [{**split, "feature": "de_here"}, leaf, {"behaviour": "stay"}]})
    )
    obs = np.zeros((2, 21), dtype=np.float32)
    obs[1, 0] = 1.0
    assert DistilledPolicy(p).behaviours(obs)[0].tolist() == [BEHAVIOURS.index("climb"), BEHAVIOURS.index("stay")]

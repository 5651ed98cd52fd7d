"""The scenarios (docs/scenarios.md) through every face (run, snapshot, eval, sweep, the
ParallelEnv and the VecEnv), their bad input, and one statistical test per scenario that
its effect has the expected sign.

The statistical tests compare each scenario with the paper's model on the same seeds
(paired: a scenario's rule draws from its own stream, so both arms see the same first
arrivals and hazard flips). Each asserts a one-sided paired t beyond 3 in the expected
direction: with 9-19 degrees of freedom, a t of 3 has p < 0.005 under no effect, so the
test fails by chance less than once in 200 runs; the measured t's (docs/scenarios.md) are
4 to 13, far from the threshold."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import xsycon_env as xs
from xsycon_env.cli import main as cli

SCENARIOS = [
    "wind",
    "obstacle_map",
    "bounded",
    "human_beacons",
    "failures",
    "battery",
    "noisy_sensing",
    "hotspots",
    "large",
]
MODEL = Path(__file__).resolve().parents[1] / "results" / "ppo_baseline_40M" / "model.zip"


def scenario(name: str, **overrides) -> xs.Config:
    return xs.load_config(xs.config_path(f"scenarios/{name}.toml"), **overrides)


def test_every_scenario_file_is_shipped():
    shipped = sorted(p.stem for p in xs.config_path("scenarios/wind.toml").parent.glob("*.toml"))
    assert set(SCENARIOS) <= set(shipped)
    for m in ("building", "rubble", "city"):
        assert xs.config_path(f"maps/{m}.txt").is_file()


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_runs_through_the_parallel_env_and_the_vec_env(name):
    cfg = scenario(name, max_ticks=40)
    env = xs.parallel_env(cfg)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    assert all(o.shape == (21,) for o in obs.values()), "the default observation keeps its 21 features"
    while env.agents:
        obs, rew, term, trunc, _ = env.step({a: int(rng.integers(7)) for a in env.agents})
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), (name, a, o)
    assert all(trunc.values())
    v = xs.VecEnv(cfg, num_worlds=2, seed=5)
    o = v.reset(seed=5)
    for _ in range(45):
        o, r, te, tr, infos = v.step(rng.integers(0, 7, size=v.num_agents))
        assert np.isfinite(o).all() and np.isfinite(r).all()
    assert v.observations.shape == (v.num_agents, 21)


def test_opt_in_battery_feature_is_named_and_in_range():
    cfg = scenario("battery", max_ticks=300, **{"observation.battery": True})
    assert cfg.observation_names[-1] == "battery" and cfg.observation_size == 22
    env = xs.parallel_env(cfg)
    obs, _ = env.reset(seed=1)
    for _ in range(200):
        obs, *_ = env.step({a: 2 for a in env.agents})  # east: spend charge
    charge = np.array([o[-1] for o in obs.values()])
    assert ((0 <= charge) & (charge <= 1)).all() and charge.min() < 1.0
    with pytest.raises(xs.ConfigError, match="observation.battery"):
        xs.load_config(None, **{"observation.battery": True})


def test_a_failed_carrier_observes_nothing():
    env = xs.parallel_env(scenario("failures", **{"failures.p_fail": 1.0, "failures.p_repair": 0.0}))
    obs, _ = env.reset(seed=1)
    assert all(not o.any() for o in obs.values())


@pytest.mark.parametrize("name", SCENARIOS)
def test_cli_run_and_snapshot(name, tmp_path, capsys):
    path = str(xs.config_path(f"scenarios/{name}.toml"))
    assert cli(["run", path, "--set", "max_ticks=150"]) == 0
    out = capsys.readouterr().out
    assert "miss_rate" in out
    if name in ("failures", "battery"):
        assert ("carrier_ticks_lost" if name == "failures" else "charge_used") in out
    png = tmp_path / f"{name}.png"
    assert cli(["snapshot", path, "--tick", "30", "--out", str(png)]) == 0
    with Image.open(png) as im:
        assert im.width > 400 and im.height > 300


@pytest.mark.skipif(not MODEL.exists(), reason="the committed PPO model is not present")
def test_cli_eval_greedy_random_and_the_ppo_model_on_scenarios(tmp_path):
    out = tmp_path / "ev"
    paths = [str(xs.config_path(f"scenarios/{n}.toml")) for n in ("obstacle_map", "failures")]
    argv = ["eval", *paths, "--policy", "greedy", "--policy", "random", "--policy", str(MODEL)]
    assert cli([*argv, "--episodes", "2", "--set", "max_ticks=300", "--out", str(out)]) == 0
    with open(f"{out}.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {(r["config"], r["policy"]) for r in rows} == {
        (c, p) for c in ("obstacle_map", "failures") for p in ("greedy", "random", "ppo_baseline_40M")
    }


def test_sweep_grids_over_a_scenario_key_with_the_map_found_from_the_base(tmp_path):
    spec = tmp_path / "s.toml"
    base = xs.config_path("scenarios/obstacle_map.toml")
    spec.write_text(
        f'max_ticks = 400\n[sweep]\nbase = "{base}"\nseeds = 2\n'
        '[sweep.grid]\n"wind.speed" = [0.0, 0.3]\nkappa = [1.2]\n'
    )
    out = tmp_path / "runs.csv"
    assert cli(["sweep", str(spec), "--out", str(out)]) == 0
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["wind.speed"] for r in rows] == ["0", "0", "0.3", "0.3"]
    calm = [r["field_mean"] for r in rows[:2]]
    windy = [r["field_mean"] for r in rows[2:]]
    assert calm != windy


def write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_bad_scenario_input_names_the_file_line_or_key(tmp_path, capsys):
    row = "." * 33
    bad_map = write(tmp_path, "bad.txt", "\n".join([row] * 5 + ["." * 10 + "x" + "." * 22] + [row] * 27) + "\n")
    walls = write(tmp_path, "walls.txt", "\n".join(["#" * 33] * 33) + "\n")
    png = tmp_path / "building.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    cases = [
        (f'[map]\nfile = "{bad_map}"', "row 6 column 11"),
        (f'[map]\nfile = "{walls}"', "no free cell"),
        ('[map]\nfile = "nowhere.txt"', "nowhere.txt"),
        ('[beacons]\nfile = "gone.txt"', "gone.txt`: no such file; expected a text file of lines"),
        # An image given for the text grid, a folder, and a device that never ends.
        (f'[map]\nfile = "{png}"', f"map `{png}`: not text (not UTF-8); expected a text file of rows"),
        (f'[map]\nfile = "{tmp_path}"', f"map `{tmp_path}`: not a file; expected a text file"),
        ('[beacons]\nfile = "/dev/zero"', "beacons file `/dev/zero`: not a file; expected a text file of lines"),
        ("[beacons]\nplaced = [{ x = 0, y = 40, strength = 1.0 }]", "beacons.placed[0]"),
        ("[wind]\nspeed = 0.95", "wind.speed"),
        ("[wind]\nspeed = 0.1\nspeeed = 2", "did you mean `wind.speed`"),
        (f'[map]\nfile = "{walls}"\n[battery]\nstations = [[0, 0]]', "no free cell"),
        ("[battery]\nstations = []", "battery.stations"),
        ("[failures]\np_fail = 2.0", "failures.p_fail"),
        ("[hotspots]\nbackground = 0.0", "hotspots.background"),
    ]
    for k, (text, expected) in enumerate(cases):
        cfg = write(tmp_path, f"c{k}.toml", text)
        with pytest.raises((xs.ConfigError, OSError)) as e:
            xs.load_config(cfg)
        assert expected in str(e.value), (text, str(e.value))
        assert cli(["run", cfg]) == 2
        err = capsys.readouterr().err.strip()
        assert expected in err and len(err.splitlines()) == 1 and "Traceback" not in err, err
    building = xs.config_path("maps/building.txt")
    wall_station = write(tmp_path, "ws.toml", f'[map]\nfile = "{building}"\n[battery]\nstations = [[-16, 5]]')
    with pytest.raises(xs.ConfigError, match=r"battery.stations\[0\].*wall"):
        xs.load_config(wall_station)


def test_placing_and_removing_a_beacon_at_run_time():
    sim = xs.Simulation(scenario("obstacle_map", hazard=0.0), seed=1)
    sim.set_beacon(0, 0, 5.0)
    assert sim.scenario["beacons"] == [(0, 0, 5.0, True)]
    sim.step(3)
    assert sim.phi_de[16, 16] > 0
    sim.set_beacon(0, 0, 0.0)
    assert sim.scenario["beacons"] == []
    with pytest.raises(ValueError, match="wall"):
        sim.set_beacon(-16, 5)
    with pytest.raises(ValueError, match="outside"):
        sim.set_beacon(0, 99)
    # A finite but huge strength would take phi_de past float32 (found by fuzzing).
    with pytest.raises(ValueError, match="float32"):
        sim.set_beacon(0, 0, 1e300)
    assert sim.scenario["beacons"] == []


# ---- the expected sign of each scenario's effect ---------------------------------------


def paired_t(with_rule: list[float], without: list[float]) -> float:
    d = np.asarray(with_rule) - np.asarray(without)
    return float(d.mean() / (d.std(ddof=1) / np.sqrt(len(d))))


def metric(cfg: xs.Config, name: str, seeds: range) -> list[float]:
    return [xs.Simulation(cfg, seed=s).run()[name] for s in seeds]


BASELINE = dict(num_carriers=25, hazard=0.15, p_new_de=0.03, kappa=1.2)
SEEDS = range(1, 21)


@pytest.mark.parametrize(
    "name, metric_name, sign",
    [
        ("obstacle_map", "mean_latency", +1),  # walls lengthen the way to a demand
        ("bounded", "mean_latency", +1),  # edges: demands near them are reached from one side only
        ("failures", "mean_latency", +1),  # fewer working carriers
        ("battery", "mean_latency", +1),  # carriers leave to charge
        ("noisy_sensing", "mean_latency", +1),  # a blurred gradient (the paper: "modest noise")
        ("hotspots", "mean_ttfr", -1),  # demands arrive where carriers already are
        ("human_beacons", "mean_latency", +1),  # beacons away from demands divert carriers
    ],
)
def test_scenario_effect_has_the_expected_sign(name, metric_name, sign):
    control = metric(xs.load_config(None, **BASELINE), metric_name, SEEDS)
    treated = metric(scenario(name), metric_name, SEEDS)
    t = paired_t(treated, control)
    assert sign * t > 3, f"{name}: {metric_name} {np.mean(treated):.1f} vs {np.mean(control):.1f}, t = {t:.2f}"


def test_wind_carries_the_demand_field_downwind():
    # East wind: around each demand, phi_de two cells east exceeds phi_de two cells west.
    diffs = []
    for seed in range(1, 11):
        sim = xs.Simulation(scenario("wind"), seed=seed)
        seen = []
        for _ in range(5):  # the demands active at ticks 300, 600, ..., 1500
            sim.step(300)
            phi, d = sim.phi_de, sim.demands
            east = phi[d["pycor"] + 16, (d["pxcor"] + 2 + 16) % 33]
            west = phi[d["pycor"] + 16, (d["pxcor"] - 2 + 16) % 33]
            seen.extend(east - west)
        diffs.append(float(np.mean(seen)))
    t = paired_t(diffs, [0.0] * len(diffs))
    assert t > 3, (diffs, t)


def test_placed_beacons_draw_carriers_to_them():
    # Carrier-ticks in the coverage bins of the two placed beacons, with vs without them.
    def near_beacons(cfg, seed):
        sim = xs.Simulation(cfg, seed=seed)
        sim.run()
        cov = sim.coverage  # 16 x 16 bins of 33/16 patches; row = y bin
        b = lambda p: int((p + 16) // (33 / 16))  # noqa: E731
        return float(cov[b(8), b(-8)] + cov[b(-8), b(8)]) / cov.sum()

    beacons = scenario("human_beacons", **{"beacons.period": 1, "beacons.fire_prob": 1.0})
    treated = [near_beacons(beacons, s) for s in range(1, 11)]
    control = [near_beacons(xs.load_config(None, **BASELINE), s) for s in range(1, 11)]
    assert paired_t(treated, control) > 3, (treated, control)


def test_large_scale_more_carriers_serve_faster():
    # The city map: doubling the swarm from 200 to 400 carriers cuts the time in system.
    seeds = range(1, 7)
    many = metric(scenario("large", max_ticks=2000), "mean_latency", seeds)
    few = metric(scenario("large", max_ticks=2000, num_carriers=200), "mean_latency", seeds)
    assert paired_t(many, few) < -3, (many, few)


def test_train_on_a_scenario_saves_a_self_contained_env_config(tmp_path):
    pytest.importorskip("stable_baselines3")
    train = (xs.config_path("train/ppo_baseline.toml")).read_text()
    base = xs.config_path("scenarios/obstacle_map.toml")
    spec = write(tmp_path, "t.toml", train.replace('base = "../paper.toml"', f'base = "{base}"'))
    out = tmp_path / "run"
    assert cli(["train", spec, "--timesteps", "20000", "--out", str(out)]) == 0
    assert (out / "model.zip").is_file()
    saved = xs.Config.from_toml((out / "env.toml").read_text())
    # The map's grid is in the saved config itself, so it loads without the map file.
    assert saved == xs.load_config(base, **{"observation.scale": "normalized", "hazard": 0.15})
    assert len(saved.map["rows"]) == 33

"""The simulator core through its Python API: configs, runs, views, sweeps, CLI."""

from __future__ import annotations

import csv
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import xsycon_env as xs
from tests.conftest import CONFIGS, env_config_files

SMALL = {"max_ticks": 300, "de_quota": 0}


def test_defaults_are_the_paper_file():
    cfg = xs.load_config()
    assert cfg == xs.load_config(CONFIGS / "paper.toml")
    assert (cfg.kappa, cfg.num_carriers, cfg.diffusion, cfg.max_ticks) == (0.5, 25, "moore8", 5000)


@pytest.mark.parametrize(
    "overrides, words",
    [
        ({"kapa": 1.0}, ["kapa", "kappa"]),
        ({"kappa": "high"}, ["kappa", "expected a number"]),
        ({"p_new_de": 1.5}, ["p_new_de", "1.5", "[0, 1]"]),
        ({"world_width": 2}, ["world_width", "at least 3"]),
        ({"num_carriers": 10_000}, ["num_carriers"]),
        ({"service_radius": -1.0}, ["service_radius", ">= 0"]),
        ({"diffusion": "moore9"}, ["diffusion", "moore8", "vonneumann4"]),
        ({"reward": {"tema": True}}, ["tema"]),
        # A key given a value and keys of its own (a pyo3 panic before; found by fuzzing).
        ({"reward": 5, "reward.team": True}, ["`reward` is given both a value and keys of its own"]),
        ({"diffusion": 3}, ["diffusion", "integer `3`", "`moore8` or `vonneumann4`"]),
    ],
)
def test_bad_config_is_a_value_error_naming_the_key(overrides, words):
    with pytest.raises(xs.ConfigError) as e:
        xs.load_config(**overrides)
    assert isinstance(e.value, ValueError)
    for w in words:
        assert w in str(e.value)


def test_unknown_key_in_a_file_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("kappa = 1.2\nbeaconing = false\n")
    with pytest.raises(xs.ConfigError, match="bad.toml.*beaconing"):
        xs.load_config(p)


@pytest.mark.parametrize("path", env_config_files(), ids=lambda p: str(p.relative_to(CONFIGS)))
def test_every_config_file_loads_and_runs(path):
    import tomllib

    cfg = xs.load_config(path, **SMALL)
    # Every key the file sets took effect (nested tables and lists of tables key by key;
    # defaults fill in keys a list entry leaves out; file names resolve against the file).
    d = cfg.to_dict()

    def took_effect(given, got, where):
        if isinstance(given, dict):
            for k, v in given.items():
                took_effect(v, got[k], f"{where}.{k}")
        elif isinstance(given, list) and given and isinstance(given[0], dict):
            assert len(got) == len(given), where
            for k, (g, o) in enumerate(zip(given, got)):
                took_effect(g, o, f"{where}[{k}]")
        elif where.endswith(".file"):
            assert Path(got).resolve() == (path.parent / given).resolve(), where
        else:
            assert got == given, where

    for key, value in tomllib.loads(path.read_text()).items():
        if key not in SMALL:
            took_effect(value, d[key], f"{path.name}: {key}")
    out = xs.Simulation(cfg, seed=1).run()
    assert out["ticks"] == 300


def test_every_sweep_file_loads():
    for p in CONFIGS.rglob("*.toml"):
        if "[sweep]" in p.read_text():
            cols = xs.sweep_columns(p)
            assert cols[:5] == ["num_carriers", "p_new_de", "hazard", "kappa", "seed"]


def test_the_paper_sweep_is_the_published_grid():
    import tomllib

    spec = tomllib.loads((CONFIGS / "paper_sweep.toml").read_text())["sweep"]
    grid = spec["grid"]
    assert grid == {
        "num_carriers": [10, 25, 50, 100],
        "p_new_de": [0.02, 0.03, 0.04, 0.06],
        "hazard": [0.10, 0.15, 0.22, 0.28],
        "kappa": [0.5, 0.8, 1.2, 1.6],
    }
    assert (spec["seeds"], spec.get("seed_start", 1)) == (10, 1)  # 256 settings x 10 seeds = 2,560 runs


def test_config_round_trips_and_pickles():
    cfg = xs.load_config(kappa=1.2, reward={"team": True})
    assert cfg.reward["team"] is True
    assert xs.Config.from_toml(cfg.to_toml()) == cfg
    assert pickle.loads(pickle.dumps(cfg)) == cfg
    assert cfg.replace(kappa=0.5) == xs.load_config(reward={"team": True})
    assert cfg.to_dict()["kappa"] == 1.2


def test_config_is_made_as_its_repr_shows():
    """`xs.Config(kappa=1.6)` is the paper defaults with that key, as `load_config`; it
    used to be PyO3's "cannot create 'xsycon_env._core.Config' instances". The repr is
    Python that makes an equal config (it was TOML: `true`, 300-digit floats)."""
    cfg = xs.Config(kappa=1.6, reward={"team": True}, hazard=1e-300, diffusion="vonneumann4")
    assert cfg == xs.load_config(kappa=1.6, reward={"team": True}, hazard=1e-300, diffusion="vonneumann4")
    assert repr(cfg) == 'Config(diffusion="vonneumann4", hazard=1e-300, kappa=1.6, reward={"team": True})'
    assert xs.Config() == xs.load_config() and repr(xs.Config()) == "Config()"
    with pytest.raises(xs.ConfigError, match="unknown key `kapa`; did you mean `kappa`"):
        xs.Config(kapa=1.6)


def test_a_simulation_and_a_vector_of_worlds_say_what_they_are():
    sim = xs.Simulation(xs.Config(kappa=1.6), seed=3)
    sim.step(10)
    assert repr(sim) == "<Simulation at tick 10 of 5000: Config(kappa=1.6), seed 3>"
    vec = xs.VecEnv(xs.Config(num_carriers=5), num_worlds=2, seed=7)
    assert repr(vec) == "<VecEnv 2 worlds x 5 carriers: Config(num_carriers=5), seed 7>"


@pytest.mark.parametrize("path", env_config_files(), ids=lambda p: str(p.relative_to(CONFIGS)))
def test_every_config_file_evaluates_back_from_its_repr(path):
    cfg = xs.load_config(path)
    assert eval(repr(cfg), {"Config": xs.Config}) == cfg, repr(cfg)


def test_same_seed_same_run_and_different_seed_differs():
    cfg = xs.load_config(max_ticks=800)
    a = xs.Simulation(cfg, seed=3, record_events=True)
    b = xs.Simulation(cfg, seed=3, record_events=True)
    assert a.run() == b.run()
    for k, v in a.events().items():
        np.testing.assert_array_equal(v, b.events()[k])
    assert xs.Simulation(cfg, seed=4).run() != a.summary()


def test_metrics_agree_with_the_event_log():
    sim = xs.Simulation(xs.load_config(max_ticks=3000, p_new_de=0.05), seed=2, record_events=True)
    s = sim.run()
    ev = sim.events()
    assert s["served"] + s["missed"] == len(ev["id"])
    assert s["missed"] == int(ev["missed"].sum())
    assert s["mean_latency"] == pytest.approx(ev["latency"].mean())
    contact = ev["ttfr"] >= 0
    assert s["mean_ttfr"] == pytest.approx(ev["ttfr"][contact].mean())
    assert s["miss_rate"] == pytest.approx(s["missed"] / s["spawned"])
    assert s["service_throughput"] == pytest.approx(s["served"] / s["ticks"])
    assert 0 < s["coverage_entropy"] <= np.log(256)
    # Served demands got exactly their required work: latency >= required_time / C.
    served = ~ev["missed"]
    assert np.all(ev["latency"][served] >= np.ceil(ev["required_time"][served] / sim.config.num_carriers) - 1)


def test_views_are_read_only_and_shaped():
    sim = xs.Simulation(xs.load_config(world_width=9, world_height=7, num_carriers=3), seed=1)
    sim.step(5)
    assert sim.ticks == 5
    for arr, shape in [
        (sim.phi_de, (7, 9)),
        (sim.phi_hz, (7, 9)),
        (sim.blocked, (7, 9)),
        (sim.carriers, (3, 4)),
    ]:
        assert arr.shape == shape
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0, 0] = 1
    assert sim.coverage.sum() == 5 * 3
    d = sim.demands
    assert set(d) >= {"pxcor", "pycor", "remaining", "beacon"}


def test_step_stops_at_the_end():
    sim = xs.Simulation(xs.load_config(max_ticks=10), seed=1)
    assert sim.step(100) is True
    assert sim.ticks == 10 and sim.done


def test_events_need_record_events():
    with pytest.raises(ValueError, match="record_events"):
        xs.Simulation(seed=1).events()


def _sweep_file(tmp_path: Path, seeds: int = 2, max_ticks: int = 200) -> Path:
    p = tmp_path / "sweep.toml"
    p.write_text(
        f"max_ticks = {max_ticks}\nde_quota = 0\n[sweep]\nseeds = {seeds}\n"
        "[sweep.grid]\nnum_carriers = [5, 10]\nkappa = [0.5, 1.6]\nbeacon_bonus = [0.0, 4.0]\n"
    )
    return p


def _rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_sweep_columns_rows_and_thread_independence(tmp_path):
    spec = _sweep_file(tmp_path)
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    r1 = xs.run_sweep(spec, one, jobs=1)
    r2 = xs.run_sweep(spec, two, jobs=2)
    assert r1["written"] == r2["written"] == 16
    assert one.read_bytes() == two.read_bytes(), "same sweep, same file, whatever the thread count"
    rows = _rows(one)
    assert rows[0] == [
        "num_carriers",
        "p_new_de",
        "hazard",
        "kappa",
        "seed",
        "ticks",
        "spawned",
        "served",
        "missed",
        "service_throughput",
        "miss_rate",
        "mean_ttfr",
        "mean_latency",
        "energy_per_task",
        "coverage_entropy",
        "field_mean",
        "field_var",
        "beacon_bonus",
    ]
    assert len(rows) == 17
    # A row is exactly the run it names.
    first = dict(zip(rows[0], rows[1]))
    cfg = xs.load_config(
        max_ticks=200,
        de_quota=0,
        num_carriers=int(first["num_carriers"]),
        kappa=float(first["kappa"]),
        beacon_bonus=float(first["beacon_bonus"]),
    )
    direct = xs.Simulation(cfg, seed=int(first["seed"])).run()
    assert float(first["miss_rate"]) == direct["miss_rate"]
    assert int(first["served"]) == direct["served"]


def test_interrupted_sweep_keeps_rows_and_resumes_to_the_same_file(tmp_path):
    # Long enough runs (64 x 3000 ticks) that the interrupt lands mid-sweep.
    spec = _sweep_file(tmp_path, seeds=8, max_ticks=3000)
    full, part = tmp_path / "full.csv", tmp_path / "part.csv"
    xs.run_sweep(spec, full, jobs=2)

    def stop_after_five(done, total):
        if done >= 5:
            raise KeyboardInterrupt

    stopped = xs.run_sweep(spec, part, jobs=2, progress=stop_after_five)
    assert stopped["interrupted"], "Ctrl-C is reported, not raised: the finished rows are the result so far"
    kept = _rows(part)[1:]
    assert stopped["written"] == len(kept)
    assert 5 <= len(kept) < 64, "finished rows are on disk"
    full_rows = {tuple(r) for r in _rows(full)[1:]}
    assert all(tuple(r) in full_rows for r in kept), "kept rows are complete and correct"
    report = xs.run_sweep(spec, part, jobs=2, resume=True)
    assert report["skipped"] == len(kept) and report["written"] == 64 - len(kept)
    assert part.read_bytes() == full.read_bytes()


def test_resume_refuses_a_file_of_another_sweep(tmp_path):
    spec = _sweep_file(tmp_path)
    out = tmp_path / "other.csv"
    out.write_text("a,b\n1,2\n")
    with pytest.raises(xs.TableError, match="cannot resume"):
        xs.run_sweep(spec, out, resume=True)


def test_a_second_sweep_is_refused_while_the_first_writes(tmp_path):
    # The first holds its file the way a Ray sweep or another terminal does: open.
    spec = _sweep_file(tmp_path, seeds=1)
    out = tmp_path / "runs.csv"
    first = xs._core.SweepRun(spec, out)
    for flags in ([], ["--resume"], ["--force"]):
        r = run_cli("sweep", str(spec), "--out", str(out), *flags)
        assert r.returncode == 2, r.stderr
        assert "another sweep is writing it now (runs.csv.lock is locked)" in r.stderr
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    with pytest.raises(xs.TableError, match="another sweep"):
        xs.run_sweep(spec, out, resume=True)
    first.finish(True)
    assert not (tmp_path / "runs.csv.lock").exists()
    # A killed sweep leaves its lock file behind, unlocked: that stops nobody.
    (tmp_path / "runs.csv.lock").write_text("")
    assert xs.run_sweep(spec, out, resume=True)["written"] == 8
    assert not (tmp_path / "runs.csv.lock").exists()


def test_sweep_file_errors_name_the_setting(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[sweep]\nseeds = 1\n[sweep.grid]\np_new_de = [0.1, 2.0]\n")
    with pytest.raises(xs.ConfigError, match="p_new_de=2.0"):
        xs.run_sweep(p, tmp_path / "x.csv")


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "xsycon_env.cli", *args], capture_output=True, text=True, timeout=300)


def test_cli_run_prints_metrics_and_writes_events(tmp_path):
    events = tmp_path / "ev.csv"
    r = run_cli(
        "run",
        "--seed",
        "2",
        "--set",
        "max_ticks=500",
        "--set",
        "diffusion=vonneumann4",
        "--events",
        str(events),
    )
    assert r.returncode == 0, r.stderr
    assert "miss_rate" in r.stdout and "ticks" in r.stdout
    rows = _rows(events)
    assert rows[0][:3] == ["id", "pxcor", "pycor"] and len(rows) > 1


def test_cli_reports_config_errors_cleanly():
    r = run_cli("run", "--set", "kappa=-1")
    assert r.returncode == 2
    assert "kappa" in r.stderr and "Traceback" not in r.stderr


def test_sweep_overrides_are_the_keys_in_the_file_and_resume_needs_the_same(tmp_path):
    spec = _sweep_file(tmp_path, seeds=1)
    written = tmp_path / "written.toml"
    written.write_text("hazard = 0.28\nreward.team = true\n" + spec.read_text())
    by_file, by_set = tmp_path / "file.csv", tmp_path / "set.csv"
    assert run_cli("sweep", str(written), "--out", str(by_file)).returncode == 0
    sets = ["--set", "hazard=0.28", "--set", "reward.team=true"]
    r = run_cli("sweep", str(spec), "--out", str(by_set), *sets)
    assert r.returncode == 0, r.stderr
    assert by_set.read_bytes() == by_file.read_bytes()
    assert {row[2] for row in _rows(by_set)[1:]} == {"0.28"}
    r = run_cli("sweep", str(spec), "--out", str(by_set), "--resume", *sets)
    assert r.returncode == 0 and "8 kept from before" in r.stdout, r.stdout + r.stderr
    r = run_cli("sweep", str(spec), "--out", str(by_set), "--resume", "--set", "hazard=0.28")
    assert r.returncode == 2 and "made by a different sweep" in r.stderr and "team" in r.stderr, r.stderr
    with pytest.raises(xs.ConfigError, match="override `kappa`: `kappa` is swept"):
        xs.run_sweep(spec, tmp_path / "never.csv", overrides={"kappa": 1.0})
    assert not (tmp_path / "never.csv").exists()


def test_cli_sweep(tmp_path):
    out = tmp_path / "s.csv"
    r = run_cli("sweep", str(_sweep_file(tmp_path, seeds=1)), "--out", str(out), "--jobs", "2")
    assert r.returncode == 0, r.stderr
    assert len(_rows(out)) == 9

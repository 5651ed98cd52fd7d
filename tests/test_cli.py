"""Every subcommand end to end through the command line, asserting what it writes."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

import xsycon_env as xs

ROOT = Path(__file__).resolve().parents[1]


def cli(*args: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    r = subprocess.run(
        [sys.executable, "-m", "xsycon_env.cli", *args], capture_output=True, text=True, timeout=timeout, cwd=cwd
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def sweep_csv(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("cli")
    spec = d / "s.toml"
    spec.write_text(
        "max_ticks = 600\n[sweep]\nseeds = 2\n[sweep.grid]\nnum_carriers = [10, 25]\np_new_de = [0.03]\n"
        "hazard = [0.15]\nkappa = [0.5, 1.2]\nbeacon_bonus = [4.0, 0.0]\n"
    )
    out = d / "runs.csv"
    cli("sweep", str(spec), "--out", str(out))
    assert len(rows(out)) == 2 * 2 * 2 * 2
    return out


def test_validate_writes_the_table_and_the_detail(reference_path, tmp_path):
    detail, md = tmp_path / "detail.csv", tmp_path / "v.md"
    r = cli(
        "validate",
        "--reference",
        str(reference_path),
        "--seeds",
        "2",
        "--set",
        "max_ticks=150",
        "--detail",
        str(detail),
        "--markdown",
        str(md),
    )
    table = [line for line in r.stdout.splitlines() if line.startswith("| ") and not line.startswith("| metric")]
    assert len(table) == 9, r.stdout  # the run length and SPEC 10's eight metrics
    assert "criterion" in r.stdout and md.read_text().strip() == r.stdout.strip()
    d = rows(detail)
    assert len(d) == 128 and {"miss_rate_ours", "miss_rate_reference", "miss_rate_t"} <= set(d[0])


def test_figures_write_six_pngs_with_their_data(sweep_csv, tmp_path):
    r = cli("figures", str(sweep_csv), "--out", str(tmp_path))
    pngs = sorted(tmp_path.glob("*.png"))
    assert len(pngs) == 6 and r.stdout.count("wrote ") == 6
    for p in pngs:
        assert p.with_suffix(".csv").exists()
    heat = rows(tmp_path / "miss_rate_heatmap_kappa1.2.csv")
    assert {int(float(h["num_carriers"])) for h in heat} == {10, 25}


def test_report_has_the_findings(sweep_csv):
    r = cli("report", str(sweep_csv))
    for heading in ("### Beaconing", "### F1", "### F2", "### F3", "### F4", "Work-conservation bound"):
        assert heading in r.stdout
    assert "0 violations" in r.stdout


def test_theory_prints_lengths_and_writes_the_figure(tmp_path):
    r = cli("theory", "--out", str(tmp_path))
    assert "moore8" in r.stdout and "vonneumann4" in r.stdout
    assert list(tmp_path.glob("*.png")) and list(tmp_path.glob("*.csv"))


def test_snapshot_is_a_png_of_the_tick(tmp_path):
    out = tmp_path / "w.png"
    cli("snapshot", "--tick", "30", "--out", str(out))
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 300


def test_render_writes_the_frames_asked_for(tmp_path):
    out = tmp_path / "e.gif"
    r = cli("render", "--frames", "7", "--every", "3", "--out", str(out))
    with Image.open(out) as im:
        assert im.n_frames == 7
    assert "(7 frames)" in r.stdout


def test_train_then_eval_the_model(tmp_path):
    train = tmp_path / "t.toml"
    paper = xs.config_path("paper.toml")
    train.write_text(
        f'[env]\nbase = "{paper}"\nmax_ticks = 40\nnum_carriers = 5\n[vec]\nnum_worlds = 2\nthreads = 1\n'
        "[ppo]\nn_steps = 20\nbatch_size = 100\nn_epochs = 1\nnet_arch = [16]\n[train]\ntotal_timesteps = 400\n"
    )
    r = cli("train", str(train), "--out", str(tmp_path / "run"), "--set", "env.kappa=1.6", "--set", "ppo.gamma=0.9")
    model = tmp_path / "run" / "model.zip"
    assert model.exists() and str(model) in r.stdout
    # The --set keys reached the run, and the folder says what was laid over train.toml.
    assert xs.Config.from_toml((tmp_path / "run" / "env.toml").read_text()).kappa == 1.6
    recorded = json.loads((tmp_path / "run" / "overrides.json").read_text())
    assert recorded == {"env": {"kappa": 1.6}, "ppo": {"gamma": 0.9}}
    env = tmp_path / "env.toml"
    env.write_text("max_ticks = 50\nnum_carriers = 5\n")
    cli(
        "eval",
        str(env),
        "--policy",
        "greedy",
        "--policy",
        "random",
        "--policy",
        str(model),
        "--episodes",
        "3",
        "--out",
        str(tmp_path / "ev"),
    )
    ev = rows(tmp_path / "ev.csv")
    assert len(ev) == 9 and {e["policy"] for e in ev} == {"greedy", "random", "run"}
    md = (tmp_path / "ev.md").read_text()
    assert "mean_latency (ticks)" in md and "miss_rate" in md and "Random can miss" in md
    assert md.startswith(f"Made by: `xsycon eval {env} --policy greedy"), md[:200]


def test_eval_in_the_papers_turn_order(tmp_path):
    env = tmp_path / "env.toml"
    env.write_text("max_ticks = 60\nnum_carriers = 5\n")
    cli(
        "eval", str(env), "--policy", "greedy", "--turns", "sequential", "--episodes", "2", "--out", str(tmp_path / "e")
    )
    assert len(rows(tmp_path / "e.csv")) == 2


def test_bench_prints_rates():
    r = cli("bench", "env")
    assert "agent-steps/s" in r.stdout and "dict API" in r.stdout


def test_eval_finds_the_shipped_configs_from_another_folder(tmp_path):
    """`configs/NAME` is the packaged config where the folder has no such file (a plain
    install, run anywhere), for `eval` as for `run` and `sweep`."""
    assert not (tmp_path / "configs").exists()
    cli(
        "eval", "configs/baseline.toml", "configs/ablations/beacon_off.toml", "--policy", "greedy",
        "--episodes", "1", "--out", "ev", cwd=tmp_path,
    )  # fmt: skip
    names = {r["config"] for r in rows(tmp_path / "ev.csv")}
    assert names == {"baseline", "beacon_off"}

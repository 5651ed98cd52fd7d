"""Figures, snapshots, the findings report and the theory checks (SPEC 13)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import xsycon_env as xs
from xsycon_env.figures import make_figures, read_runs
from xsycon_env.paper import beacon_effect, bound_check, report
from xsycon_env.snapshot import snapshot
from xsycon_env.theory import fit_decay_length, hydraulic_length, steady_profile, throughput_bound


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    spec = d / "sweep.toml"
    spec.write_text(
        "max_ticks = 800\n[sweep]\nseeds = 2\n[sweep.grid]\nnum_carriers = [10, 25]\np_new_de = [0.03, 0.06]\n"
        "hazard = [0.15, 0.28]\nkappa = [0.5, 1.2]\nbeacon_bonus = [4.0, 0.0]\n"
    )
    out = d / "runs.csv"
    xs.run_sweep(spec, out, jobs=2)
    return out


def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_a_figure_of_a_slice_the_sweep_lacks_says_so(small_sweep, tmp_path, monkeypatch):
    """Figures of kappa 1.2 from a sweep without it were empty axes (the calibration
    table, half the published grid, has no kappa 1.2), which read as a result."""
    from xsycon_env import figures

    rows = [r for r in _csv(small_sweep) if float(r["kappa"]) == 0.5]
    partial = tmp_path / "kappa05.csv"
    with open(partial, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    notes = {}
    real = figures._save

    def save(fig, path, *args, **kwargs):
        texts = [t.get_text() for ax in fig.axes for t in ax.texts]
        notes[path.name] = texts.count("no runs of this sweep at this slice")
        return real(fig, path, *args, **kwargs)

    monkeypatch.setattr(figures, "_save", save)
    make_figures(partial, tmp_path / "figs")
    assert notes == {
        "miss_rate_vs_kappa.png": 0,  # its slice has a kappa 0.5 point
        "miss_rate_heatmap_kappa1.2.png": 1,
        "throughput_vs_arrival_kappa1.2.png": 1,
        "energy_vs_miss_hexbin.png": 0,
        "phase_stability_kappa1.2.png": 2,  # one panel per hazard of the sweep
        "coverage_entropy_hist.png": 0,
    }, notes


def test_figures_are_valid_pngs_with_the_right_data(small_sweep, tmp_path):
    paths = make_figures(small_sweep, tmp_path)
    assert len(paths) == 6
    for p in paths:
        with Image.open(p) as im:
            im.verify()
            assert im.format == "PNG"
        with Image.open(p) as im:
            # The command that made it, printed at its foot and kept in the PNG's text.
            assert im.text["Description"] == f"made by: xsycon figures {small_sweep} --out {tmp_path}"
        assert p.with_suffix(".csv").exists()
    runs = read_runs(small_sweep)
    # The numbers behind the heat map are the means of the runs they name.
    for row in _csv(tmp_path / "miss_rate_heatmap_kappa1.2.csv"):
        sel = (
            np.isclose(runs["num_carriers"], float(row["num_carriers"]))
            & np.isclose(runs["p_new_de"], float(row["p_new_de"]))
            & np.isclose(runs["hazard"], 0.15)
            & np.isclose(runs["kappa"], 1.2)
        )
        assert float(row["miss_rate_mean"]) == pytest.approx(runs["miss_rate"][sel].mean())
    phase = _csv(tmp_path / "phase_stability_kappa1.2.csv")
    assert {float(r["hazard"]) for r in phase} == {0.15, 0.28}
    for r in phase:
        sel = (
            np.isclose(runs["num_carriers"], float(r["num_carriers"]))
            & np.isclose(runs["p_new_de"], float(r["p_new_de"]))
            & np.isclose(runs["hazard"], float(r["hazard"]))
            & np.isclose(runs["kappa"], 1.2)
        )
        assert float(r["stable_share"]) == pytest.approx((runs["miss_rate"][sel] < 0.15).mean())


def test_figures_refuse_an_out_that_is_a_file(small_sweep, tmp_path):
    # Before any figure is drawn: it was a bare "File exists" from the first mkdir.
    (tmp_path / "figs").write_text("not a folder")
    with pytest.raises(ValueError, match="figs: not a folder; expected a folder"):
        make_figures(small_sweep, tmp_path / "figs")


def test_figures_place_the_reference_beside_ours(small_sweep, tmp_path, reference_path):
    paths = make_figures(small_sweep, tmp_path, reference=reference_path)
    names = {p.name for p in paths}
    assert "miss_rate_heatmap_kappa0.5.png" in names, "compared at a kappa the reference has"
    sources = {r["source"] for r in _csv(tmp_path / "miss_rate_heatmap_kappa0.5.csv")}
    assert sources == {"ours", "reference (NetLogo)"}
    ref = read_runs(reference_path)
    kappa = {r["source"]: r for r in _csv(tmp_path / "miss_rate_vs_kappa.csv") if r["kappa"] == "1.6"}
    sel = (
        np.isclose(ref["num_carriers"], 25)
        & np.isclose(ref["hazard"], 0.15)
        & np.isclose(ref["p_new_de"], 0.03)
        & np.isclose(ref["kappa"], 1.6)
    )
    assert float(kappa["reference (NetLogo)"]["miss_rate_mean"]) == pytest.approx(ref["miss_rate"][sel].mean())


def test_snapshot_draws_the_world_of_that_tick(tmp_path):
    # Two snapshots of one run at different ticks differ, and the same tick twice is the
    # same picture (a snapshot is the run's world, not a fresh random one).
    a = snapshot(xs.load_config(), 50, tmp_path / "a.png", seed=2)
    b = snapshot(xs.load_config(), 50, tmp_path / "b.png", seed=2)
    c = snapshot(xs.load_config(), 300, tmp_path / "c.png", seed=2)
    with Image.open(a) as ia, Image.open(b) as ib, Image.open(c) as ic:
        pa, pb, pc = (np.asarray(i.convert("RGB")) for i in (ia, ib, ic))
    assert pa.shape == pb.shape and (pa == pb).all()
    assert pa.shape != pc.shape or (pa != pc).any()


def test_a_large_world_snapshot_draws_each_carrier_as_a_pixel(tmp_path):
    # Past 200 x 200 a patch is under two pixels: a marker per carrier (with its edge)
    # would paint over the field, the blocked cells and the demands. Each carrier is a
    # pixel instead, so the cyan pixels number at most the carriers (a few more for the
    # legend's marker; fewer where two share a pixel), where markers gave 4.6 a carrier.
    cfg = xs.load_config(world_width=257, world_height=257, num_carriers=1600, max_active_des=40, p_new_de=1.0)
    snapshot(cfg, 40, tmp_path / "w.png", seed=1)
    with Image.open(tmp_path / "w.png") as im:
        r, g, b = np.asarray(im.convert("RGB")).astype(int).transpose(2, 0, 1)
    cyan = ((r < 120) & (g > 150) & (b > 150)).sum()
    demand = (((r > 200) & (g < 80) & (b < 80)) | ((r > 200) & (g > 170) & (b < 80))).sum()
    sim = xs.Simulation(cfg, seed=1)
    sim.step(40)
    assert 0.5 * 1600 <= cyan <= 1.2 * 1600
    # Every demand's square stays visible: some 110 pixels of outline each here.
    assert demand >= 40 * len(sim.demands["pxcor"]) > 0


def test_a_snapshot_named_without_a_suffix_is_written_under_that_name(tmp_path):
    # matplotlib appends ".png" to a name without a suffix, so `--out world` wrote
    # world.png while the command said "wrote world" (and `--out /dev/full` wrote a
    # /dev/full.png instead of failing). The file is the one named.
    out = snapshot(xs.load_config(), 5, tmp_path / "world", seed=1)
    assert out == tmp_path / "world" and sorted(p.name for p in tmp_path.iterdir()) == ["world"]
    with Image.open(out) as im:
        assert im.format == "PNG"


def test_the_made_by_line_sits_below_a_legend_under_the_axes():
    # A snapshot's legend hangs below its axes; the command's line goes below that, not
    # across its second row (as it did at a fixed height).
    import matplotlib.pyplot as plt

    from xsycon_env.figures import _made_by

    fig, ax = plt.subplots(figsize=(7.4, 5.8))
    for k in range(5):
        ax.plot([0, 1], [k, 0], label=f"line {k}")
    legend = ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3)
    _made_by(fig, "xsycon snapshot --tick 50 --out w.png")
    renderer = fig.canvas.get_renderer()
    line, box = fig.texts[-1].get_window_extent(renderer), legend.get_window_extent(renderer)
    plt.close(fig)
    assert line.y1 <= box.y0


@pytest.mark.parametrize("scenario", [None, "battery.toml"])
def test_a_snapshots_legend_sits_below_its_x_label(scenario, tmp_path, monkeypatch):
    """At a fixed -0.1 of the axes the legend covered the x label when the battery's
    charge bar made the axes smaller."""
    from xsycon_env import snapshot as snapshot_module

    seen = {}

    def measure(fig, path, **kwargs):
        renderer = fig.canvas.get_renderer()
        ax = fig.axes[0]
        seen["label"] = ax.xaxis.label.get_window_extent(renderer)
        seen["legend"] = ax.get_legend().get_window_extent(renderer)
        return Path(path)

    monkeypatch.setattr(snapshot_module, "save_figure", measure)
    cfg = xs.load_config(xs.config_path(f"scenarios/{scenario}")) if scenario else xs.load_config()
    snapshot(cfg, 5, tmp_path / "w.png")
    assert seen["legend"].y1 <= seen["label"].y0, seen


def test_a_snapshot_from_the_cli_names_its_command(tmp_path, monkeypatch, capsys):
    from xsycon_env import cli

    argv = ["snapshot", "--tick", "20", "--seed", "3", "--out", str(tmp_path / "w.png")]
    monkeypatch.setattr("sys.argv", ["xsycon", *argv])
    assert cli.main(argv) == 0
    with Image.open(tmp_path / "w.png") as im:
        assert im.text["Description"] == "made by: xsycon " + " ".join(argv)


def test_report_and_beacon_pairs(small_sweep):
    text = report(small_sweep)
    runs = read_runs(small_sweep)
    on = np.isclose(runs["beacon_bonus"], 4.0)
    # F1's table holds the baseline slice's mean miss rate per kappa, of the beacon-on runs.
    for kappa in (0.5, 1.2):
        sel = (
            on
            & np.isclose(runs["num_carriers"], 25)
            & np.isclose(runs["hazard"], 0.15)
            & np.isclose(runs["p_new_de"], 0.03)
            & np.isclose(runs["kappa"], kappa)
        )
        assert f"| {kappa:g} | {runs['miss_rate'][sel].mean():.4f} |" in text
    e = beacon_effect(runs)
    assert e["pairs"] == len(runs["seed"]) // 2
    # Each pair is one (setting, seed) with beaconing on and off: pair them by hand.
    keys = ("num_carriers", "p_new_de", "hazard", "kappa", "seed")
    off_at = {tuple(float(runs[k][i]) for k in keys): i for i in np.flatnonzero(~on)}
    d = [
        runs["mean_latency"][i] - runs["mean_latency"][off_at[tuple(float(runs[k][i]) for k in keys)]]
        for i in np.flatnonzero(on)
    ]
    assert e["mean_latency"][0] == pytest.approx(np.mean(d))
    assert f"{e['mean_latency'][0]:+.4g}" in text


def test_work_conservation_bound_holds_on_every_run(small_sweep):
    runs = read_runs(small_sweep)
    check = bound_check(runs)
    assert check["violations"] == 0 and 0 < check["max_ratio"] < 1
    assert throughput_bound(25) == pytest.approx(25 / 89.5)


def test_mean_required_time_is_89_5():
    # E[B] = 60 + E[U{0..59}] = 89.5: check it on the demands of a long run.
    sim = xs.Simulation(
        xs.load_config(p_new_de=0.3, max_active_des=30, de_quota=0, max_ticks=6000), seed=3, record_events=True
    )
    sim.run()
    b = sim.events()["required_time"]
    assert b.min() >= 60 and b.max() <= 119
    # sd of U{60..119} is 17.3; with n > 1000 the mean's sd is < 0.55: 4 sd tolerance.
    assert len(b) > 1000 and abs(b.mean() - 89.5) < 2.2


@pytest.mark.parametrize("diffusion", ["moore8", "vonneumann4"])
def test_hydraulic_length_matches_theory(diffusion):
    # Default rates: l is about 2 patches, so lattice effects are small but present; the
    # fitted length of the K0 point-source profile agrees with sqrt(D / lambda) to 3%
    # (measured: 0.7% moore8, 1.0% vonneumann4).
    r, phi, _ = steady_profile(diffusion, 0.2, 0.02, 0.0, size=61, ticks=3000)
    assert fit_decay_length(r, phi, 2, 20) == pytest.approx(hydraulic_length(0.2, 0.02, diffusion), rel=0.03)
    # A longer length (d 0.8, decay 0.002: l = 10-12 patches) on a larger torus: 8%
    # (measured 4.8% and 2.6%; torus images of the source add to the far profile).
    r, phi, _ = steady_profile(diffusion, 0.8, 0.002, 0.0, size=121, ticks=4000)
    assert fit_decay_length(r, phi, 2, 50) == pytest.approx(hydraulic_length(0.8, 0.002, diffusion), rel=0.08)


def test_absolute_leak_cuts_the_profile_off():
    r, free, _ = steady_profile("moore8", 0.2, 0.02, 0.0, size=61, ticks=3000)
    r, leaky, _ = steady_profile("moore8", 0.2, 0.02, 0.01, size=61, ticks=3000)
    assert np.all(leaky <= free + 1e-12)
    cut = int(np.argmax(leaky == 0))
    assert cut > 2 and np.all(leaky[cut:] == 0) and np.all(free[cut:] > 0)
    # The cut-off lies where the leak-free field has fallen to about the leak's order.
    assert 0.001 < free[cut] < 0.5


def test_hydraulic_length_formula():
    assert hydraulic_length(0.2, 0.02, "moore8") == pytest.approx(math.sqrt(0.075 / -math.log(0.98)))
    assert hydraulic_length(0.2, 0.02, "vonneumann4") == pytest.approx(math.sqrt(0.05 / -math.log(0.98)))

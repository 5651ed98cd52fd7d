"""The paper's result figures from a sweep CSV (``xsycon figures``), and how every figure
of the package is saved (titled, with the command that made it at its foot). Every
figure also writes the numbers behind it as CSV. World snapshots are in
:mod:`xsycon_env.snapshot`."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from xsycon_env.files import output_folder, refuse_special_file, write_csv_rows
from xsycon_env.stats import mean_ci

BASELINE = {"num_carriers": 25, "hazard": 0.15, "p_new_de": 0.03}
PHASE_THRESHOLD = 0.15  # "stable": miss rate below this
LN256 = math.log(256)


#: The columns the figures and the report read from a sweep CSV, each a finite number in
#: every row (a sweep writes no NaN or infinity: a run that served nothing says -1).
RUN_COLUMNS = (
    "num_carriers",
    "p_new_de",
    "hazard",
    "kappa",
    "miss_rate",
    "service_throughput",
    "coverage_entropy",
    "energy_per_task",
)


def read_runs(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """A sweep CSV (ours) or a BehaviorSpace table (the reference) as column arrays.
    Raises ValueError naming the file (and the line) when it is neither."""
    path = Path(path)
    what = "a sweep CSV from `xsycon sweep` or a BehaviorSpace table"
    expected = f"expected {what}"
    refuse_special_file(path, str(path), what)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            first = f.readline()
            if first.startswith('"BehaviorSpace'):
                from xsycon_env import read_reference

                return {k: np.asarray(v) for k, v in read_reference(path).items()}
            f.seek(0)
            reader = csv.reader(f)
            header = next(reader, [])
            _check_header(path, header, expected)
            rows = []
            for row in reader:
                if len(row) != len(header):
                    raise ValueError(f"{path}, line {reader.line_num}: {len(row)} fields, the header has {len(header)}")
                rows.append(row)
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not UTF-8 text; {expected}") from None
    except csv.Error as e:
        raise ValueError(f"{path}: not a CSV ({e}); {expected}") from None
    if not rows:
        raise ValueError(f"{path}: no runs in it ({expected}, with rows)")
    out = {}
    for j, k in enumerate(header):
        column = [r[j] for r in rows]
        try:
            out[k] = np.array([float(v) for v in column])
        except ValueError:
            if k in RUN_COLUMNS:
                i, v = next((i, v) for i, v in enumerate(column) if not _is_number(v))
                raise ValueError(f"{path}, line {i + 2}: {k} = {v!r}; expected a number") from None
            out[k] = np.array(column)
            continue
        if k in RUN_COLUMNS and not np.isfinite(out[k]).all():
            # A mean over rows with one inf or NaN would print as a finding.
            i = int(np.flatnonzero(~np.isfinite(out[k]))[0])
            raise ValueError(f"{path}, line {i + 2}: {k} = {column[i]!r}; expected a finite number")
    return out


def _check_header(path: Path, header: list[str], expected: str) -> None:
    missing = [c for c in RUN_COLUMNS if c not in header]
    if len(missing) == len(RUN_COLUMNS):
        raise ValueError(f"{path}: not a sweep CSV (its first line names none of its columns); {expected}")
    if missing:
        raise ValueError(f"{path}: not a sweep CSV (no columns {', '.join(missing)}); {expected}")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def select(runs: dict[str, np.ndarray], **where: float) -> np.ndarray:
    mask = np.ones(len(runs["miss_rate"]), bool)
    for k, v in where.items():
        mask &= np.isclose(runs[k], v)
    return mask


def values_of(runs: dict[str, np.ndarray], key: str) -> list[float]:
    return sorted({float(x) for x in runs[key]})


def _write_data(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    write_csv_rows(path, header, rows)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def command_line() -> str:
    """This process's ``xsycon ...`` command line, for the figures and tables it writes."""
    import shlex
    import sys

    return "xsycon " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def _made_by(fig: Any, made_by: str) -> dict[str, Any]:
    """The command that made the figure, in small grey type at its foot; returned as the
    savefig keywords that also put it in the PNG's Description."""
    if not made_by:
        return {}
    # Below everything drawn so far, a legend under the axes included, so that it
    # overlaps none of it (the tight bounding box is in inches from the figure's foot).
    bottom = fig.get_tightbbox(fig.canvas.get_renderer()).y0 / fig.get_figheight()
    fig.text(0.01, min(-0.02, bottom - 0.01), f"made by: {made_by}", fontsize=6, color="gray", va="top")
    return {"metadata": {"Description": f"made by: {made_by}"}}


def check_figure_path(path: str | os.PathLike[str]) -> Path:
    """Check, before a run that may take minutes, that a figure can be saved at ``path``:
    not a folder, and a format matplotlib writes (``.png``; no suffix is PNG). Raises
    ``ValueError`` naming the path."""
    from matplotlib.backend_bases import FigureCanvasBase

    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: a folder; expected the figure's file name (.png)")
    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = path.suffix[1:].lower()
    if suffix and suffix not in formats:
        raise ValueError(f"{path}: expected a .png file name (or one of .{', .'.join(sorted(formats))})")
    return path


def save_figure(fig: Any, path: str | os.PathLike[str], **savefig_kwargs: Any) -> Path:
    """``fig.savefig(path, **savefig_kwargs)``, then the figure is closed. A write that
    fails on a full disk raises an OSError without a file name; it is raised again
    naming ``path``, so the command's one-line error says which file. A path without a
    suffix is written as PNG under that very name (matplotlib would otherwise write
    ``path.png``, a file the caller never named)."""
    path = Path(path)
    if not path.suffix:
        savefig_kwargs.setdefault("format", "png")
    try:
        fig.savefig(path, **savefig_kwargs)
    except OSError as e:
        if e.filename is None and e.strerror:
            raise OSError(e.errno, e.strerror, str(path)) from e
        raise
    finally:
        _plt().close(fig)
    return path


def miss_vs_kappa(ours, ref, out: Path, made_by: str = "") -> Path:
    """F1: miss rate against kappa at the baseline slice (C 25, hazard 0.15, p_new_de 0.03)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    data = []
    for label, runs, style in (("ours", ours, "o-"), ("reference (NetLogo)", ref, "s--")):
        if runs is None:
            continue
        ks, ms, cs = [], [], []
        for k in values_of(runs, "kappa"):
            sel = select(runs, kappa=k, **BASELINE)
            if sel.any():
                m, c = mean_ci(runs["miss_rate"][sel])
                ks.append(k), ms.append(m), cs.append(c)
                data.append([label, k, int(sel.sum()), m, c])
        if ks:
            ax.errorbar(ks, ms, yerr=cs, fmt=style, capsize=3, label=label)
    ax.set(
        xlabel="kappa (hazard penalty in U, dimensionless)",
        ylabel="miss rate (missed / spawned)",
        title="Miss rate vs kappa (C = 25, hazard 0.15, p_new_de 0.03)",
    )
    if data:
        ax.legend(title="mean, 95% CI over seeds")
    else:
        _say_no_runs(ax)
    ax.grid(alpha=0.3)
    return _save(
        fig,
        out / "miss_rate_vs_kappa.png",
        data,
        ["source", "kappa", "runs", "miss_rate_mean", "ci95"],
        made_by=made_by,
    )


def _say_no_runs(ax: Any) -> None:
    """A sweep of other settings: say so on the axes, rather than leave them empty."""
    ax.text(0.5, 0.5, "no runs of this sweep at this slice", transform=ax.transAxes, ha="center", va="center")


def _grid(runs, value_fn, cs, ps, **where) -> np.ndarray:
    z = np.full((len(cs), len(ps)), np.nan)
    for i, c in enumerate(cs):
        for j, p in enumerate(ps):
            sel = select(runs, num_carriers=c, p_new_de=p, **where)
            if sel.any():
                z[i, j] = value_fn(runs["miss_rate"][sel])
    return z


def miss_heatmap(ours, ref, out: Path, kappa: float = 1.2, hazard: float = 0.15, made_by: str = "") -> Path:
    """Mean miss rate over (C, p_new_de) at one hazard and kappa; the reference beside it."""
    plt = _plt()
    cs, ps = values_of(ours, "num_carriers"), values_of(ours, "p_new_de")
    panels = [("ours", ours)]
    if ref is not None and select(ref, kappa=kappa, hazard=hazard).any():
        panels.append(("reference (NetLogo)", ref))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.2), squeeze=False)
    data = []
    zs = [_grid(r, np.mean, cs, ps, kappa=kappa, hazard=hazard) for _, r in panels]
    vmax = np.nanmax([np.nanmax(z) for z in zs]) if any(np.isfinite(z).any() for z in zs) else 1.0
    for ax, (label, _), z in zip(axes[0], panels, zs):
        im = ax.imshow(z, origin="lower", cmap="magma_r", vmin=0, vmax=vmax, aspect="auto")
        ax.set_xticks(range(len(ps)), [f"{p:g}" for p in ps])
        ax.set_yticks(range(len(cs)), [f"{c:g}" for c in cs])
        for i in range(len(cs)):
            for j in range(len(ps)):
                if np.isfinite(z[i, j]):
                    ax.text(
                        j,
                        i,
                        f"{z[i, j]:.3f}",
                        ha="center",
                        va="center",
                        fontsize=8,
                        color="white" if z[i, j] > vmax / 2 else "black",
                    )
                    data.append([label, cs[i], ps[j], z[i, j]])
        ax.set(xlabel="p_new_de (demand arrivals per tick)", ylabel="C (carriers)", title=label)
        if not np.isfinite(z).any():
            _say_no_runs(ax)
        fig.colorbar(im, ax=ax, label="mean miss rate")
    fig.suptitle(f"Mean miss rate over (C, p_new_de), hazard {hazard}, kappa {kappa}")
    fig.tight_layout()
    name = f"miss_rate_heatmap_kappa{kappa:g}.png"
    return _save(fig, out / name, data, ["source", "num_carriers", "p_new_de", "miss_rate_mean"], made_by=made_by)


def throughput_vs_arrival(ours, ref, out: Path, kappa: float = 1.2, hazard: float = 0.15, made_by: str = "") -> Path:
    """F2/F3: throughput against arrival rate, one line per carrier count."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    data = []
    colours = plt.get_cmap("viridis")
    cs = values_of(ours, "num_carriers")
    for label, runs, style in (("ours", ours, "-o"), ("reference", ref, "--s")):
        if runs is None or not select(runs, kappa=kappa, hazard=hazard).any():
            continue
        for i, c in enumerate(cs):
            xs, ys, es = [], [], []
            for p in values_of(runs, "p_new_de"):
                sel = select(runs, num_carriers=c, p_new_de=p, kappa=kappa, hazard=hazard)
                if sel.any():
                    m, e = mean_ci(runs["service_throughput"][sel])
                    xs.append(p), ys.append(m), es.append(e)
                    data.append([label, c, p, m, e])
            if xs:
                ax.errorbar(
                    xs,
                    ys,
                    yerr=es,
                    fmt=style,
                    capsize=2,
                    color=colours(i / max(1, len(cs) - 1)),
                    label=f"C = {c:g} ({label})",
                )
    ps = np.array(values_of(ours, "p_new_de"))
    ax.plot(ps, ps, ":", color="grey", label="arrival rate (all served)")
    if not data:
        _say_no_runs(ax)
    ax.set(
        xlabel="p_new_de (demand arrivals per tick)",
        ylabel="service throughput (served per tick)",
        title=f"Throughput vs arrival rate (hazard {hazard}, kappa {kappa})",
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(
        fig,
        out / f"throughput_vs_arrival_kappa{kappa:g}.png",
        data,
        ["source", "num_carriers", "p_new_de", "throughput_mean", "ci95"],
        made_by=made_by,
    )


def energy_vs_miss(ours, ref, out: Path, made_by: str = "") -> Path:
    """Energy per task against miss rate over all runs (hexbin); the reference beside it."""
    plt = _plt()
    panels = [("ours", ours)] + ([("reference (NetLogo)", ref)] if ref is not None else [])
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, len(panels), figsize=(5.4 * len(panels), 4.2), squeeze=False, sharex=True, sharey=True)
    # One range and one colour scale for both panels, so that they compare at a glance.
    xs = np.concatenate([r["miss_rate"] for _, r in panels])
    ys = np.concatenate([r["energy_per_task"] for _, r in panels])

    def span(v: np.ndarray) -> tuple[float, float]:
        lo, hi = float(v.min()), float(v.max())
        pad = 0.0 if hi > lo else max(abs(lo) * 0.05, 1e-3)  # all runs equal: a cell around them
        return lo - pad, hi + pad

    extent = (*span(xs), *span(ys))
    data, bins = [], []
    for ax, (label, runs) in zip(axes[0], panels):
        hb = ax.hexbin(runs["miss_rate"], runs["energy_per_task"], gridsize=25, cmap="viridis", mincnt=1, extent=extent)
        bins.append(hb)
        ax.set(
            xlabel="miss rate (missed / spawned)",
            ylabel="energy per task (unit moves per served demand)",
            title=f"{label}: {len(runs['miss_rate'])} runs",
        )
        x, y = runs["miss_rate"], runs["energy_per_task"]
        r = float(np.corrcoef(x, y)[0, 1]) if x.std() > 0 and y.std() > 0 else float("nan")
        data.append([label, len(x), r])
    top = max([float(hb.get_array().max()) for hb in bins if hb.get_array().size] + [1.0])
    for hb in bins:
        hb.set_norm(LogNorm(vmin=1, vmax=top))
    fig.colorbar(bins[-1], ax=axes[0].tolist(), label="runs per cell (one scale for all panels)")
    fig.suptitle("Energy per task vs miss rate, all runs")
    return _save(fig, out / "energy_vs_miss_hexbin.png", data, ["source", "runs", "pearson_r"], made_by=made_by)


def phase_stability(ours, ref, out: Path, kappa: float = 1.2, made_by: str = "") -> Path:
    """F4: share of seeds with miss rate < 0.15 over (C, p_new_de), one panel per hazard."""
    plt = _plt()
    hs, cs, ps = values_of(ours, "hazard"), values_of(ours, "num_carriers"), values_of(ours, "p_new_de")
    sources = [("ours", ours)]
    if ref is not None and select(ref, kappa=kappa).any():
        sources.append(("reference", ref))
    fig, axes = plt.subplots(
        len(sources), len(hs), figsize=(3.3 * len(hs) + 1, 3.4 * len(sources)), squeeze=False, layout="constrained"
    )
    data = []
    stable = lambda m: float((m < PHASE_THRESHOLD).mean())  # noqa: E731
    im = None
    for r, (label, runs) in enumerate(sources):
        for j, h in enumerate(hs):
            ax = axes[r, j]
            z = _grid(runs, stable, cs, ps, kappa=kappa, hazard=h)
            im = ax.imshow(z, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
            ax.set_xticks(range(len(ps)), [f"{p:g}" for p in ps], fontsize=10)
            ax.set_yticks(range(len(cs)), [f"{c:g}" for c in cs], fontsize=10)
            ax.set_title(f"{label}, hazard {h:g}", fontsize=11)
            ax.set_xlabel("p_new_de (per tick)", fontsize=10)
            if j == 0:
                ax.set_ylabel("C (carriers)", fontsize=10)
            for a in range(len(cs)):
                for b in range(len(ps)):
                    if np.isfinite(z[a, b]):
                        data.append([label, h, cs[a], ps[b], z[a, b]])
            if not np.isfinite(z).any():
                _say_no_runs(ax)
    fig.colorbar(im, ax=axes, label=f"share of seeds with miss rate < {PHASE_THRESHOLD}")
    fig.suptitle(f"Phase stability, kappa {kappa}")
    return _save(
        fig,
        out / f"phase_stability_kappa{kappa:g}.png",
        data,
        ["source", "hazard", "num_carriers", "p_new_de", "stable_share"],
        made_by=made_by,
    )


def entropy_histogram(ours, ref, out: Path, made_by: str = "") -> Path:
    """Coverage entropy over all runs, with the ln 256 bound."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    bins = np.linspace(min(ours["coverage_entropy"].min(), 3.5), LN256 + 0.05, 40)
    data = []
    for label, runs, kw in (
        ("ours", ours, {"alpha": 0.6}),
        ("reference (NetLogo)", ref, {"histtype": "step", "lw": 2}),
    ):
        if runs is None:
            continue
        counts, _, _ = ax.hist(runs["coverage_entropy"], bins=bins, density=True, label=label, **kw)
        data.append(
            [
                label,
                len(runs["coverage_entropy"]),
                float(runs["coverage_entropy"].mean()),
                float(runs["coverage_entropy"].max()),
            ]
        )
    ax.axvline(LN256, color="k", ls="--", label=f"ln 256 = {LN256:.3f} (uniform coverage)")
    ax.set(
        xlabel="coverage entropy (nats, 16 x 16 bins)", ylabel="density (runs)", title="Coverage entropy of all runs"
    )
    # The runs pile up just below ln 256, on the right: keep the legend out of their way.
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, out / "coverage_entropy_hist.png", data, ["source", "runs", "mean", "max"], made_by=made_by)


def _save(fig, path: Path, data: list[list[Any]], header: list[str], made_by: str = "") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=120, bbox_inches="tight", **_made_by(fig, made_by))
    _write_data(path.with_suffix(".csv"), header, data)
    return path


def make_figures(
    runs_csv: str | os.PathLike[str], out_dir: str | os.PathLike[str], reference: str | os.PathLike[str] | None = None
) -> list[Path]:
    """Every figure of the paper's results from a sweep CSV (and a reference to compare)."""
    from tqdm.auto import tqdm

    from xsycon_env.progress import advance

    out = output_folder(out_dir, "a folder for the figures (made if missing)", make=False)
    ours = read_runs(runs_csv)
    ref = read_runs(reference) if reference else None
    by = f"xsycon figures {runs_csv} --out {out_dir}" + (f" --reference {reference}" if reference else "")
    jobs = [
        lambda: miss_vs_kappa(ours, ref, out, made_by=by),
        lambda: miss_heatmap(ours, ref, out, made_by=by),
        lambda: throughput_vs_arrival(ours, ref, out, made_by=by),
        lambda: energy_vs_miss(ours, ref, out, made_by=by),
        lambda: phase_stability(ours, ref, out, made_by=by),
        lambda: entropy_histogram(ours, ref, out, made_by=by),
    ]
    if ref is not None:
        # The reference table has no runs at kappa 1.2; compare at the kappas it has.
        for k in values_of(ref, "kappa"):
            if select(ours, kappa=k).any() and not np.isclose(k, 1.2):
                jobs += [
                    lambda k=k: miss_heatmap(ours, ref, out, kappa=k, made_by=by),
                    lambda k=k: throughput_vs_arrival(ours, ref, out, kappa=k, made_by=by),
                    lambda k=k: phase_stability(ours, ref, out, kappa=k, made_by=by),
                ]
    paths = []
    with tqdm(total=len(jobs), desc="figures", unit="figure") as bar:
        for job in jobs:
            paths.append(job())
            advance(bar, len(paths))
    return paths

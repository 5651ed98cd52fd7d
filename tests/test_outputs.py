"""What the commands write is written whole or not at all: a failed or interrupted write
names its file and leaves no half of it (and keeps what was there), a device named as an
output is written to and kept, and no output is ever one of the command's inputs."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import xsycon_env as xs
from xsycon_env import cli
from xsycon_env.render import write_animation

CLI = [sys.executable, "-m", "xsycon_env.cli"]


def test_distilling_into_the_model_itself_is_refused_before_any_work(tmp_path):
    from baselines.distill import distill

    model = tmp_path / "model.zip"
    model.write_bytes(b"a model")
    with pytest.raises(ValueError, match=r"out .*model.zip is the file given as model"):
        distill(str(model), tmp_path / "." / "model.zip", [], xs.load_config())
    assert model.read_bytes() == b"a model"


def test_a_sweep_never_writes_over_its_own_file(tmp_path):
    """From Python, and on Ray, whose driver opens the file through `SweepRun` (the CLI
    refuses it before either): `force=True` overwrote the sweep file with the rows."""
    sweep = tmp_path / "s.toml"
    sweep.write_text("max_ticks = 20\nnum_carriers = 5\n[sweep]\nseeds = 1\n[sweep.grid]\nkappa = [0.5]\n")
    text = sweep.read_text()
    for opener in (lambda: xs.run_sweep(sweep, sweep, force=True), lambda: xs._core.SweepRun(sweep, sweep, force=True)):
        with pytest.raises(xs.TableError, match="is the file this sweep is read from"):
            opener()
    assert sweep.read_text() == text


def test_an_evaluation_table_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    import csv

    from baselines.saving import write_csv

    rows = [{"policy": "greedy", "episode": i, "miss_rate": i / 10} for i in range(1000)]
    path = write_csv(tmp_path / "eval.csv", list(rows[0]), rows[:3])
    before = path.read_bytes()
    real = csv.DictWriter.writerows

    def broken(self, rs):
        real(self, list(rs)[:10])
        raise OSError("disk full")

    monkeypatch.setattr(csv.DictWriter, "writerows", broken)
    with pytest.raises(OSError, match="disk full"):
        write_csv(path, list(rows[0]), rows)
    assert path.read_bytes() == before, "a failed write keeps the table it would have replaced"

    def hit_by_ctrl_c(self, rs):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C arrives while the rows are written
        real(self, rs)

    monkeypatch.setattr(csv.DictWriter, "writerows", hit_by_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        write_csv(path, list(rows[0]), rows)
    with open(path, newline="") as f:
        assert len(list(csv.DictReader(f))) == 1000, "the Ctrl-C waited for the whole table"
    assert [p.name for p in tmp_path.iterdir()] == ["eval.csv"]  # no partial file left


@pytest.mark.parametrize("what", ["run", "snapshot", "report"])
def test_a_write_that_fails_names_its_file_and_leaves_no_half_of_it(what, tmp_path, capsys, request):
    """A full disk, as the kernel reports it: files are limited in size (RLIMIT_FSIZE) so
    that the per-demand log (some 6 kB), the PNG (some 40 kB) and the report (some 1.5 kB)
    fail part way, with an error that carries no file name of its own."""
    import resource

    from xsycon_env.figures import _plt

    _plt()  # matplotlib and its font cache loaded before the limit
    out = tmp_path / {"run": "events.csv", "snapshot": "world.png", "report": "report.md"}[what]
    if what == "report":
        argv, limit = ["report", str(request.getfixturevalue("reference_path")), "--out", str(out)], 512
    elif what == "run":
        argv, limit = ["run", "--events", str(out)], 4096
    else:
        argv, limit = ["snapshot", "--tick", "3", "--out", str(out)], 4096
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a kill
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        code = cli.main(argv)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert err[-1] == f"xsycon {what}: {out}: File too large", err
    assert not out.exists(), "no half file is left (the PNG's is removed by Pillow)"


def test_an_output_that_is_an_input_is_refused_and_the_input_kept(tmp_path, reference_path):
    """`xsycon report runs.csv --out runs.csv` replaced the sweep's rows with the report.
    The same file under another name (a link) is caught too, and nothing is written."""
    runs = tmp_path / "runs.csv"
    runs.write_bytes(reference_path.read_bytes())
    (tmp_path / "link.csv").symlink_to(runs)
    for out in ("runs.csv", "link.csv", "./runs.csv"):
        r = subprocess.run([*CLI, "report", "runs.csv", "--out", out], capture_output=True, text=True, cwd=tmp_path)
        assert r.returncode == 2 and r.stdout == "", (r.returncode, r.stdout[:200])
        assert r.stderr == (
            f"xsycon report: --out {out} is the file given as runs (runs.csv), which this command reads; "
            "expected another file (writing it would destroy the input)\n"
        )
    assert runs.read_bytes() == reference_path.read_bytes()
    # Another file is written as before.
    r = subprocess.run([*CLI, "report", "runs.csv", "--out", "report.md"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "report.md").read_text() + "\n" == r.stdout, r.stderr


@pytest.mark.skipif(os.geteuid() != 0, reason="making a character device takes root (CI runs as root)")
def test_a_device_named_as_the_log_is_written_to_and_kept(tmp_path, capsys):
    """`xsycon run --events /dev/full` used to delete /dev/full: a failed log is removed so
    that no half of it is left, and the device was taken for one. A copy of /dev/full
    (character device 1, 7: every write fails with ENOSPC) stands in for it."""

    full = tmp_path / "full"
    os.mknod(full, 0o666 | stat.S_IFCHR, os.makedev(1, 7))
    code = cli.main(["run", "--set", "max_ticks=300", "--events", str(full)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1] == f"xsycon run: {full}: No space left on device", err
    assert stat.S_ISCHR(os.lstat(full).st_mode), "the device is still there"


# ---- animations (a GIF of 800 frames takes some 20 s to write) ----

FRAMES = [np.full((8, 8, 3), v, dtype=np.uint8) for v in (0, 120, 240)]


def _save_hit_by_ctrl_c(monkeypatch):
    """Pillow's save, with a Ctrl-C arriving part way: after the file is opened."""
    real = Image.Image.save

    def save(self, fp, *args, **kwargs):
        with open(fp, "wb") as f:
            f.write(b"GIF89a half")  # what an interrupted save leaves
        os.kill(os.getpid(), signal.SIGINT)
        real(self, fp, *args, **kwargs)

    monkeypatch.setattr(Image.Image, "save", save)


def test_an_animation_is_written_whole(tmp_path):
    out = write_animation(FRAMES, tmp_path / "a.gif", fps=5)
    with Image.open(out) as im:
        assert im.n_frames == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif"]  # no partial file left


def test_a_ctrl_c_during_the_write_keeps_the_file_it_would_have_replaced(tmp_path, monkeypatch):
    out = tmp_path / "a.gif"
    write_animation(FRAMES[:1], out)
    before = out.read_bytes()
    _save_hit_by_ctrl_c(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        write_animation(FRAMES, out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif"]


def test_a_second_ctrl_c_skips_the_write_of_an_interrupted_render(tmp_path, monkeypatch, capsys):
    """The first Ctrl-C stops the episode (here while its fifth frame is drawn, so four are
    kept), and the frames drawn so far are written; a second one during that write stops
    it, and says so."""
    from xsycon_env import render

    real_annotate, drawn = render.annotate, []

    def annotate(*args):
        drawn.append(1)
        if len(drawn) == 5:
            os.kill(os.getpid(), signal.SIGINT)
        return real_annotate(*args)

    monkeypatch.setattr(render, "annotate", annotate)
    _save_hit_by_ctrl_c(monkeypatch)
    out = tmp_path / "e.gif"
    code = cli.main(["render", "--frames", "500", "--every", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 130, err
    assert "writing the 4 frames drawn so far" in err and "Ctrl-C again to skip the write" in err, err
    assert err.strip().splitlines()[-1] == (
        f"xsycon render: interrupted; the write of the 4 frames was stopped; {out} was not written"
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["folder", "device", "pipe"])
def test_an_animation_name_that_is_not_a_file_is_refused_before_the_episode(kind, tmp_path, capsys, monkeypatch):
    from xsycon_env import render

    out = tmp_path / "e.gif"
    if kind == "folder":
        out.mkdir()
        expected = f"xsycon render: {out}: a folder; expected the animation's file name"
    else:
        if kind == "pipe":
            os.mkfifo(out)
        else:
            out.symlink_to("/dev/null")
        expected = (
            f"xsycon render: {out}: a device or other special file, not a file; expected the animation's file name"
        )
    monkeypatch.setattr(render, "annotate", lambda *a: pytest.fail("an episode was run"))
    code = cli.main(["render", "--frames", "5", "--out", str(out)])
    assert code == 2 and capsys.readouterr().err.strip() == expected


def test_an_act_that_cannot_be_called_is_named_before_the_episode(tmp_path):
    from xsycon_env.render import render_episode

    with pytest.raises(TypeError, match="^act: expected a callable from the observation dict"):
        render_episode(xs.Config(), "greedy", tmp_path / "e.gif")
    assert list(tmp_path.iterdir()) == []

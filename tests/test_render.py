"""An animation is written whole or not at all: a bad name is refused before the episode,
and a Ctrl-C during the write (a GIF of 800 frames takes some 20 s) leaves no half file
and keeps what the name held before."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from PIL import Image

from xsycon_env import cli
from xsycon_env.render import write_animation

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


@pytest.mark.parametrize("kind", ["folder", "device"])
def test_an_animation_name_that_is_not_a_file_is_refused_before_the_episode(kind, tmp_path, capsys, monkeypatch):
    from xsycon_env import render

    out = tmp_path / "e.gif"
    if kind == "folder":
        out.mkdir()
        expected = f"xsycon render: {out}: a folder; expected the animation's file name"
    else:
        out.symlink_to("/dev/null")
        expected = (
            f"xsycon render: {out}: a device or other special file, not a file; expected the animation's file name"
        )
    monkeypatch.setattr(render, "annotate", lambda *a: pytest.fail("an episode was run"))
    code = cli.main(["render", "--frames", "5", "--out", str(out)])
    assert code == 2 and capsys.readouterr().err.strip() == expected

"""Pictures of the world: an RGB frame, a window for render_mode="human", animations."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

#: Pixels per patch of a rendered frame.
CELL_PX = 12
BLOCKED_RGB = (70, 70, 78)
CARRIER_RGB = (80, 220, 255)
DEMAND_NEW_RGB = (255, 40, 40)  # no carrier has touched it yet
DEMAND_BEACON_RGB = (255, 220, 0)  # first contact made: beacon on
WALL_RGB = (59, 79, 122)  # [map] walls
STATION_RGB = (60, 255, 60)  # [battery] charging stations
PLACED_BEACON_RGB = (255, 60, 255)  # [beacons] placed by a person
FAILED_RGB = (255, 90, 90)  # [failures] a failed carrier


def _heat(phi: np.ndarray) -> np.ndarray:
    """phi_de as an RGB heat map (log-scaled so the far, faint gradient stays visible)."""
    from matplotlib import colormaps

    v = np.log1p(np.maximum(phi, 0.0))
    top = max(float(v.max()), 1e-9)
    rgba = colormaps["inferno"](v / top)
    return (rgba[..., :3] * 255).astype(np.uint8)


def frame(world: Any, cell_px: int | None = None) -> np.ndarray:
    """An (H * cell_px, W * cell_px, 3) uint8 picture of a World or Simulation:
    phi_de as heat, blocked cells grey, demands as squares (red before first contact,
    yellow once the beacon is on), carriers as cyan dots; with scenario rules, walls
    (blue-grey), stations (green), placed beacons (magenta) and failed carriers (red).
    North is up. ``cell_px`` defaults to :data:`CELL_PX`, less for a large world so
    that the picture stays about 1,000 pixels wide (1 pixel per patch from 86 x 86 on)."""
    if not all(hasattr(world, a) for a in ("phi_de", "blocked", "scenario")):
        hint = "; for an environment, call its render()" if hasattr(world, "render") else ""
        raise TypeError(f"frame: expected a World or Simulation, got {type(world).__name__}{hint}")
    # Array row 0 is min_pycor (south); image row 0 is the top (north): flip the rows,
    # as to_pixel below does for carriers and demands.
    phi = np.asarray(world.phi_de)[::-1]
    h, w = phi.shape
    if cell_px is None:
        cell_px = max(1, min(CELL_PX, 1024 // max(h, w)))
    img = _heat(phi)
    img[np.asarray(world.blocked)[::-1]] = BLOCKED_RGB
    scen = world.scenario
    if scen["walls"] is not None:
        img[np.asarray(scen["walls"])[::-1]] = WALL_RGB
    img = np.repeat(np.repeat(img, cell_px, axis=0), cell_px, axis=1)
    min_px, min_py = -(w // 2), -(h // 2)

    def to_pixel(x: float, y: float) -> tuple[float, float]:
        # Column from x; row from y, flipped so that +y (north) is up.
        return (x - min_px + 0.5) * cell_px, (h - (y - min_py + 0.5)) * cell_px

    def fill_patch(px: int, py: int, colour: tuple[int, int, int], inset: int) -> None:
        cx, cy = to_pixel(float(px), float(py))
        r = cell_px // 2 - inset
        img[max(int(cy - r), 0) : max(int(cy + r), 0), max(int(cx - r), 0) : max(int(cx + r), 0)] = colour

    for px, py in scen["stations"]:
        fill_patch(px, py, STATION_RGB, max(1, cell_px // 6))
    for px, py, _, active in scen["beacons"]:
        fill_patch(px, py, PLACED_BEACON_RGB if active else BLOCKED_RGB, max(1, cell_px // 4))
    demands = world.demands
    for px, py, beacon in zip(demands["pxcor"], demands["pycor"], demands["beacon"]):
        cx, cy = to_pixel(float(px), float(py))
        r = cell_px // 2
        x0, x1 = int(cx - r), int(cx + r)
        y0, y1 = int(cy - r), int(cy + r)
        colour = DEMAND_BEACON_RGB if beacon else DEMAND_NEW_RGB
        t = max(1, cell_px // 6)
        img[max(y0, 0) : y1, max(x0, 0) : min(x0 + t, img.shape[1])] = colour
        img[max(y0, 0) : y1, max(x1 - t, 0) : x1] = colour
        img[max(y0, 0) : min(y0 + t, img.shape[0]), max(x0, 0) : x1] = colour
        img[max(y1 - t, 0) : y1, max(x0, 0) : x1] = colour
    carriers = np.asarray(world.carriers)
    failed = np.asarray(scen["failed"], dtype=bool)
    if len(carriers) and cell_px <= 3:
        # Small patches: one pixel per carrier, set all at once.
        cols = np.clip(((carriers[:, 0] - min_px + 0.5) * cell_px).astype(int), 0, img.shape[1] - 1)
        rows = np.clip(((h - (carriers[:, 1] - min_py + 0.5)) * cell_px).astype(int), 0, img.shape[0] - 1)
        img[rows, cols] = CARRIER_RGB
        img[rows[failed], cols[failed]] = FAILED_RGB
    elif len(carriers):
        yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
        radius = max(1.5, cell_px * 0.3)
        for (x, y), down in zip(carriers[:, :2], failed):
            cx, cy = to_pixel(float(x), float(y))
            x0, x1 = int(max(cx - radius - 1, 0)), int(min(cx + radius + 2, img.shape[1]))
            y0, y1 = int(max(cy - radius - 1, 0)), int(min(cy + radius + 2, img.shape[0]))
            disc = (xx[y0:y1, x0:x1] - cx) ** 2 + (yy[y0:y1, x0:x1] - cy) ** 2 <= radius**2
            img[y0:y1, x0:x1][disc] = FAILED_RGB if down else CARRIER_RGB
    return img


class Window:
    """A pygame window showing frames (render_mode="human"); needs `pip install xsycon[human]`."""

    def __init__(self, shape: tuple[int, ...], fps: int = 10) -> None:
        try:
            import pygame
        except ImportError as e:
            raise ImportError(
                "render_mode='human' needs pygame, which is an optional extra: pip install 'xsycon[human]'"
            ) from e
        self._pg = pygame
        pygame.init()
        self._screen = pygame.display.set_mode((shape[1], shape[0]))
        pygame.display.set_caption("xsycon_v0")
        self._clock = pygame.time.Clock()
        self._fps = fps

    def show(self, img: np.ndarray) -> None:
        pg = self._pg
        for event in pg.event.get():
            if event.type == pg.QUIT:
                self.close()
                return
        surface = pg.surfarray.make_surface(np.transpose(img, (1, 0, 2)))
        self._screen.blit(surface, (0, 0))
        pg.display.flip()
        self._clock.tick(self._fps)

    def close(self) -> None:
        self._pg.display.quit()


ANIMATION_SUFFIXES = (".gif", ".mp4")


def check_animation_path(path: str | os.PathLike[str]) -> Path:
    """Check, before any frame is drawn, that ``path`` can be written: a .gif, or an
    .mp4 with the ffmpeg program available. Raises ValueError or RuntimeError."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise ValueError(f"{path}: expected a .gif or .mp4 file name")
    if path.is_dir():
        raise ValueError(f"{path}: a folder; expected the animation's file name")
    # The animation is renamed into place when whole (write_animation), which would put
    # a file where a device or a pipe was.
    if path.exists() and not path.is_file():
        raise ValueError(f"{path}: a device or other special file, not a file; expected the animation's file name")
    if suffix == ".mp4":
        from matplotlib import animation

        if not animation.writers.is_available("ffmpeg"):
            raise RuntimeError(
                f"{path}: writing .mp4 needs the ffmpeg program on PATH (apt-get install ffmpeg); or write a .gif"
            )
    return path


def annotate(img: np.ndarray, title: str, tick: int) -> np.ndarray:
    """``img`` with a banner above it: the title, the tick counter and a legend of the
    colours (so that a frame read on its own says what it shows)."""
    from PIL import Image, ImageDraw

    banner_h = 30
    h, w = img.shape[:2]
    canvas = Image.new("RGB", (w, h + banner_h), (20, 20, 24))
    canvas.paste(Image.fromarray(img), (0, banner_h))
    draw = ImageDraw.Draw(canvas)
    draw.text((4, 2), f"{title}   tick {tick}", fill=(235, 235, 235))
    x = 4
    for colour, name in (
        (CARRIER_RGB, "carrier"),
        (DEMAND_NEW_RGB, "demand"),
        (DEMAND_BEACON_RGB, "beacon on"),
        (BLOCKED_RGB, "blocked"),
    ):
        draw.rectangle((x, 17, x + 8, 25), fill=colour, outline=(200, 200, 200))
        draw.text((x + 11, 15), name, fill=(210, 210, 210))
        x += 14 + 7 * len(name)
    draw.text((min(x, w - 90), 15), "heat: phi_de", fill=(210, 210, 210))
    return np.asarray(canvas)


def write_animation(frames: list[np.ndarray], path: str | os.PathLike[str], fps: int = 10) -> Path:
    """Write frames as an animated GIF (Pillow) or, for .mp4, a video (matplotlib + ffmpeg).

    The animation is written beside ``path`` under a hidden name and renamed into place
    when whole: a failed or interrupted write (a GIF of 800 frames takes some 20 s)
    leaves no half file and keeps whatever ``path`` held before."""
    from xsycon_env.files import remove_written

    path = check_animation_path(path)
    if not frames:
        raise ValueError("write_animation: no frames")
    final = Path(os.path.realpath(path))  # a link keeps pointing at the animation
    final.parent.mkdir(parents=True, exist_ok=True)
    # The suffix stays last: it picks the format (Pillow's, ffmpeg's container).
    partial = final.with_name(f".{final.stem}.partial{final.suffix}")
    try:
        _write_frames(frames, partial, fps)
        os.replace(partial, final)
    except BaseException:
        remove_written(partial)
        raise
    return path


def _write_frames(frames: list[np.ndarray], path: Path, fps: int) -> None:
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    else:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib import animation

        h, w = frames[0].shape[:2]
        fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
        ax = fig.add_axes((0, 0, 1, 1))
        ax.axis("off")
        im = ax.imshow(frames[0])
        writer = animation.FFMpegWriter(fps=fps)
        with writer.saving(fig, str(path), dpi=100):
            for f in frames:
                im.set_data(f)
                writer.grab_frame()
        plt.close(fig)


def render_episode(
    config: Any,
    act: Callable[[dict[str, np.ndarray]], dict[str, int]],
    out: str | os.PathLike[str],
    *,
    seed: int = 1,
    max_frames: int = 300,
    every: int = 2,
    fps: int = 15,
    label: str = "episode",
) -> tuple[Path, int, bool]:
    """Run one episode of ``xsycon_v0`` with ``act`` (a callable from the observation
    dict to the action dict, e.g. a baselines policy's ``act_dict``) and write every
    ``every``-th tick (``max_frames`` frames at most) as an animation, each frame titled
    with ``label`` and its tick. Ctrl-C stops the episode and writes the frames drawn so
    far; a Ctrl-C during the write stops it, leaves ``out`` as it was and raises
    ``KeyboardInterrupt`` saying so. Returns (path, frames written, interrupted)."""
    from tqdm.auto import tqdm

    from xsycon_env.progress import advance
    from xsycon_env.xsycon_v0 import parallel_env

    for name, v in (("max_frames", max_frames), ("every", every), ("fps", fps)):
        if not isinstance(v, int) or v < 1:
            raise ValueError(f"{name}: expected a whole number >= 1, got {v!r}")
    if not callable(act):
        raise TypeError(f"act: expected a callable from the observation dict to the action dict, got {act!r}")
    check_animation_path(out)
    env = parallel_env(config, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    frames = [annotate(env.render(), label, 0)]
    # The frames are kept until the episode ends, and a GIF copies them once more: a
    # large world's (a 4096^2 world's frame is 50 MB) are refused up front, not killed.
    from xsycon_env import _core

    count = min(max_frames, int(config.max_ticks) // every + 2)
    h, w = frames[0].shape[:2]
    _core.check_memory(2 * count * frames[0].nbytes, f"{count} frames of {w} x {h} pixels")
    tick, interrupted = 0, False
    with tqdm(total=max_frames, unit="frame", desc=f"render {label}", mininterval=0.5) as bar:
        advance(bar, 1)
        try:
            while env.agents and len(frames) < max_frames:
                obs, _, _, _, _ = env.step(act(obs))
                tick += 1
                if tick % every == 0 or not env.agents:
                    frames.append(annotate(env.render(), label, tick))
                    advance(bar, len(frames))
        except KeyboardInterrupt:
            interrupted = True
    env.close()
    if interrupted:
        print(
            f"render: stopped at tick {tick}; writing the {len(frames)} frames drawn so far to {out} "
            "(Ctrl-C again to skip the write)",
            file=sys.stderr,
            flush=True,
        )
    try:
        return write_animation(frames, out, fps=fps), len(frames), interrupted
    except KeyboardInterrupt:
        kept = "is unchanged" if os.path.lexists(out) else "was not written"
        raise KeyboardInterrupt(f"the write of the {len(frames)} frames was stopped; {out} {kept}") from None

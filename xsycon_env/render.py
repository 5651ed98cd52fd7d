"""Pictures of the world: an RGB frame, a window for render_mode="human", animations."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

#: Pixels per patch of a rendered frame.
CELL_PX = 12
BLOCKED_RGB = (70, 70, 78)
CARRIER_RGB = (80, 220, 255)
DEMAND_NEW_RGB = (255, 40, 40)  # no carrier has touched it yet
DEMAND_BEACON_RGB = (255, 220, 0)  # first contact made: beacon on


def _heat(phi: np.ndarray) -> np.ndarray:
    """phi_de as an RGB heat map (log-scaled so the far, faint gradient stays visible)."""
    from matplotlib import colormaps

    v = np.log1p(np.maximum(phi, 0.0))
    top = max(float(v.max()), 1e-9)
    rgba = colormaps["inferno"](v / top)
    return (rgba[..., :3] * 255).astype(np.uint8)


def frame(world: Any, cell_px: int = CELL_PX) -> np.ndarray:
    """An (H * cell_px, W * cell_px, 3) uint8 picture of a World or Simulation:
    phi_de as heat, blocked cells grey, demands as squares (red before first contact,
    yellow once the beacon is on), carriers as cyan dots. North is up."""
    phi = np.asarray(world.phi_de)
    h, w = phi.shape
    img = _heat(phi)
    img[np.asarray(world.blocked)] = BLOCKED_RGB
    img = np.repeat(np.repeat(img, cell_px, axis=0), cell_px, axis=1)
    min_px, min_py = -(w // 2), -(h // 2)

    def to_pixel(x: float, y: float) -> tuple[float, float]:
        # Column from x; row from y, flipped so that +y (north) is up.
        return (x - min_px + 0.5) * cell_px, (h - (y - min_py + 0.5)) * cell_px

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
    if len(carriers):
        yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
        radius = max(1.5, cell_px * 0.3)
        for x, y in carriers[:, :2]:
            cx, cy = to_pixel(float(x), float(y))
            x0, x1 = int(max(cx - radius - 1, 0)), int(min(cx + radius + 2, img.shape[1]))
            y0, y1 = int(max(cy - radius - 1, 0)), int(min(cy + radius + 2, img.shape[0]))
            disc = (xx[y0:y1, x0:x1] - cx) ** 2 + (yy[y0:y1, x0:x1] - cy) ** 2 <= radius**2
            img[y0:y1, x0:x1][disc] = CARRIER_RGB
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


def write_animation(frames: list[np.ndarray], path: str | os.PathLike[str], fps: int = 10) -> Path:
    """Write frames as an animated GIF (Pillow) or, for .mp4, a video (matplotlib + ffmpeg)."""
    path = Path(path)
    if not frames:
        raise ValueError("write_animation: no frames")
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    elif suffix == ".mp4":
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib import animation

        if not animation.writers.is_available("ffmpeg"):
            raise RuntimeError(
                "writing .mp4 needs the ffmpeg program on PATH (apt-get install ffmpeg); or write a .gif"
            )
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
    else:
        raise ValueError(f"animation path {path}: expected a .gif or .mp4 file")
    return path


def render_episode(
    config: Any,
    policy: str,
    out: str | os.PathLike[str],
    *,
    seed: int = 1,
    max_frames: int = 300,
    every: int = 2,
    fps: int = 15,
) -> Path:
    """Run one episode of ``xsycon_v0`` with ``policy`` (``greedy``, ``random`` or a saved
    model) and write every ``every``-th tick (``max_frames`` frames at most) as an animation."""
    from tqdm.auto import tqdm

    from baselines import make_policy
    from xsycon_env.xsycon_v0 import parallel_env

    pol = make_policy(policy, config, seed=seed)
    observation = getattr(pol, "observation", None)
    if observation is not None:
        config = config.replace(observation=observation)  # a learned model's own inputs
    env = parallel_env(config, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    frames = [env.render()]
    tick = 0
    with tqdm(total=max_frames, unit="frame", desc=f"render {Path(policy).stem}", mininterval=0.5) as bar:
        while env.agents and len(frames) < max_frames:
            obs, _, _, _, _ = env.step(pol.act_dict(obs))
            tick += 1
            if tick % every == 0:
                frames.append(env.render())
                bar.update(1)
    env.close()
    return write_animation(frames, out, fps=fps)

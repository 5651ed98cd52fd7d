"""Ticks per second of one run of a config with the built-in controller, after a warm-up:
to time a large world (a map, wind, a scenario) through the installed build, and to
compare two builds run one after the other (docs/benchmarks.md, "Every face").

    python tools/config_ticks.py configs/scale/city_1032.toml [--ticks 200] [--warmup 20]
    python tools/config_ticks.py configs/scale/city_1032.toml --tile   # map.rows tiled here
    python tools/config_ticks.py configs/scale/city_1032.toml --set wind.speed=0.1

Prints "N ticks/s". `--tile` writes the repeated grid into map.rows itself instead of
asking for map.repeat: the same world, for a build from before map.repeat.
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path

import xsycon_env as xs
from xsycon_env.config import parse_set


def tiled(path: Path, overrides: dict) -> xs.Config:
    """The config file at `path` (a `[map]` with `file` and `repeat`, no `base`) with its
    grid repeated over the world into map.rows here, as map.repeat does: the same world
    for a build from before map.repeat, which refuses the key; then `overrides`."""
    table = tomllib.loads(path.read_text())
    m = table.get("map", {})
    if not (m.get("repeat") and m.get("file")):
        raise ValueError(f"{path}: --tile expects a [map] with file and repeat = true")
    del m["repeat"]
    lines = (path.parent / m.pop("file")).read_text().splitlines()
    grid = [line.rstrip() for line in lines if line.strip() and not line.startswith(";")]
    w, h = table["world_width"], table["world_height"]
    rows = [(row * (w // len(row) + 1))[:w] for row in grid]
    m["rows"] = [rows[r % len(rows)] for r in range(h)]
    cfg = xs.Config(**table)
    return cfg.replace(**overrides) if overrides else cfg


def count(minimum: int):
    """An argparse type: a whole number of at least `minimum`."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, got {text!r}")
        return value

    return parse


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config")
    p.add_argument("--ticks", type=count(1), default=200)
    p.add_argument("--warmup", type=count(0), default=20)
    p.add_argument("--seed", type=count(0), default=1)
    p.add_argument("--tile", action="store_true", help="repeat the map's grid into map.rows here")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one config key (repeatable)")
    args = p.parse_args()
    try:
        overrides = parse_set(args.set)
        cfg = tiled(Path(args.config), overrides) if args.tile else xs.load_config(args.config, **overrides)
        sim = xs.Simulation(cfg, args.seed)
        sim.step(args.warmup)
        t = time.perf_counter()
        sim.step(args.ticks)
    except KeyboardInterrupt:
        print("config_ticks: interrupted", file=sys.stderr)
        sys.exit(130)
    except (OSError, ValueError, TypeError, KeyError) as e:
        p.exit(2, f"config_ticks: {e}\n")
    print(f"{args.ticks / (time.perf_counter() - t):.1f} ticks/s")


if __name__ == "__main__":
    main()

"""Write the maps shipped in xsycon_env/configs/maps/ (deterministic; run from the repo root).

    python tools/make_maps.py

building.txt  33 x 33: a floor of a building: outer walls, a cross of corridors,
              eight rooms with doors onto the corridors.
rubble.txt    33 x 33: a collapsed block: irregular rubble piles and fallen walls on a torus.
city.txt      129 x 129: a district of city blocks with streets, courtyards, rubble and
              four charging depots (S), for the `large` scenario.
"""

from __future__ import annotations

import random
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "xsycon_env" / "configs" / "maps"


def blank(w: int, h: int, ch: str = ".") -> list[list[str]]:
    return [[ch] * w for _ in range(h)]


def rect(g, x0, y0, x1, y1, ch="#"):
    for y in range(y0, y1 + 1):
        for x in range(x0, x1 + 1):
            g[y][x] = ch


def outline(g, x0, y0, x1, y1):
    for x in range(x0, x1 + 1):
        g[y0][x] = g[y1][x] = "#"
    for y in range(y0, y1 + 1):
        g[y][x0] = g[y][x1] = "#"


def building() -> list[list[str]]:
    n = 33
    g = blank(n, n)
    outline(g, 0, 0, n - 1, n - 1)
    # Corridors: rows 15-17 and columns 15-17 stay free; rooms fill the quadrants.
    for x0, x1 in [(0, 14), (18, n - 1)]:
        for y0, y1 in [(0, 14), (18, n - 1)]:
            outline(g, x0, y0, x1, y1)
            # Split each quadrant into two rooms with a wall, with a door in it.
            mid = (x0 + x1) // 2
            for y in range(y0, y1 + 1):
                g[y][mid] = "#"
            g[(y0 + y1) // 2][mid] = "."
            # Doors onto the corridors: one per room, on the corridor side.
            door_y = y1 if y0 == 0 else y0
            g[door_y][(x0 + mid) // 2] = "."
            g[door_y][(mid + x1) // 2] = "."
            door_x = x1 if x0 == 0 else x0
            g[(y0 + y1) // 2 + (2 if y0 == 0 else -2)][door_x] = "."
    # The two ends of each corridor open to the outside (exits).
    for k in (15, 16, 17):
        g[k][0] = g[k][n - 1] = g[0][k] = g[n - 1][k] = "."
    g[16][16] = "S"
    return g


def rubble(seed: int = 7) -> list[list[str]]:
    n = 33
    rng = random.Random(seed)
    g = blank(n, n)
    # Piles: random blobs.
    for _ in range(14):
        cx, cy, r = rng.randrange(n), rng.randrange(n), rng.uniform(1.0, 2.6)
        for y in range(n):
            for x in range(n):
                dx = min(abs(x - cx), n - abs(x - cx))
                dy = min(abs(y - cy), n - abs(y - cy))
                if dx * dx + dy * dy <= r * r * rng.uniform(0.6, 1.3):
                    g[y][x] = "#"
    # Fallen walls: straight segments.
    for _ in range(6):
        x, y = rng.randrange(n), rng.randrange(n)
        horizontal = rng.random() < 0.5
        for k in range(rng.randrange(4, 9)):
            g[(y + (0 if horizontal else k)) % n][(x + (k if horizontal else 0)) % n] = "#"
    return g


def city(seed: int = 11) -> list[list[str]]:
    n = 129
    rng = random.Random(seed)
    g = blank(n, n)
    block, street = 14, 4
    for by in range(0, n, block + street):
        for bx in range(0, n, block + street):
            x0, y0 = bx + street, by + street
            x1, y1 = min(x0 + block - 1, n - 1), min(y0 + block - 1, n - 1)
            if x0 >= n or y0 >= n:
                continue
            if rng.random() < 0.15:
                continue  # a square: no building
            outline(g, x0, y0, x1, y1)
            # A courtyard reached by a gate, sometimes collapsed into rubble.
            g[y0][(x0 + x1) // 2] = "."
            g[(y0 + y1) // 2][x1] = "."
            if rng.random() < 0.35:
                for _ in range(12):
                    g[rng.randint(y0 + 1, y1 - 1)][rng.randint(x0 + 1, x1 - 1)] = "#"
    # Rubble across the streets.
    for _ in range(60):
        x, y = rng.randrange(n), rng.randrange(n)
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                if rng.random() < 0.5:
                    g[(y + dy) % n][(x + dx) % n] = "#"
    for x, y in [(1, 1), (n // 2 - 7, n // 2 - 7), (n - 3, 1), (1, n - 3)]:
        g[y][x] = "S"
    return g


def write(name: str, g: list[list[str]], comment: str) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    text = "".join(f"; {line}\n" for line in comment.splitlines()) + "".join("".join(r) + "\n" for r in g)
    (OUT / name).write_text(text)
    walls = sum(r.count("#") for r in g)
    print(f"{name}: {len(g[0])} x {len(g)}, {walls} walls ({walls / (len(g) * len(g[0])):.0%})")


if __name__ == "__main__":
    legend = "`#` wall, `.` free, `S` charging station; the top row is the north edge (largest pycor)."
    write("building.txt", building(), f"A building floor: rooms, doors, corridors (tools/make_maps.py).\n{legend}")
    write("rubble.txt", rubble(), f"A rubble field: piles and fallen walls (tools/make_maps.py).\n{legend}")
    write(
        "city.txt",
        city(),
        f"A city district, 129 x 129: blocks, streets, rubble, depots (tools/make_maps.py).\n{legend}",
    )

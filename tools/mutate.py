"""Mutation check: break one rule at a time and show that the fast test set fails.

Each mutation replaces one exact piece of the Rust core (it must occur exactly once),
runs the core's tests (`cargo test -p xsycon-core`, the part of the fast set that
checks the rules), records whether they failed, and restores the file. A mutation the
tests do not catch ("SURVIVED") is a gap in the suite.

    python tools/mutate.py            # all mutations, a table at the end
    python tools/mutate.py beacon     # only those whose name contains "beacon"
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "rust" / "xsycon-core" / "src"

#: (name, file, original text, mutated text)
MUTATIONS = [
    (
        "service radius < instead of <=",
        "fleet.rs",
        "torus.distance_sq(x, y, c.x, c.y) <= r2 && f(j)",
        "torus.distance_sq(x, y, c.x, c.y) < r2 && f(j)",
    ),
    ("beacon never set", "demands.rs", "d.beacon = true;", "d.beacon = false;"),
    (
        "one diffusion neighbour row dropped (moore8)",
        "fields.rs",
        "let combine = |c: f64, up: f64, mid: f64, down: f64| keep * c + share * (up + mid + down);",
        "let combine = |c: f64, up: f64, mid: f64, down: f64| keep * c + share * (up + mid + 0.0 * down);",
    ),
    (
        "reward sign of the miss term flipped",
        "env.rs",
        "            - miss_share\n",
        "            + miss_share\n",
    ),
    ("action East moves west", "fleet.rs", "2 => Action::East,", "2 => Action::West,"),
    (
        "hazard penalty sign flipped",
        "fleet.rs",
        "cx.phi_de[q] - kappa * cx.phi_hz[q]",
        "cx.phi_de[q] + kappa * cx.phi_hz[q]",
    ),
    (
        "urgency not clamped",
        "demands.rs",
        "d.urgency = (d.urgency + cfg.u_growth).min(cfg.u_max);",
        "d.urgency += cfg.u_growth;",
    ),
    (
        "miss cutoff off by one",
        "demands.rs",
        "ticks as i64 - d.t_create as i64 > cfg.miss_cutoff as i64",
        "ticks as i64 - d.t_create as i64 >= cfg.miss_cutoff as i64",
    ),
]


def run_tests() -> tuple[bool, float]:
    t0 = time.monotonic()
    r = subprocess.run(
        ["cargo", "test", "-q", "-p", "xsycon-core"], cwd=ROOT, capture_output=True, text=True, timeout=1200
    )
    return r.returncode == 0, time.monotonic() - t0


def main(argv: list[str]) -> int:
    chosen = [m for m in MUTATIONS if not argv or any(a in m[0] for a in argv)]
    ok, _ = run_tests()
    if not ok:
        print("the unmutated tests fail; fix them first", file=sys.stderr)
        return 2
    results = []
    for name, file, original, mutated in chosen:
        path = CORE / file
        text = path.read_text()
        if text.count(original) != 1:
            print(f"{name}: the original text occurs {text.count(original)} times in {file}", file=sys.stderr)
            return 2
        path.write_text(text.replace(original, mutated))
        try:
            passed, seconds = run_tests()
        finally:
            path.write_text(text)
        verdict = "SURVIVED" if passed else "caught"
        results.append((name, verdict, seconds))
        print(f"{verdict:8}  {name} ({seconds:.0f} s)", flush=True)
    print("\n| mutation | fast set |\n|---|---|")
    for name, verdict, _ in results:
        print(f"| {name} | {verdict} |")
    return 1 if any(v == "SURVIVED" for _, v, _ in results) else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

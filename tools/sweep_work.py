"""The paper sweep's work against an older commit, counted rather than timed.

    python tools/sweep_work.py [--base 436fd1c] [--seeds 2]

On a shared host the wall time of the same sweep can move by half within an hour, so a
speed target measured as a ratio of two timings scatters. This counts what does not
depend on the host: the instructions and the mispredicted branches (valgrind's
cachegrind with its branch model, one job) of `examples/sweep_timing.rs` built at
`--base` (in a temporary git worktree, with this checkout's copy of the driver) and
here, over a slice of the paper's grid (C = 10, 25, 50, 100 at p_new_de 0.03, hazard
0.15, kappa 1.2, `--seeds` seeds each; about a minute a commit under valgrind after the
builds). It checks that both CSVs are byte-identical and prints both counts, their
ratios and a cycle estimate (2 instructions a cycle, 20 cycles a mispredicted branch:
a model, not a timing). valgrind runs the AVX2 kernels, not AVX-512, and its branch
model is a simple one that moves with the code's layout (inlining one function changed
it by 70%): trust large differences in it, not small ones.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DRIVER = Path("rust/xsycon-core/examples/sweep_timing.rs")
SPEC = """[sweep]
base = "{paper}"
seeds = {seeds}
seed_start = 1
[sweep.grid]
num_carriers = [10, 25, 50, 100]
p_new_de = [0.03]
hazard = [0.15]
kappa = [1.2]
"""
COUNTS = {"instructions": re.compile(r"I\s+refs:\s+([\d,]+)"), "mispredicts": re.compile(r"Mispredicts:\s+([\d,]+)")}


def run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)


def build(tree: Path) -> Path:
    """The sweep driver built in release mode in `tree`."""
    r = run(["cargo", "build", "--release", "--quiet", "--example", "sweep_timing"], tree)
    if r.returncode != 0:
        sys.exit(f"sweep_work: cargo build failed in {tree}:\n{r.stderr.strip()}")
    return tree / "target/release/examples/sweep_timing"


def count(driver: Path, tree: Path, seeds: int, out: Path) -> dict[str, int]:
    """Cachegrind's counts for the grid slice run by `driver` against `tree`'s configs."""
    spec = out.with_suffix(".toml")
    spec.write_text(SPEC.format(paper=tree / "configs/paper.toml", seeds=seeds))
    r = run(
        [
            "valgrind",
            "--tool=cachegrind",
            "--cache-sim=no",
            "--branch-sim=yes",
            "--cachegrind-out-file=/dev/null",
            str(driver),
            str(spec),
            str(out),
            "1",
        ],
        tree,
    )
    if r.returncode != 0:
        sys.exit(f"sweep_work: the sweep under valgrind failed:\n{r.stderr.strip()[-2000:]}")
    found = {k: rx.search(r.stderr) for k, rx in COUNTS.items()}
    if not all(found.values()):
        sys.exit("sweep_work: valgrind printed no instruction or branch counts")
    return {k: int(m.group(1).replace(",", "")) for k, m in found.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", default="436fd1c", help="the commit to compare with (default 436fd1c)")
    p.add_argument("--seeds", type=int, default=2, help="seeds per setting (default 2)")
    args = p.parse_args()
    if args.seeds < 1:
        p.error(f"--seeds {args.seeds}: expected a whole number of seeds, at least 1")
    if shutil.which("valgrind") is None:
        sys.exit("sweep_work: valgrind not found (Debian: apt-get install valgrind)")
    if run(["git", "rev-parse", "--verify", "--quiet", f"{args.base}^{{commit}}"], ROOT).returncode != 0:
        sys.exit(f"sweep_work: --base {args.base}: not a commit of this repository")
    work = Path(tempfile.mkdtemp(prefix="xsycon-sweep-work-"))
    base_tree = work / "base"
    try:
        r = run(["git", "worktree", "add", "--detach", "--quiet", str(base_tree), args.base], ROOT)
        if r.returncode != 0:
            sys.exit(f"sweep_work: git worktree add failed: {r.stderr.strip()}")
        shutil.copy(ROOT / DRIVER, base_tree / DRIVER)
        print(f"building the sweep driver at {args.base} and here ...", file=sys.stderr, flush=True)
        drivers = {args.base: (build(base_tree), base_tree), "this checkout": (build(ROOT), ROOT)}
        counts, csvs = {}, []
        for name, (driver, tree) in drivers.items():
            print(f"counting {name} under valgrind ...", file=sys.stderr, flush=True)
            csvs.append(work / f"{len(csvs)}.csv")
            counts[name] = count(driver, tree, args.seeds, csvs[-1])
        same = csvs[0].read_bytes() == csvs[1].read_bytes()
        (old, new) = counts.values()
        print(f"{'':>16} {args.base:>16} {'this checkout':>16} {'ratio':>7}")
        for k in COUNTS:
            print(f"{k:>16} {old[k]:>16,} {new[k]:>16,} {new[k] / old[k]:>6.3f}x")
        cycles = [c["instructions"] / 2 + 20 * c["mispredicts"] for c in (old, new)]
        print(f"{'cycles (model)':>16} {cycles[0]:>16,.0f} {cycles[1]:>16,.0f} {cycles[1] / cycles[0]:>6.3f}x")
        print("CSVs byte-identical" if same else "CSVs DIFFER: the two commits' runs are not the same")
        if not same:
            sys.exit(1)
    except KeyboardInterrupt:
        sys.exit("sweep_work: interrupted")
    finally:
        run(["git", "worktree", "remove", "--force", str(base_tree)], ROOT)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()

"""Throughput benchmarks that print their numbers (``xsycon bench``); see docs/benchmarks.md.

Each figure is the best of several short trials (the machine is shared; interference
only slows a trial down) and comes with a baseline measured in the same run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np


def best_rate(fn: Callable[[], int], seconds: float = 1.0, trials: int = 3) -> float:
    """Best over ``trials`` of (units done by repeated ``fn()``) / elapsed, ``seconds`` each."""
    best = 0.0
    for _ in range(trials):
        done, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            done += fn()
        best = max(best, done / (time.perf_counter() - t0))
    return best


def parallel_env_rate(num_carriers: int = 25) -> tuple[float, float]:
    """Agent-steps/s of the ParallelEnv dict API with random actions, and of the raw
    World.step under it (the same work without the dicts)."""
    import xsycon_env as xs

    env = xs.parallel_env(num_carriers=num_carriers, de_quota=0, max_ticks=10**9)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    table = rng.integers(0, 7, size=(256, num_carriers))
    dicts = [{a: int(x) for a, x in zip(env.possible_agents, row)} for row in table]
    k = [0]

    def dict_step() -> int:
        env.step(dicts[k[0] % 256])
        k[0] += 1
        return num_carriers

    world = xs._core.World(env.config, 0)
    obs = np.zeros((num_carriers, env.config.observation_size), np.float32)
    rew = np.zeros(num_carriers, np.float32)
    world.reset(obs)
    acts = table.astype(np.int64)

    def raw_step() -> int:
        world.step(acts[k[0] % 256], obs, rew)
        k[0] += 1
        return num_carriers

    return best_rate(dict_step), best_rate(raw_step)


def mpe2_simple_spread_rate(num_agents: int = 25) -> float | None:
    """Agent-steps/s of MPE2's simple_spread (parallel API, random actions), if installed."""
    try:
        from mpe2 import simple_spread_v3
    except ImportError:
        return None
    env = simple_spread_v3.parallel_env(N=num_agents, max_cycles=10**9)
    env.reset(seed=0)
    spaces = {a: env.action_space(a) for a in env.agents}
    for i, s in enumerate(spaces.values()):
        s.seed(i)

    def step() -> int:
        env.step({a: s.sample() for a, s in spaces.items()})
        return num_agents

    return best_rate(step, seconds=1.0, trials=2)


def vec_env_rate(num_worlds: int, num_carriers: int = 25, threads: int = 0, **overrides: Any) -> float:
    """Agent-steps/s of the VecEnv driven from Python with random actions."""
    from xsycon_env.vector import VecEnv

    v = VecEnv(num_worlds=num_worlds, num_carriers=num_carriers, threads=threads, **overrides)
    v.reset()
    table = np.random.default_rng(0).integers(0, 7, size=(16, v.num_agents)).astype(np.int64)
    k = [0]

    def step() -> int:
        v.step(table[k[0] % 16])
        k[0] += 1
        return v.num_agents

    return best_rate(step)


def vec_env_turn_rate(num_worlds: int, num_carriers: int = 25) -> float:
    """Agent-steps/s of the VecEnv in the sequential mode: one call per carrier turn on
    the batch of worlds (random actions), counted as agent-steps like the simultaneous mode."""
    import numpy as np

    import xsycon_env as xs

    cfg = xs.load_config(num_carriers=num_carriers, de_quota=0, max_ticks=10**9, env={"turns": "sequential"})
    venv = xs.VecEnv(cfg, num_worlds=num_worlds, seed=0)
    venv.reset_turns()
    rng = np.random.default_rng(0)
    actions = [rng.integers(0, 7, num_worlds) for _ in range(64)]
    k = [0]

    def step() -> int:
        for _ in range(num_carriers):
            venv.step_turn(actions[k[0] % 64])
            k[0] += 1
        return num_worlds * num_carriers

    return best_rate(step, seconds=1.0, trials=3)


def main(which: list[str] | None = None) -> None:
    which = which or ["env", "vec"]
    if "env" in which:
        d, raw = parallel_env_rate()
        print("ParallelEnv, C = 25, random actions (agent-steps/s)")
        print(f"  dict API            {d:>12,.0f}")
        print(f"  raw World.step      {raw:>12,.0f}   (dict API = {d / raw:.2f}x of it)")
        m = mpe2_simple_spread_rate()
        if m is not None:
            print(f"  MPE2 simple_spread  {m:>12,.0f}   (dict API = {d / m:.0f}x of it, 25 agents, same run)")
    if "vec" in which:
        print("VecEnv from Python, C = 25, random actions (agent-steps/s)")
        base = None
        for n in (1, 16, 64, 256):
            r = vec_env_rate(n)
            base = base or r
            print(f"  N = {n:3d}  {r:>12,.0f}   ({r / base:.1f}x of N = 1)")
        # A large world (the scale issue's check): 257 x 257, 1,600 carriers (the paper's
        # carriers per patch), arrivals and active demands scaled with the area, 4 worlds,
        # against the paper's world with the same 6,400 agents in all, in the same run.
        area = 257**2 / 33**2
        big = dict(world_width=257, world_height=257, p_new_de=min(1.0, 0.03 * area), max_active_des=round(30 * area))
        large = vec_env_rate(4, 1600, **big)
        small = vec_env_rate(256, 25)
        print("VecEnv, large worlds (agent-steps/s)")
        ratio = f"{large / small:.2f}x of 33^2, C = 25, N = 256: {small:,.0f}"
        print(f"  257^2, C = 1600, N = 4   {large:>12,.0f}   ({ratio})")
        print("VecEnv, sequential turns (one call per carrier turn), C = 25, random actions (agent-steps/s)")
        for n in (1, 16, 64, 256):
            t = vec_env_turn_rate(n)
            print(f"  N = {n:3d}  {t:>12,.0f}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])

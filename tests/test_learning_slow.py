"""The learning and parity claims of docs/results.md and docs/fidelity.md, re-measured.
Slow (minutes): not in the CI set; run with `python -m pytest -m slow`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import xsycon_env as xs
from baselines.evaluate import run_episodes
from xsycon_env.stats import mean_ci

pytestmark = pytest.mark.slow
MODEL = Path(__file__).resolve().parents[1] / "results" / "ppo_baseline_40M" / "model.zip"


def paired(a: list[dict], b: list[dict], metric: str) -> tuple[float, float]:
    assert [r["seed"] for r in a] == [r["seed"] for r in b], "the same seeded episodes"
    return mean_ci([x[metric] - y[metric] for x, y in zip(a, b)])


def test_committed_model_beats_greedy_on_fresh_seeds():
    # Seeds 50,000+ were never used in training (seed 0 chain) or in docs/results.md (1,000+).
    cfg = xs.load_config(xs.config_path("baseline.toml"))
    ppo = run_episodes(cfg, str(MODEL), 20, 50_000, progress=False)
    greedy = run_episodes(cfg, "greedy", 20, 50_000, progress=False)
    diff, half = paired(ppo, greedy, "mean_latency")
    # The whole 95% CI of the paired difference below 0: the claim "faster than greedy".
    assert diff + half < 0, (diff, half)
    miss, miss_half = paired(ppo, greedy, "miss_rate")
    assert miss + miss_half <= 0.01, (miss, miss_half)  # and no more misses (1 point of slack)


def test_short_ppo_training_beats_random(tmp_path):
    from baselines.train import train

    cfg = tmp_path / "t.toml"
    cfg.write_text(
        f'[env]\nbase = "{xs.config_path("paper.toml")}"\nhazard = 0.15\nkappa = 1.2\nmax_ticks = 1000\n'
        '[env.observation]\nscale = "normalized"\n[vec]\nnum_worlds = 8\nthreads = 2\n'
        "[ppo]\nn_steps = 64\nbatch_size = 3200\nn_epochs = 4\ngamma = 0.995\nent_coef = 0.01\nnet_arch = [64, 64]\n"
        "[train]\ntotal_timesteps = 3_000_000\nseed = 0\n"
    )
    model = train(cfg, out_dir=tmp_path / "run")
    env = xs.Config.from_toml((tmp_path / "run" / "env.toml").read_text())
    ppo = run_episodes(env, str(model), 16, 60_000, progress=False)
    rnd = run_episodes(env, "random", 16, 60_000, progress=False)
    diff, half = paired(ppo, rnd, "mean_latency")
    # Derived, not guessed: the claim is "better than random"; the test asks for the whole
    # 95% CI of the paired difference in time in system below zero.
    assert diff + half < 0, (diff, half)


def test_greedy_through_the_env_matches_the_builtin_controller_at_kappa_1_2():
    from baselines.parity import parity

    rows = parity(seeds=30, seed=1, kappas=(1.2,), turns=("simultaneous",))
    # 6 metrics at |t| < 3: each passes by chance with p > 0.99 if the two are the same
    # process; docs/fidelity.md measured no difference at kappa 1.2.
    bad = [r for r in rows if not np.isfinite(r["t"]) or abs(r["t"]) >= 3]
    assert not bad, bad


def test_greedy_in_the_papers_turn_order_is_the_published_controller_at_every_kappa():
    from baselines.parity import KAPPAS, parity

    rows = parity(seeds=30, seed=1, kappas=KAPPAS, turns=("sequential",))
    # 4 kappas x 6 metrics at |t| < 3 (30 + 30 runs each): for one process the chance
    # that any of the 24 exceeds 3 is about 24 x 0.005 = 0.1 at worst (the metrics are
    # correlated, so less); a real difference such as the simultaneous mode's at kappa
    # 0.5 (t = -3.8 on time in system) fails it.
    bad = [r for r in rows if not np.isfinite(r["t"]) or abs(r["t"]) >= 3]
    assert not bad, bad

"""The sequential mode: the paper's turn order through the AEC env and the VecEnv."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, seed_test

import xsycon_env as xs
from xsycon_env.xsycon_aec import XSyconAECEnv

SHORT = {"max_ticks": 40, "num_carriers": 6}


def test_pettingzoo_api_and_seed_tests():
    api_test(xs.env(turns="sequential", **SHORT), num_cycles=300)
    seed_test(lambda: xs.env(turns="sequential", **SHORT), num_cycles=200)


def test_factories_choose_the_mode():
    assert isinstance(xs.raw_env(turns="sequential"), XSyconAECEnv)
    assert isinstance(xs.raw_env(env={"turns": "sequential"}), XSyconAECEnv)
    assert not isinstance(xs.raw_env(), XSyconAECEnv)
    with pytest.raises(ValueError, match="AEC env"):
        xs.parallel_env(env={"turns": "sequential"})


def test_each_carrier_observes_the_world_at_its_turn():
    env = xs.env(turns="sequential", num_carriers=25, max_ticks=30)
    env.reset(seed=4)
    before = {a: env.observe(a) for a in env.agents}
    moved_seen = 0
    for _ in range(len(env.agents)):
        agent = env.agent_selection
        now = env.observe(agent)
        # Carrier counts around an agent can change only through earlier agents' moves.
        moved_seen += int(not np.array_equal(now[3::4][:5], before[agent][3::4][:5]))
        env.step(1)
    assert moved_seen > 0, "some carrier saw an earlier carrier's move within the tick"
    assert env.world.ticks == 1


def test_rewards_arrive_at_the_ticks_last_turn():
    env = xs.env(turns="sequential", **SHORT)
    env.reset(seed=2)
    c = len(env.agents)
    for turn in range(3 * c):
        env.step(1)
        if (turn + 1) % c:
            assert set(env.rewards.values()) == {0}, turn
    # Right after a tick's last turn every carrier has acted once since its reward was
    # reset, so last() at the next carrier's turn gives exactly its reward for that tick.
    _, cumulative, *_ = env.last()
    assert cumulative == pytest.approx(env.rewards[env.agent_selection])
    assert any(v != 0 for v in env.rewards.values()), "the energy cost makes some reward non-zero"


def test_vecenv_turns_equal_aec_envs():
    cfg = xs.load_config(**SHORT, env={"turns": "sequential"})
    venv = xs.VecEnv(cfg, num_worlds=3, seed=10)
    obs = venv.reset_turns().copy()
    envs = [xs.env(cfg) for _ in range(3)]
    for i, e in enumerate(envs):
        e.reset(seed=10 + i)
    rng = np.random.default_rng(0)
    for _ in range(6 * 30):
        for i, e in enumerate(envs):
            assert e.agent_selection == f"carrier_{venv.acting[i]}"
            np.testing.assert_array_equal(e.observe(e.agent_selection), obs[i])
        a = rng.integers(0, 7, 3)
        obs, rewards, *_, tick_done = venv.step_turn(a)
        obs = obs.copy()
        for i, e in enumerate(envs):
            e.step(int(a[i]))
            if tick_done:
                got = rewards[i * 6 : (i + 1) * 6]
                np.testing.assert_allclose(got, [e.rewards[f"carrier_{k}"] for k in range(6)])


def test_greedy_in_turns_finishes_episodes_through_eval(tmp_path):
    from baselines.evaluate import run_episodes

    cfg = xs.load_config(max_ticks=200)
    rows = run_episodes(cfg, "greedy", 3, 5, progress=False, turns="sequential")
    assert len(rows) == 3 and all(r["ticks"] == 200 for r in rows)
    assert all(r["spawned"] > 0 and r["served"] > 0 for r in rows), "greedy serves in the paper's turn order"


def test_whole_tick_faces_refuse_the_sequential_mode():
    from xsycon_env.sb3 import XSyconVecEnv

    venv = xs.VecEnv(num_worlds=2, env={"turns": "sequential"})
    venv.reset_turns()
    with pytest.raises(RuntimeError, match="step_turn"):
        venv.step(np.zeros(venv.num_agents, dtype=np.int64))
    with pytest.raises(ValueError, match="SB3 face"):
        XSyconVecEnv(num_worlds=2, env={"turns": "sequential"})

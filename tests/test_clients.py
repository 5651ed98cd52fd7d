"""What client libraries expect: PettingZoo's conventions and tests, a single-agent
Gymnasium view (Gymnasium's and SB3's env checkers), SB3's wrapper queries."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import max_cycles_test
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

import xsycon_env as xs
from xsycon_env.xsycon_aec import XSyconAECEnv


def test_raw_env_is_bare_and_env_adds_the_standard_wrappers():
    assert isinstance(xs.raw_env(), parallel_to_aec_wrapper)
    assert isinstance(xs.raw_env(turns="sequential"), XSyconAECEnv)
    for turns in ("simultaneous", "sequential"):
        e = xs.env(turns=turns)
        assert isinstance(e, wrappers.OrderEnforcingWrapper)
        assert isinstance(e.env, wrappers.AssertOutOfBoundsWrapper)
        e.reset(seed=1)
        agent = e.agent_selection
        # Refused at its own step, with the agent and the space named (the simultaneous
        # mode applies the actions only once all agents gave one).
        with pytest.raises(
            ValueError, match=rf"^action of '{agent}' \(the agent_selection\): action 7 is not an integer from 0 to 6"
        ):
            e.step(7)
        with pytest.raises(TypeError, match=rf"{agent}.*got 1.5"):
            e.step(1.5)
        with pytest.raises(TypeError, match=rf"{agent}.*got None"):
            e.step(None)  # None only for an agent that is done
        e.step(np.int64(0))  # still usable: the refused actions changed nothing
        assert e.agent_selection != agent


def test_max_cycles_is_pettingzoos_name_for_max_ticks():
    max_cycles_test(xs)
    assert xs.parallel_env(max_cycles=7).config.max_ticks == 7
    with pytest.raises(ValueError, match="max_cycles"):
        xs.parallel_env(max_cycles=0)
    with pytest.raises(ValueError, match="one of them"):
        xs.parallel_env(max_cycles=5, max_ticks=6)


def test_render_accepts_a_mode_argument():
    env = xs.parallel_env(render_mode="rgb_array", max_cycles=5)
    env.reset(seed=1)
    assert env.render("rgb_array").ndim == 3  # RLlib's call


def test_sb3_vecenv_says_it_reports_what_a_monitor_would():
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    from xsycon_env.sb3 import XSyconVecEnv

    venv = XSyconVecEnv(num_worlds=1, num_carriers=4, max_ticks=30, seed=0)
    assert venv.env_is_wrapped(Monitor) == [True] * 4 and venv.env_is_wrapped(gymnasium.Wrapper) == [False] * 4
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=32, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "not wrapped with a Monitor" warning
        mean, _ = evaluate_policy(model, venv, n_eval_episodes=4)
    assert np.isfinite(mean)


def test_single_agent_env_passes_gymnasiums_and_sb3s_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make("xsycon/Carrier-v0", max_ticks=50, num_carriers=5)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(xs.single_agent_env(max_ticks=50, num_carriers=5), warn=True)


def test_single_agent_env_episode_and_teammates():
    env = xs.single_agent_env(max_ticks=60, num_carriers=5, agent=2)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (21,) and env.observation_space.contains(obs)
    done, steps = False, 0
    while not done:
        obs, r, terminated, truncated, info = env.step(0)  # the learner stays put
        steps += 1
        done = terminated or truncated
    assert steps == 60 and "metrics" in info
    energy = np.asarray(env.world.carriers)[:, 3]
    assert energy[2] == 0 and (np.delete(energy, 2) > 0).all(), "greedy teammates move, the learner did not"
    # A callable for the teammates: all stay, so only the learner's moves count.
    env = xs.single_agent_env(max_ticks=20, num_carriers=5, others=lambda o: np.zeros(len(o), np.int64))
    env.reset(seed=1)
    for _ in range(20):
        env.step(1)
    energy = np.asarray(env.world.carriers)[:, 3]
    assert (energy[1:] == 0).all() and energy[0] > 0
    with pytest.raises(ValueError, match="agent"):
        xs.single_agent_env(agent=25)
    with pytest.raises(ValueError, match="action"):
        env.step(9)


def test_same_seed_same_single_agent_episode():
    a, b = xs.single_agent_env(max_ticks=40), xs.single_agent_env(max_ticks=40)
    oa, _ = a.reset(seed=9)
    ob, _ = b.reset(seed=9)
    np.testing.assert_array_equal(oa, ob)
    for k in range(40):
        ra, rb = a.step(k % 7), b.step(k % 7)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1:4] == rb[1:4]


@pytest.mark.slow
def test_ppo_learns_on_the_single_agent_env():
    from stable_baselines3 import PPO

    from xsycon_env.stats import mean_ci

    # A small swarm (4 greedy teammates) so that the learner meets demands often enough
    # to learn from its own work and completion rewards (miss penalties, shared by all,
    # carry no signal for one carrier and are switched off).
    kwargs = {"num_carriers": 5, "max_ticks": 400, "observation": {"scale": "normalized"}, "reward": {"miss": 0.0}}

    def episode_return(act, seed):
        env = xs.single_agent_env(**kwargs)
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            obs, r, te, tr, _ = env.step(act(obs))
            total, done = total + r, te or tr
        return total

    model = PPO("MlpPolicy", xs.single_agent_env(**kwargs), n_steps=1024, batch_size=256, seed=0).learn(80_000)
    rng = np.random.default_rng(0)
    learned = [episode_return(lambda o: int(model.predict(o)[0]), 700 + s) for s in range(12)]
    random_ = [episode_return(lambda o: int(rng.integers(7)), 700 + s) for s in range(12)]
    diff, half = mean_ci([a - b for a, b in zip(learned, random_)])
    assert diff - half > 0, (diff, half)  # the whole 95% CI above a random carrier on the same episodes

"""The PettingZoo ParallelEnv xsycon_v0, as the frameworks' own tests run it."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test, seed_test
from pettingzoo.utils import parallel_to_aec

import xsycon_env as xs
from baselines import GreedyPolicy, RandomPolicy
from tests.conftest import CONFIGS, env_config_files

SHORT = {"max_ticks": 120}


def rollout(env, seed, policy_seed, steps=10_000):
    """(observations, rewards, terminations, truncations, infos) per step, random actions."""
    rng = np.random.default_rng(policy_seed)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    while env.agents and steps:
        actions = {a: int(rng.integers(7)) for a in env.agents}
        out.append(env.step(actions))
        steps -= 1
    return out


def same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


def test_parallel_api():
    parallel_api_test(xs.parallel_env(**SHORT), num_cycles=200)


def test_aec_api():
    api_test(parallel_to_aec(xs.parallel_env(**SHORT)), num_cycles=30)
    api_test(xs.env(**SHORT), num_cycles=10)


def test_aec_seed():
    seed_test(lambda: xs.env(**SHORT), num_cycles=40)


def test_parallel_seed():
    parallel_seed_test(lambda: xs.parallel_env(**SHORT), num_cycles=40)


def test_render(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    render_test(lambda render_mode=None: xs.env(render_mode=render_mode, **SHORT))
    env = xs.parallel_env(render_mode="rgb_array", world_width=21, world_height=15)
    env.reset(seed=1)
    frame = env.render()
    assert frame.shape == (15 * 12, 21 * 12, 3) and frame.dtype == np.uint8
    # Blocked cells are grey, carriers cyan: both present in the picture, and every
    # blocked cell's centre pixel is grey (unless a carrier's dot covers it), with north
    # up for the cells exactly as for the carriers.
    from xsycon_env.render import BLOCKED_RGB, CARRIER_RGB

    pixels = frame.reshape(-1, 3)
    assert (pixels == CARRIER_RGB).all(axis=1).any()
    blocked = np.asarray(env.world.blocked)
    assert blocked.any()
    h = blocked.shape[0]
    for r, c in zip(*np.nonzero(blocked)):
        centre = frame[(h - 1 - r) * 12 + 6, c * 12 + 6]  # row 0 of the world (south) is drawn at the bottom
        assert tuple(centre) == BLOCKED_RGB or tuple(centre) == CARRIER_RGB, (r, c, centre)


def test_metadata_and_spaces_are_cached():
    env = xs.parallel_env()
    assert env.metadata["name"] == "xsycon_v0" and env.metadata["is_parallelizable"]
    assert set(env.metadata["render_modes"]) == {"human", "rgb_array"}
    assert env.observation_space("carrier_0") is env.observation_space("carrier_24")
    assert env.action_space("carrier_3") is env.action_space("carrier_3")
    assert env.action_space("carrier_0").n == 7
    assert env.observation_space("carrier_0").shape == (21,)
    with pytest.raises(KeyError, match="carrier_25"):
        env.observation_space("carrier_25")


def test_observation_is_the_von_neumann_sample():
    env = xs.parallel_env()
    obs, _ = env.reset(seed=5)
    w = env.world
    phi, hz, blocked = w.phi_de, w.phi_hz, w.blocked
    cars = w.carriers
    h, wd = phi.shape
    counts = np.zeros((h, wd), int)
    idx = []
    for x, y in cars[:, :2]:
        px, py = int(np.floor(x + 0.5)), int(np.floor(y + 0.5))
        r, c = (py + h // 2) % h, (px + wd // 2) % wd
        counts[r, c] += 1
        idx.append((r, c))
    for i, (r, c) in enumerate(idx):
        o = obs[f"carrier_{i}"]
        for k, (dr, dc) in enumerate([(0, 0), (1, 0), (0, 1), (-1, 0), (0, -1)]):  # here, N, E, S, W
            rr, cc = (r + dr) % h, (c + dc) % wd
            assert o[4 * k] == np.float32(phi[rr, cc])
            assert o[4 * k + 1] == np.float32(hz[rr, cc])
            assert o[4 * k + 2] == float(blocked[rr, cc])
            assert o[4 * k + 3] == counts[rr, cc] - (k == 0)
        dist = np.hypot(*((cars[:, :2] - cars[i, :2] + [wd / 2, h / 2]) % [wd, h] - [wd / 2, h / 2]).T)
        assert o[20] == float(((dist <= 0.8).sum() - 1) > 0)


@pytest.mark.parametrize("path", env_config_files(), ids=lambda p: str(p.relative_to(CONFIGS)))
def test_every_config_passes_the_api_and_stays_in_its_spaces(path):
    env = xs.parallel_env(path, **SHORT)
    # A swarm of thousands (configs/scale) takes the same API in fewer cycles: PettingZoo's
    # test checks each agent's dicts in Python, some 2 s a cycle at 25,600 carriers.
    big = len(env.possible_agents) > 1000
    parallel_api_test(env, num_cycles=3 if big else 30)
    for obs, *_ in rollout(env, seed=2, policy_seed=3, steps=6 if big else 60):
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), (a, o)
    assert env.state_space.contains(env.state())


def test_optional_features_extend_the_observation():
    env = xs.parallel_env(observation={"heading": True, "demands_nearby": True, "scale": "normalized"})
    obs, _ = env.reset(seed=1)
    assert env.observation_space("carrier_0").shape == (24,)
    o = np.stack(list(obs.values()))
    np.testing.assert_allclose(o[:, 21] ** 2 + o[:, 22] ** 2, 1.0, rtol=1e-5)
    assert all(env.observation_space(a).contains(v) for a, v in obs.items())
    # demands_nearby: the number of demands within service_radius, computed here by hand.
    world = env.world
    carriers, d = np.asarray(world.carriers), world.demands
    w, h, r = int(env.config.world_width), int(env.config.world_height), float(env.config.service_radius)
    for _ in range(60):  # walk until some carrier has a demand nearby
        for i, (x, y) in enumerate(carriers[:, :2]):
            dx = (np.asarray(d["pxcor"]) - x + w / 2) % w - w / 2
            dy = (np.asarray(d["pycor"]) - y + h / 2) % h - h / 2
            assert o[i, 23] == int((np.hypot(dx, dy) <= r).sum()), i
        if o[:, 23].max() > 0:
            break
        obs, *_ = env.step({a: 1 + (k % 4) for k, a in enumerate(env.agents)})
        o, carriers, d = np.stack(list(obs.values())), np.asarray(world.carriers), world.demands
    assert o[:, 23].max() > 0, "some carrier came within reach of a demand"


def test_sensor_noise_does_not_change_the_dynamics():
    clean = xs.parallel_env(max_ticks=50)
    noisy = xs.parallel_env(max_ticks=50, observation={"field_noise": 0.5})
    a, b = rollout(clean, 4, 9), rollout(noisy, 4, 9)
    assert same([s[1] for s in a[1:]], [s[1] for s in b[1:]]), "same rewards: noise touches only what is sensed"
    assert not same(a[1][0], b[1][0])


def test_two_envs_same_seed_same_rollout_to_the_end():
    a = rollout(xs.parallel_env(**SHORT), seed=11, policy_seed=1)
    b = rollout(xs.parallel_env(**SHORT), seed=11, policy_seed=1)
    assert same(a, b)
    c = rollout(xs.parallel_env(**SHORT), seed=12, policy_seed=1)
    assert not same(a, c)


def test_truncation_at_max_ticks_ends_the_episode_with_metrics():
    env = xs.parallel_env(**SHORT)
    steps = rollout(env, seed=1, policy_seed=1)
    assert len(steps) == 1 + SHORT["max_ticks"]
    _, _, term, trunc, infos = steps[-1]
    assert all(trunc.values()) and not any(term.values())
    assert env.agents == []
    m = infos["carrier_0"]["metrics"]
    assert m["ticks"] == SHORT["max_ticks"] and set(xs.METRICS) <= set(m)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_quota_terminates():
    env = xs.parallel_env(de_quota=3, p_new_de=0.3, initial_des=5)
    steps = rollout(env, seed=1, policy_seed=1)
    _, _, term, trunc, infos = steps[-1]
    assert all(term.values()) and not any(trunc.values())
    m = infos["carrier_0"]["metrics"]
    assert m["served"] + m["missed"] == 3 and m["ticks"] < 5000


def test_reset_without_seed_continues_the_seed_chain():
    a, b = xs.parallel_env(**SHORT), xs.parallel_env(**SHORT)
    a.reset(seed=3)
    b.reset(seed=3)
    oa, _ = a.reset()
    ob, _ = b.reset()
    assert same(oa, ob), "the chain after a seed is deterministic"
    assert not same(oa, a.reset(seed=3)[0])


def test_pickles_like_a_fresh_env():
    env = xs.parallel_env(kappa=1.2, **SHORT)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.config == env.config and clone.agents == []
    assert same(rollout(env, 5, 5, steps=30), rollout(clone, 5, 5, steps=30))


def test_state_is_the_global_view():
    env = xs.parallel_env()
    env.reset(seed=1)
    s = env.state()
    assert s.shape == (6, 33, 33) and env.state_space.contains(s)
    np.testing.assert_array_equal(s[0], env.world.phi_de.astype(np.float32))
    assert s[3].sum() == 25, "one count per carrier"
    assert (s[4] > 0).sum() == len(env.world.demands["pxcor"])


@pytest.mark.parametrize(
    "bad, error, words",
    [
        ({"carrier_0": 7}, ValueError, ["carrier_0", "action 7", "from 0 to 6"]),
        ({"carrier_1": -1}, ValueError, ["carrier_1"]),
        ({"carrier_2": 1.5}, TypeError, ["carrier_2", "integer"]),
        ({"carrier_2": "north"}, TypeError, ["carrier_2"]),
        ({"carrier_99": 0}, KeyError, ["carrier_99"]),
    ],
)
def test_bad_actions_name_the_agent(bad, error, words):
    env = xs.parallel_env()
    env.reset(seed=1)
    actions = {a: 0 for a in env.agents}
    actions.update(bad)
    with pytest.raises(error) as e:
        env.step(actions)
    for w in words:
        assert w in str(e.value)


def test_missing_action_is_named():
    env = xs.parallel_env()
    env.reset(seed=1)
    actions = {a: 0 for a in env.agents if a != "carrier_4"}
    with pytest.raises(KeyError, match="carrier_4"):
        env.step(actions)
    np_actions = {a: np.int64(1) for a in env.agents}
    env.step(np_actions)  # numpy integers are fine


def test_rewards_follow_their_weights():
    # Team reward: every carrier gets the same, the sum of the individual rewards.
    solo = xs.parallel_env(max_ticks=200)
    team = xs.parallel_env(max_ticks=200, reward={"team": True})
    a, b = rollout(solo, 3, 3), rollout(team, 3, 3)
    for (_, ra, *_), (_, rb, *_) in zip(a[1:], b[1:]):
        total = sum(ra.values())
        assert all(v == pytest.approx(total, rel=1e-5, abs=1e-5) for v in rb.values())
    # Energy only: staying is free, moving costs exactly the weight.
    env = xs.parallel_env(reward={"work": 0.0, "completion": 0.0, "miss": 0.0, "energy": 1.0})
    env.reset(seed=1)
    _, r, *_ = env.step({a: 0 for a in env.agents})
    assert set(r.values()) == {0.0}
    before = env.world.carriers[:, 3].copy()
    _, r, *_ = env.step({a: 1 for a in env.agents})
    moved = env.world.carriers[:, 3] - before
    assert [r[f"carrier_{i}"] for i in range(25)] == pytest.approx(list(-moved))


def test_greedy_policy_applies_the_rule():
    pol = GreedyPolicy(xs.load_config(kappa=1.0, crowd_penalty=0.5, tie_noise=0.0, wander_prob=0.5), seed=0)
    obs = np.zeros((4, 21), np.float32)
    obs[0, [4, 8, 12, 16]] = [1.0, 2.0, 0.5, 0.0]  # east best
    obs[1, [4, 8]] = [1.0, 2.0]
    obs[1, 9] = 1.5  # hazard on east: 2 - 1.5 = 0.5 < 1 (north)
    obs[1, 11] = 0.0
    obs[2, [6, 10, 14, 18]] = 1  # boxed in
    obs[3, 20] = 1  # crowded
    noise, tie = np.zeros((4, 4)), np.zeros((4, 4))
    acts = pol.act_with_noise(obs, noise, tie, wander=np.array([0.0, 0.0, 0.4, 0.0]))
    assert acts.tolist() == [2, 1, 6, 5]
    assert pol.act_with_noise(obs, noise, tie, wander=np.array([0.0, 0.0, 0.6, 0.0]))[2] == 0
    # Crowd penalty: two carriers on east (2 - 2 x 0.5 = 1.0) ties north; tie key decides.
    obs[0, 11] = 2
    obs[0, 4] = 1.0
    assert pol.act_with_noise(obs, noise, np.array([[0.9, 0.1, 0, 0]] * 4), np.zeros(4))[0] == 1
    assert pol.act_with_noise(obs, noise, np.array([[0.1, 0.9, 0, 0]] * 4), np.zeros(4))[0] == 2


def test_greedy_sees_the_same_rule_through_normalised_observations():
    raw, norm = xs.load_config(), xs.load_config(observation={"scale": "normalized"})
    e1, e2 = xs.parallel_env(raw), xs.parallel_env(norm)
    o1, _ = e1.reset(seed=2)
    o2, _ = e2.reset(seed=2)
    g1, g2 = GreedyPolicy(raw, seed=1), GreedyPolicy(norm, seed=1)
    for _ in range(30):
        a1, a2 = g1.act_dict(o1), g2.act_dict(o2)
        assert a1 == a2
        o1, *_ = e1.step(a1)
        o2, *_ = e2.step(a2)


def test_greedy_serves_faster_than_random():
    # Random walkers find demands quickly (low TTFR) but rarely stay to finish them, so
    # the greedy controller's advantage shows in time in system. Tolerance, derived
    # rather than fitted: the claim is "greedy is faster"; a run's mean time in system
    # has an sd of 11-21 ticks at the baseline (SPEC 12), so the mean of 3 runs has an sd
    # below 12 and the difference of two such means below 17. Requiring greedy < 0.8 x
    # random asks for a gap of at least ~60 ticks at random's level (~300+ over 1500
    # ticks), more than 3.5 sd of that difference: a real, not a lucky, advantage.
    cfg = xs.load_config(max_ticks=1500, hazard=0.15, kappa=1.2)
    latency = {}
    for name, cls in [("greedy", GreedyPolicy), ("random", RandomPolicy)]:
        values = []
        for seed in range(3):
            env = xs.parallel_env(cfg)
            pol = cls(cfg, seed=seed)
            obs, _ = env.reset(seed=seed)
            while env.agents:
                obs, _, _, _, infos = env.step(pol.act_dict(obs))
            values.append(infos["carrier_0"]["metrics"]["mean_latency"])
        latency[name] = np.mean(values)
    assert latency["greedy"] < 0.8 * latency["random"], latency

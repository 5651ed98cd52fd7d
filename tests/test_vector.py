"""Batched worlds, the SB3 VecEnv, training and evaluation."""

from __future__ import annotations

import numpy as np
import pytest

import xsycon_env as xs
from xsycon_env.vector import VecEnv

SHORT = {"max_ticks": 40}


def test_vecenv_matches_parallel_envs_across_auto_reset():
    n, seed, steps = 3, 10, 100  # 40-tick episodes: two auto-resets per world
    vec = VecEnv(num_worlds=n, seed=seed, **SHORT)
    envs = [xs.parallel_env(**SHORT) for _ in range(n)]
    c = vec.num_carriers
    obs = vec.reset().copy()
    for i, e in enumerate(envs):
        o, _ = e.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i * c : (i + 1) * c], np.stack(list(o.values())))
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(steps):
        acts = rng.integers(0, 7, vec.num_agents)
        obs, rew, term, trunc, infos = vec.step(acts)
        ended = {e["world"]: e for e in infos}
        for i, e in enumerate(envs):
            o, r, te, tr, inf = e.step({f"carrier_{k}": int(acts[i * c + k]) for k in range(c)})
            np.testing.assert_array_equal(rew[i * c : (i + 1) * c], np.array(list(r.values()), np.float32))
            assert all(trunc[i * c : (i + 1) * c] == tr["carrier_0"])
            if i in ended:
                # The final observation and metrics are the episode's; obs is the next episode's first.
                np.testing.assert_array_equal(ended[i]["final_observation"], np.stack(list(o.values())))
                assert ended[i]["metrics"] == inf["carrier_0"]["metrics"]
                assert ended[i]["truncated"] and not ended[i]["terminated"]
                o, _ = e.reset()
                resets += 1
            np.testing.assert_array_equal(obs[i * c : (i + 1) * c], np.stack(list(o.values())))
    assert resets == 2 * n


def test_results_do_not_depend_on_threads():
    def run(threads):
        v = VecEnv(num_worlds=5, seed=3, threads=threads, **SHORT)
        v.reset()
        rng = np.random.default_rng(1)
        out = []
        for _ in range(60):
            o, r, te, tr, infos = v.step(rng.integers(0, 7, v.num_agents))
            out.append((o.copy(), r.copy(), [sorted(e["metrics"].items()) for e in infos]))
        return out

    # threads = 1 steps the worlds on the caller's thread (no pool): the same results.
    a = run(1)
    for b in (run(2), run(3)):
        for (oa, ra, ma), (ob, rb, mb) in zip(a, b):
            np.testing.assert_array_equal(oa, ob)
            np.testing.assert_array_equal(ra, rb)
            assert ma == mb


@pytest.mark.parametrize(
    "actions, error, words",
    [
        (np.zeros(49, np.int64), ValueError, ["shape", "(50,)", "(49,)"]),
        (np.zeros((2, 25), np.int64), ValueError, ["shape"]),
        (np.zeros(50, np.float32), TypeError, ["dtype", "float32"]),
        (np.full(50, 7), ValueError, ["action 7", "from 0 to 6"]),
    ],
)
def test_bad_action_arrays_are_clear_errors(actions, error, words):
    v = VecEnv(num_worlds=2)
    v.reset()
    with pytest.raises(error) as e:
        v.step(actions)
    for w in words:
        assert w in str(e.value)


def test_core_checks_buffers():
    w = xs._core.World(None, 1)
    with pytest.raises(TypeError, match="obs: expected dtype float32"):
        w.reset(np.zeros((25, 21), np.float64))
    with pytest.raises(ValueError, match=r"obs: expected shape \[25, 21\]"):
        w.reset(np.zeros((25, 20), np.float32))
    with pytest.raises(ValueError, match="C-contiguous"):
        w.reset(np.zeros((21, 25), np.float32).T)


def test_sb3_vecenv_conventions():
    from xsycon_env.sb3 import XSyconVecEnv

    venv = XSyconVecEnv(num_worlds=2, seed=5, **SHORT)
    assert venv.num_envs == 50 and venv.seed(7)[:26:25] == [7, 8]
    obs = venv.reset()
    assert obs.shape == (50, 21)
    for _ in range(SHORT["max_ticks"]):
        venv.step_async(np.zeros(50, np.int64))
        obs, rew, dones, infos = venv.step_wait()
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (21,)
        assert info["episode"]["l"] == SHORT["max_ticks"]
        assert info["metrics"]["ticks"] == SHORT["max_ticks"]
    assert venv.get_attr("render_mode") == [None] * 50
    assert venv.render().ndim == 3
    assert venv.env_is_wrapped(object) == [False] * 50


@pytest.mark.parametrize("algo", ["PPO", "A2C", "DQN"])
def test_sb3_algorithms_learn(algo):
    import stable_baselines3 as sb3

    from xsycon_env.sb3 import XSyconVecEnv

    venv = XSyconVecEnv(num_worlds=2, seed=0, observation={"scale": "normalized"}, **SHORT)
    kwargs = {
        "PPO": {"n_steps": 16, "batch_size": 400, "n_epochs": 1},
        "A2C": {"n_steps": 5},
        "DQN": {"learning_starts": 100, "buffer_size": 5000},
    }[algo]
    model = getattr(sb3, algo)("MlpPolicy", venv, seed=0, **kwargs)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(2000)
    assert model.num_timesteps >= 2000
    # Learning happened: the policy's parameters moved (a broken reward or buffer hookup
    # that feeds nothing to the optimiser leaves them where they started).
    changed = sum(not bool((a == b.detach()).all()) for a, b in zip(before, model.policy.parameters()))
    assert changed > 0, f"{algo}: no parameter changed"


def test_supersuit_still_wraps_the_parallel_env():
    ss = pytest.importorskip("supersuit")
    vec = ss.pettingzoo_env_to_vec_env_v1(xs.parallel_env(**SHORT))
    obs, infos = vec.reset(seed=1)
    assert obs.shape == (25, 21)
    obs, rew, term, trunc, infos = vec.step(np.zeros(25, np.int64))
    assert rew.shape == (25,)


def test_train_saves_and_the_model_evaluates(tmp_path):
    from baselines.evaluate import evaluate
    from baselines.train import train

    cfg = tmp_path / "tiny.toml"
    paper = xs.__file__.replace("xsycon_env/__init__.py", "configs/paper.toml")
    cfg.write_text(
        f'[env]\nbase = "{paper}"\nmax_ticks = 40\nnum_carriers = 5\n[env.observation]\nscale = "normalized"\n'
        "[vec]\nnum_worlds = 2\nthreads = 1\n"
        "[ppo]\nn_steps = 20\nbatch_size = 100\nn_epochs = 1\nnet_arch = [16]\n"
        "[train]\ntotal_timesteps = 3000\ncheckpoint_every = 1000\nseed = 1\n"
    )
    model = train(cfg, out_dir=tmp_path / "run")
    run = tmp_path / "run"
    for name in ("model.zip", "env.toml", "train.toml", "progress.csv", "timing.toml"):
        assert (run / name).exists(), name
    assert list((run / "checkpoints").glob("*.zip"))
    assert xs.Config.from_toml((run / "env.toml").read_text()).num_carriers == 5
    env_cfg = tmp_path / "env.toml"
    env_cfg.write_text("max_ticks = 60\nnum_carriers = 5\n")
    rows, summary = evaluate(
        [str(env_cfg)], ["greedy", str(model)], episodes=3, seed=7, out=tmp_path / "ev", progress=False
    )
    assert [s["policy"] for s in summary] == ["greedy", "run"]  # a model is labelled by its folder
    assert len(rows) == 6 and all(r["ticks"] == 60 for r in rows)
    assert (tmp_path / "ev.md").read_text().count("|") > 10
    # The same seeded episodes for each policy.
    assert [r["seed"] for r in rows[:3]] == [r["seed"] for r in rows[3:]] == [7, 8, 9]


def test_training_config_errors_name_the_key(tmp_path):
    from baselines.train import load_training_config

    p = tmp_path / "bad.toml"
    p.write_text("[ppo]\nlerning_rate = 0.1\n")
    with pytest.raises(ValueError, match="lerning_rate"):
        load_training_config(p)

"""Hard to break, from Python: bad arguments to the library's faces (seeds, actions,
frames, batches, sweeps, configs) get a proper exception naming the argument and what
was expected, never a panic or an abort across the binding (the CLI's side, with Ctrl-C,
is tests/test_hardening.py)."""

from __future__ import annotations

import copy
import re
import time
from pathlib import Path

import numpy as np
import pytest

import xsycon_env as xs

SWEEP = str(Path(__file__).resolve().parents[1] / "configs" / "paper_sweep.toml")


def test_deepcopy_mid_episode_continues_exactly():
    env = xs.parallel_env(max_ticks=200)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    acts = [{a: int(rng.integers(7)) for a in env.agents} for _ in range(40)]
    for a in acts[:20]:
        env.step(a)
    twin = copy.deepcopy(env)
    assert twin.agents == env.agents and twin.agents
    for a in acts[20:]:
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = twin.step(a)
        assert r1 == r2 and all(np.array_equal(o1[k], o2[k]) for k in o1)
    np.testing.assert_array_equal(env.state(), twin.state())


@pytest.mark.parametrize("seed", [1.9, "3", True, None.__class__])
def test_seeds_must_be_integers(seed):
    with pytest.raises(TypeError, match="seed"):
        xs.VecEnv(seed=seed)
    with pytest.raises(TypeError, match="seed"):
        xs.Simulation(seed=seed)


def test_out_of_range_seeds_and_counts_are_named():
    with pytest.raises(ValueError, match="seed.*-1"):
        xs.VecEnv(seed=-1)
    env = xs.parallel_env()
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=2**64)
    with pytest.raises(TypeError, match="num_worlds"):
        xs.VecEnv(num_worlds=True)
    with pytest.raises(ValueError, match="num_worlds"):
        xs.VecEnv(num_worlds=0)
    env.reset(seed=2**64 - 1)  # the largest seed is a seed


def test_a_config_path_of_another_type_is_named():
    with pytest.raises(TypeError, match=r"load_config: path: expected the path of a TOML file .*got 123"):
        xs.load_config(123)
    assert xs.load_config(xs.config_path("paper.toml")).kappa == xs.load_config().kappa


def test_a_frame_of_something_else_than_a_world_is_named():
    from xsycon_env import render

    env = xs.parallel_env()
    env.reset(seed=1)
    with pytest.raises(TypeError, match=r"frame: expected a World or Simulation, got .*ParallelEnv.*render\(\)"):
        render.frame(env)
    with pytest.raises(TypeError, match="got dict"):
        render.frame({"phi_de": []})
    assert render.frame(xs.Simulation(seed=1)).ndim == 3


def test_a_batch_too_large_for_memory_is_a_memory_error_not_an_abort():
    with pytest.raises(MemoryError, match="1000000 worlds"):
        xs.VecEnv(num_worlds=10**6)


def test_huge_unsigned_actions_are_named_as_they_are():
    venv = xs.VecEnv(num_worlds=2, num_carriers=3)
    venv.reset()
    a = np.zeros(6, dtype=np.uint64)
    a[4] = 2**64 - 1
    with pytest.raises(ValueError) as e:
        venv.step(a)
    assert str(2**64 - 1) in str(e.value) and "world 1, carrier 1" in str(e.value)
    assert xs._core.ACTION_EXPECTED in str(e.value)
    env = xs.parallel_env(num_carriers=3)
    env.reset(seed=1)
    with pytest.raises(ValueError) as e2:
        env.step({"carrier_0": 9, "carrier_1": 0, "carrier_2": 0})
    assert xs._core.ACTION_EXPECTED in str(e2.value)


@pytest.mark.parametrize(
    "kw, error, words",
    [
        ({"jobs": -1}, ValueError, "jobs: expected an integer from 1 to"),  # was OverflowError, unnamed
        ({"jobs": 0}, ValueError, "jobs: expected an integer from 1 to"),
        ({"jobs": 1.5}, TypeError, "jobs: expected an integer, got float 1.5"),
        ({"seeds": -1}, ValueError, "seeds: expected an integer from 1 to"),
        ({"seeds": True}, TypeError, "seeds: expected an integer, got bool True"),
        # Was "'str' object is not callable", from the core at the first finished run.
        ({"progress": "yes"}, TypeError, "progress: expected True, False or a callable taking (done, total)"),
    ],
)
def test_sweep_arguments_from_python_are_named(kw, error, words, tmp_path):
    out = tmp_path / "o.csv"
    with pytest.raises(error, match=re.escape(words)):
        xs.run_sweep(SWEEP, out, **kw)
    if "seeds" in kw:  # Ray's driver opens the file through SweepRun
        with pytest.raises(error, match=re.escape(words)):
            xs._core.SweepRun(SWEEP, out, seeds=kw["seeds"])
    assert not out.exists()


@pytest.mark.parametrize("kw", [{"jobs": -1}, {"jobs": 0}, {"seeds": -1}, {"seed_start": -1}])
def test_validate_arguments_from_python_are_named(kw, reference_path):
    ((name, value),) = kw.items()
    with pytest.raises(ValueError, match=rf"^{name}: expected an integer from [01] to \d+, got {value}$"):
        xs.validate(reference_path, **kw)


def test_a_progress_that_cannot_be_called_is_named_before_any_run(reference_path):
    # Was "'bool' object is not callable", at the first finished run.
    with pytest.raises(TypeError, match=r"^progress: expected a callable taking \(done, total\) or None, got True$"):
        xs.validate(reference_path, progress=True)


@pytest.mark.parametrize("seed, error", [(-5, ValueError), (2**64, ValueError), (1.5, TypeError), (True, TypeError)])
def test_the_faces_that_keep_a_seed_check_it_when_it_is_given(seed, error):
    """SB3's `VecEnv.seed` only stores the seed; ours was refused at the next reset, and
    int() had turned 1.5 into 1 (in the settings-drawing env too)."""
    from xsycon_env.sb3 import XSyconVecEnv

    venv = XSyconVecEnv(xs.load_config(), num_worlds=1, seed=0)
    with pytest.raises(error, match="^seed: expected an integer"):
        venv.seed(seed)
    assert venv.seed(7)[0] == 7  # and a good one still seeds the next reset
    # The settings-drawing env keeps its seed too (numpy's RNG is made at its reset).
    from xsycon_env.settings import SettingsVecEnv

    dist = {"num_carriers": [10, 25]}
    with pytest.raises(error, match="^seed: expected an integer"):
        SettingsVecEnv(None, dist, num_worlds=1, seed=seed)
    with pytest.raises(error, match="^seed: expected an integer"):
        SettingsVecEnv(None, dist, num_worlds=1, seed=0).reset(seed=seed)


def test_the_rllib_env_names_a_misspelt_key_and_a_bad_seed():
    pytest.importorskip("ray.rllib")
    from xsycon_env.rllib_env import XSyconMultiAgentEnv

    with pytest.raises(ValueError, match=r"env_config: unknown keys \['sed'\]"):
        XSyconMultiAgentEnv({"sed": 3})  # was ignored: seed 0
    with pytest.raises(TypeError, match="seed: expected an integer, got float 1.5"):
        XSyconMultiAgentEnv({"seed": 1.5})  # was int()'ed to 1


def test_sweep_file_seed_errors(tmp_path):
    for text, word in [
        ("[sweep]\nseeds = []\n", "empty"),
        ("[sweep]\nseeds = [1, 1]\n", "twice"),
        ("[sweep]\nseeds = 9223372036854775807\n", "more than one sweep"),
        ("[sweep]\nseeds = 100000000\n", "more than one sweep"),
    ]:
        p = tmp_path / "s.toml"
        p.write_text(text)
        t0 = time.monotonic()
        with pytest.raises(xs.ConfigError, match=word):
            xs.run_sweep(p, tmp_path / "o.csv")
        assert time.monotonic() - t0 < 5.0  # refused up front, not after preparing the runs

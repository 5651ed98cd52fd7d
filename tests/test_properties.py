"""Property tests: whatever configs, seeds, actions and buffers are thrown at the API,
the answer is a named exception or a valid result, never a panic (PyO3 turns a Rust
panic into PanicException, a BaseException, which fails these tests)."""

from __future__ import annotations

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

import xsycon_env as xs  # noqa: E402

DEFAULTS = xs.load_config().to_dict()
KEYS = sorted(k for k, v in DEFAULTS.items() if not isinstance(v, dict))
NESTED = [f"{t}.{k}" for t in ("observation", "reward") for k in DEFAULTS[t]]

values = st.one_of(
    st.integers(-(2**70), 2**70),
    st.integers(0, 200),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(0, 2),
    st.booleans(),
    st.sampled_from(["moore8", "vonneumann4", "raw", "normalized", "report", "mark_missed", "", "x"]),
)
EXPECTED = (xs.ConfigError, xs.SetupError, ValueError, TypeError, MemoryError, OverflowError)


def _nested(overrides: dict) -> dict:
    out: dict = {}
    for k, v in overrides.items():
        if "." in k:
            t, sub = k.split(".")
            out.setdefault(t, {})[sub] = v
        else:
            out[k] = v
    return out


@given(st.dictionaries(st.sampled_from(KEYS + NESTED), values, max_size=5), st.integers(0, 2**64 - 1))
def test_random_configs_are_rejected_by_name_or_run(overrides, seed):
    try:
        cfg = xs.load_config(**_nested(overrides))
    except EXPECTED as e:
        assert str(e)
        return
    if cfg.world_width * cfg.world_height > 20_000 or cfg.num_carriers > 400:
        return  # valid but too big to step in a property test
    try:
        sim = xs.Simulation(cfg, seed=seed)
    except EXPECTED as e:
        assert str(e)
        return
    sim.step(5)
    s = sim.summary()
    assert all(np.isfinite(v) for v in s.values()), s
    env = xs.parallel_env(cfg.replace(max_ticks=min(int(cfg.max_ticks), 5)))
    obs, _ = env.reset(seed=seed)
    while env.agents:
        obs, rewards, *_ = env.step({a: 1 for a in env.agents})
        assert all(np.isfinite(r) for r in rewards.values())
        assert all(np.isfinite(o).all() for o in obs.values())


VENV = xs.VecEnv(num_worlds=2, num_carriers=3, seed=1)
VENV.reset()

actions = st.one_of(
    hnp.arrays(
        hnp.integer_dtypes() | hnp.unsigned_integer_dtypes() | hnp.floating_dtypes() | hnp.boolean_dtypes(),
        st.sampled_from([(6,), (5,), (2, 3), (0,), ()]),
    ),
    st.lists(st.integers(-(2**65), 2**65), max_size=8),
)


@given(actions)
def test_random_actions_are_stepped_or_refused_by_name(a):
    try:
        VENV.step(a)
    except (ValueError, TypeError) as e:
        assert "action" in str(e)
        return
    assert np.asarray(a).shape == (6,) and ((np.asarray(a) >= 0) & (np.asarray(a) < 7)).all()


@given(hnp.arrays(hnp.floating_dtypes() | hnp.integer_dtypes(), st.sampled_from([(3, 21), (3, 20), (21, 3), (63,)])))
def test_random_buffers_are_written_or_refused_by_name(buf):
    world = xs._core.World(xs.load_config(num_carriers=3), 1)
    try:
        world.reset(buf, 1)
    except (ValueError, TypeError) as e:
        assert "obs" in str(e)
        return
    assert buf.dtype == np.float32 and buf.shape == (3, 21)


@given(st.one_of(st.integers(-(2**70), 2**70), st.floats(), st.text(max_size=3), st.booleans(), st.none()))
def test_random_seeds_are_used_or_refused_by_name(seed):
    try:
        xs.Simulation(seed=seed)
    except (ValueError, TypeError) as e:
        assert "seed" in str(e)
        return
    assert seed is None or (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**64)

"""The view's session without a browser (the page itself is tests/test_view.py): how far
a frame runs, and the controls it offers for a world larger than the paper's."""

from __future__ import annotations

import pytest

import xsycon_env as xs

server = pytest.importorskip("xsycon_env.view.server")


def test_a_frame_runs_the_ticks_asked_for_within_its_budget():
    session = server.Session(xs.Config(), {"greedy": None})
    assert session.advance(2000, budget=float("inf")) == 2000 and session.world.ticks == 2000


def test_a_frame_stops_short_of_the_speed_asked_for_once_its_budget_is_spent(monkeypatch):
    """A large world's 2000 ticks a frame took some 20 s, with no answer to the page in
    between. A clock that moves 0.1 s at each reading stands in for a slow world: the
    deadline is read at 0, and the chunks of 1, 2 and 4 ticks end at 0.1, 0.2 and 0.3 s,
    past the 0.25 s budget."""
    session = server.Session(xs.Config(), {"greedy": None})
    now = iter(i / 10 for i in range(1000))
    monkeypatch.setattr(server.time, "perf_counter", lambda: next(now))
    assert session.advance(2000, budget=0.25) == 7 and session.world.ticks == 7


def test_a_frame_at_the_end_of_the_run_runs_no_more():
    session = server.Session(xs.Config(max_ticks=10), {"greedy": None, "random": _random})
    assert session.advance(50, budget=float("inf")) == 10 and session.done
    assert session.advance(50) == 0
    session.setup(policy="random")  # a policy run in Python, tick by tick
    assert session.advance(50, budget=float("inf")) == 10 and session.done


def _random(cfg, seed):
    import numpy as np

    rng = np.random.default_rng(seed)
    return lambda obs: rng.integers(0, xs._core.NUM_ACTIONS, size=len(obs))


def test_the_sliders_hold_a_large_worlds_values():
    """The page clamps a slider's value to its range, and sends it back at setup: a world
    of 400 carriers became one of 200 (the slider's maximum) at the first setup."""
    session = server.Session(
        xs.Config(world_width=129, world_height=129, num_carriers=400, kappa=4.0), {"greedy": None}
    )
    sliders = session.hello()["sliders"]
    assert sliders["num_carriers"]["max"] == 400 and sliders["num_carriers"]["value"] == 400
    assert sliders["kappa"]["max"] == 4.0 and sliders["hazard"]["max"] == server.SLIDERS["hazard"][1]


def test_a_beacon_click_places_and_removes_and_says_which():
    session = server.Session(xs.Config(), {"greedy": None})
    assert session.toggle_beacon(2, -3) is True and len(session.world.scenario["beacons"]) == 1
    assert session.toggle_beacon(2, -3) is False and len(session.world.scenario["beacons"]) == 0
    assert session.toggle_beacon(2, -3, strength=0.0) is False  # a strength of 0 places none

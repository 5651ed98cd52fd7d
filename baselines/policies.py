"""Greedy X-SYCON and random policies over the von Neumann observation."""

from __future__ import annotations

from typing import Any

import numpy as np

from xsycon_env import NUM_ACTIONS, Config, load_config

# Observation layout (see XSyconParallelEnv): cell k of [here, N, E, S, W] at 4k .. 4k+3.
_NEIGHBOURS = np.array([1, 2, 3, 4])
PHI_DE = 4 * _NEIGHBOURS
PHI_HZ = 4 * _NEIGHBOURS + 1
BLOCKED = 4 * _NEIGHBOURS + 2
CARRIERS = 4 * _NEIGHBOURS + 3
CROWDED = 20

STAY, SIDESTEP, WANDER = 0, 5, 6


class GreedyPolicy:
    """The X-SYCON controller of SPEC section 7, on observations only.

    Per carrier: if crowded, sidestep (action 5); otherwise move toward the free
    neighbour maximising ``phi_de - kappa phi_hz - crowd_penalty n + U[0, tie_noise)``
    (actions 1-4, exact ties broken at random); if all four neighbours are blocked,
    wander (6) with probability ``wander_prob``, else stay (0). Parameters come from
    the env's config, so ablations (kappa, crowd penalty, ...) carry over; its noise is
    its own seeded stream.
    """

    def __init__(self, config: Config | None = None, seed: int | None = None) -> None:
        cfg = config if config is not None else load_config()
        self.kappa = float(cfg.kappa)
        self.crowd_penalty = float(cfg.crowd_penalty)
        self.tie_noise = float(cfg.tie_noise)
        self.wander_prob = float(cfg.wander_prob)
        obs = cfg.observation
        if obs["scale"] == "normalized":
            # Undo the env's scaling so the rule sees SPEC units.
            self._de = float(cfg.s0 + cfg.alpha * cfg.u_max + cfg.beacon_bonus)
            self._hz = float(cfg.hz_source)
            self._count = 4.0
        else:
            self._de = self._hz = self._count = 1.0
        self.rng = np.random.default_rng(seed)

    def seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    def utilities(self, obs: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """Utility of each neighbour (N, E, S, W) given uniform noise in [0, 1); blocked = -inf."""
        u = (
            obs[:, PHI_DE] * self._de
            - self.kappa * obs[:, PHI_HZ] * self._hz
            - self.crowd_penalty * obs[:, CARRIERS] * self._count
            + noise * self.tie_noise
        )
        return np.where(obs[:, BLOCKED] > 0.5, -np.inf, u)

    def act_with_noise(self, obs: np.ndarray, noise: np.ndarray, tie: np.ndarray, wander: np.ndarray) -> np.ndarray:
        """Actions from given random draws (for tests): ``noise`` (n, 4) and ``tie`` (n, 4)
        uniform in [0, 1), ``wander`` (n,) uniform in [0, 1)."""
        u = self.utilities(obs, noise)
        best = u.max(axis=1, keepdims=True)
        # Exact ties broken at random: among the maxima, take the largest tie key.
        ties = np.where(u == best, tie, -1.0)
        actions = ties.argmax(axis=1).astype(np.int64) + 1
        boxed = ~np.isfinite(best[:, 0])
        actions[boxed] = np.where(wander[boxed] < self.wander_prob, WANDER, STAY)
        actions[obs[:, CROWDED] > 0.5] = SIDESTEP
        return actions

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions (int64, (n,)) for a batch of observations (n, observation_size)."""
        obs = np.asarray(obs)
        n = obs.shape[0]
        return self.act_with_noise(obs, self.rng.random((n, 4)), self.rng.random((n, 4)), self.rng.random(n))

    def act_dict(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        """The ParallelEnv form: {agent: observation} -> {agent: action}."""
        agents = list(observations)
        acts = self(np.stack([observations[a] for a in agents])) if agents else []
        return {a: int(x) for a, x in zip(agents, acts)}


class RandomPolicy:
    """Uniform random actions in 0..6."""

    def __init__(self, config: Config | None = None, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.integers(0, NUM_ACTIONS, size=np.asarray(obs).shape[0], dtype=np.int64)

    def act_dict(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        return {a: int(x) for a, x in zip(observations, self(np.zeros((len(observations), 1))))}


def make_policy(name: str, config: Config, seed: int | None = None) -> Any:
    """``greedy``, ``random``, ``oracle`` (the full-information dispatcher), or a path to
    a saved model (SB3 .zip or an RLlib run)."""
    if name == "greedy":
        return GreedyPolicy(config, seed)
    if name == "random":
        return RandomPolicy(config, seed)
    if name == "oracle":
        from baselines.oracle import OraclePolicy

        return OraclePolicy(config, seed)
    if name.endswith(".json"):
        from baselines.distill import DistilledPolicy

        return DistilledPolicy(name, config, seed)
    from baselines.learned import LearnedPolicy

    return LearnedPolicy(name, seed=seed)

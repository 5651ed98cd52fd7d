"""What a learned policy does, measured, and a small readable rule fitted to it.

The rule is a shallow decision tree (scikit-learn's CART) over a carrier's observation
seen from the carrier: the demand field here and at its best free neighbour, hazard,
crowding. Its leaves are *behaviours* rather than raw moves, so that one leaf stands
for all four directions: ``climb`` (to the free neighbour with the most demand field,
greedy's move without the hazard and crowd terms), ``stay``, ``north`` / ``east`` /
``south`` / ``west`` (a fixed heading), ``sidestep``, ``wander``. Each of the policy's
actions is labelled with the behaviour it is (a move to the best neighbour when one
senses a field is ``climb``), and the tree is fitted to predict that label.

``xsycon distill MODEL --out results/ppo_grid/distilled.json`` writes the tree as JSON;
``--policy results/ppo_grid/distilled.json`` runs it (:class:`DistilledPolicy`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from baselines.policies import BLOCKED, CARRIERS, CROWDED, PHI_DE, PHI_HZ
from xsycon_env.files import refuse_overwriting, refuse_special_file, write_text

#: Behaviours (leaf labels), in label order.
BEHAVIOURS = ("stay", "climb", "north", "east", "south", "west", "sidestep", "wander")
#: The egocentric features the tree may split on, in column order.
FEATURES = (
    "de_here",  # demand field on the carrier's patch
    "de_best",  # the largest demand field among its free neighbours
    "de_gain",  # de_best - de_here: how much climbing gains
    "hz_here",  # hazard field here
    "hz_best",  # hazard field on the best neighbour
    "carriers_here",  # other carriers on its patch (normalized counts)
    "carriers_best",  # carriers on the best neighbour
    "blocked_neighbours",  # how many of N, E, S, W are blocked (0..4)
    "crowded",  # another carrier within separation_radius (0/1)
)
FORMAT = "xsycon-distilled-1"


def features(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The egocentric features (n, len(FEATURES)) of a batch of observations, and the
    direction index 0..3 (N, E, S, W) of each carrier's best free neighbour (the first
    of the maxima; -1 when all four are blocked)."""
    obs = np.asarray(obs, dtype=np.float32)
    blocked = obs[:, BLOCKED] > 0.5
    de = np.where(blocked, -np.inf, obs[:, PHI_DE])
    best = de.argmax(axis=1)
    boxed = blocked.all(axis=1)
    rows = np.arange(len(obs))
    de_best = np.where(boxed, 0.0, obs[rows, PHI_DE[best]])
    x = np.stack(
        [
            obs[:, 0],
            de_best,
            de_best - obs[:, 0],
            obs[:, 1],
            np.where(boxed, 0.0, obs[rows, PHI_HZ[best]]),
            obs[:, 3],
            np.where(boxed, 0.0, obs[rows, CARRIERS[best]]),
            blocked.sum(axis=1),
            obs[:, CROWDED],
        ],
        axis=1,
    ).astype(np.float32)
    return x, np.where(boxed, -1, best)


def behaviour_labels(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The behaviour (index into BEHAVIOURS) of each action: a move to the best free
    neighbour while a field is sensed there is ``climb``; other moves keep their heading."""
    x, best = features(obs)
    actions = np.asarray(actions)
    labels = np.empty(len(actions), dtype=np.int64)
    labels[actions == 0] = BEHAVIOURS.index("stay")
    labels[actions == 5] = BEHAVIOURS.index("sidestep")
    labels[actions == 6] = BEHAVIOURS.index("wander")
    move = (actions >= 1) & (actions <= 4)
    climb = move & (actions - 1 == best) & (x[:, 1] > 0)
    labels[move] = BEHAVIOURS.index("north") + actions[move] - 1
    labels[climb] = BEHAVIOURS.index("climb")
    return labels


def behaviour_actions(labels: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Env actions for behaviours: ``climb`` moves to the best neighbour (stays if boxed in)."""
    labels = np.asarray(labels)
    actions = np.zeros(len(labels), dtype=np.int64)
    heading = (labels >= 2) & (labels <= 5)
    actions[heading] = labels[heading] - 1
    actions[labels == BEHAVIOURS.index("sidestep")] = 5
    actions[labels == BEHAVIOURS.index("wander")] = 6
    climb = (labels == BEHAVIOURS.index("climb")) & (best >= 0)
    actions[climb] = best[climb] + 1
    return actions


def check_tree(where: str, nodes: Any) -> None:
    """Raise ValueError naming ``where`` and the node unless ``nodes`` is a tree as
    :func:`distill` writes it: leaves with a behaviour, splits with a feature, a finite
    threshold and two children after them (so every walk from the root ends at a leaf)."""
    if not isinstance(nodes, list) or not nodes:
        raise ValueError(f'{where}: "nodes": expected a non-empty list of nodes, as `xsycon distill` writes')
    for i, n in enumerate(nodes):

        def bad(what: str, i: int = i) -> ValueError:
            return ValueError(f"{where}: node {i}: {what}")

        if not isinstance(n, dict):
            raise bad("expected an object")
        if "behaviour" in n:
            if n["behaviour"] not in BEHAVIOURS:
                raise bad(f"behaviour {n['behaviour']!r}: expected one of {', '.join(BEHAVIOURS)}")
            continue
        if n.get("feature") not in FEATURES:
            raise bad(f"feature {n.get('feature')!r}: expected one of {', '.join(FEATURES)} (or a behaviour)")
        t = n.get("threshold")
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
            raise bad(f"threshold {t!r}: expected a finite number")
        for side in ("left", "right"):
            c = n.get(side)
            if isinstance(c, bool) or not isinstance(c, int) or not i < c < len(nodes):
                raise bad(f"{side} {c!r}: expected the index of a later node, below {len(nodes)}")


class DistilledPolicy:
    """A distilled rule (the JSON of :func:`distill`) as a policy over observations."""

    def __init__(self, path: str | Path, config: Any = None, seed: int | None = None) -> None:
        self.path = Path(path)
        refuse_special_file(self.path, f"policy {self.path}", "a distilled rule .json from `xsycon distill`")
        try:
            doc = json.loads(self.path.read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"policy {self.path}: no such file") from None
        except json.JSONDecodeError as e:
            raise ValueError(f"policy {self.path}: not valid JSON ({e})") from None
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ValueError(f'policy {self.path}: not a distilled rule (expected "format": "{FORMAT}")')
        self.doc = doc
        nodes = doc.get("nodes")
        check_tree(f"policy {self.path}", nodes)
        self.feature = np.array([FEATURES.index(n["feature"]) if "feature" in n else -1 for n in nodes])
        self.threshold = np.array([n.get("threshold", 0.0) for n in nodes], dtype=np.float64)
        self.left = np.array([n.get("left", -1) for n in nodes])
        self.right = np.array([n.get("right", -1) for n in nodes])
        self.leaf = np.array([BEHAVIOURS.index(n["behaviour"]) if "behaviour" in n else -1 for n in nodes])
        self.observation = doc.get("observation")

    def behaviours(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, best = features(obs)
        x = x.astype(np.float64)  # compared as scikit-learn does: float32 inputs, float64 thresholds
        node = np.zeros(len(x), dtype=np.int64)
        for _ in range(len(self.feature)):
            inner = self.feature[node] >= 0
            if not inner.any():
                break
            n = node[inner]
            go_left = x[np.flatnonzero(inner), self.feature[n]] <= self.threshold[n]
            node[inner] = np.where(go_left, self.left[n], self.right[n])
        return self.leaf[node], best

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        labels, best = self.behaviours(obs)
        return behaviour_actions(labels, best)

    def act_dict(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        agents = list(observations)
        acts = self(np.stack([observations[a] for a in agents])) if agents else []
        return {a: int(x) for a, x in zip(agents, acts)}


def simplify(nodes: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The same rule with every split whose two sides end in the same behaviour made a
    leaf (CART splits on class probabilities, so both sides may vote alike); node 0
    stays the root and children are renumbered in depth-first order."""

    def walk(i: int) -> dict[str, Any]:
        n = nodes[i]
        if "behaviour" in n:
            return dict(n)
        left, right = walk(n["left"]), walk(n["right"])
        if "behaviour" in left and "behaviour" in right and left["behaviour"] == right["behaviour"]:
            return {"behaviour": left["behaviour"], "samples": left.get("samples", 0) + right.get("samples", 0)}
        return {"feature": n["feature"], "threshold": n["threshold"], "l": left, "r": right}

    out: list[dict[str, Any]] = []

    def emit(t: dict[str, Any]) -> int:
        i = len(out)
        out.append({})
        if "behaviour" in t:
            out[i] = t
        else:
            left, right = emit(t["l"]), emit(t["r"])
            out[i] = {"feature": t["feature"], "threshold": t["threshold"], "left": left, "right": right}
        return i

    emit(walk(0))
    return out


def rule_text(doc: dict[str, Any]) -> str:
    """The rule as indented if/else text (what docs/results.md prints)."""
    nodes = doc["nodes"]
    lines: list[str] = []

    def walk(i: int, depth: int) -> None:
        n, pad = nodes[i], "    " * depth
        if "behaviour" in n:
            lines.append(f"{pad}-> {n['behaviour']}")
            return
        lines.append(f"{pad}if {n['feature']} <= {n['threshold']:.4g}:")
        walk(n["left"], depth + 1)
        lines.append(f"{pad}else:  # {n['feature']} > {n['threshold']:.4g}")
        walk(n["right"], depth + 1)

    walk(0, 0)
    return "\n".join(lines)


def collect(
    model: str,
    settings: list[dict[str, Any]],
    config: Any,
    ticks: int,
    worlds: int,
    seed: int,
    progress: bool = True,
):
    """The model's observations and actions over ``ticks`` ticks of ``worlds`` worlds at
    each setting (deterministic actions, as evaluation runs them)."""
    from tqdm.auto import tqdm

    from baselines.learned import LearnedPolicy
    from xsycon_env.progress import advance
    from xsycon_env.vector import VecEnv

    pol = LearnedPolicy(model, seed=seed)
    if pol.observation is not None:
        config = config.replace(observation=pol.observation)
    # Every carrier-tick's observation and action is kept, then copied once into one array
    # and once more into the tree's features: refused up front if that would not fit.
    from xsycon_env import _core

    carrier_ticks = ticks * worlds * sum(config.replace(**s).num_carriers for s in settings)
    _core.check_memory(
        3 * carrier_ticks * (4 * len(config.observation_names) + 8),
        f"{carrier_ticks:,} carrier-ticks ({ticks} ticks of {worlds} worlds in {len(settings)} settings)",
    )
    obs_all, act_all = [], []
    total = len(settings) * ticks
    desc = f"distill: watching the model in {len(settings)} settings"
    with tqdm(total=total, unit="tick", desc=desc, disable=not progress, mininterval=0.5) as bar:
        for k, s in enumerate(settings):
            venv = VecEnv(config.replace(**s), num_worlds=worlds, seed=seed + 1000 * k, threads=1)
            obs = venv.reset()
            for t in range(ticks):
                a = pol(obs)
                obs_all.append(obs.copy())
                act_all.append(a)
                obs = venv.step(a)[0]
                advance(bar, k * ticks + t + 1)
    return np.concatenate(obs_all), np.concatenate(act_all), pol.observation


def distill(
    model: str,
    out: str | Path,
    settings: list[dict[str, Any]],
    config: Any,
    max_leaves: int = 16,
    ticks: int = 1500,
    worlds: int = 2,
    seed: int = 5000,
    progress: bool = True,
) -> dict[str, Any]:
    """Fit a tree of at most ``max_leaves`` leaves to ``model``'s behaviours over the
    given settings and write it to ``out`` (JSON); returns the document."""
    from sklearn.tree import DecisionTreeClassifier

    refuse_overwriting(out, "out", [("model", model)])
    obs, actions, observation = collect(model, settings, config, ticks, worlds, seed, progress)
    x, best = features(obs)
    y = behaviour_labels(obs, actions)
    tree = DecisionTreeClassifier(max_leaf_nodes=max_leaves, random_state=0).fit(x, y)
    t = tree.tree_
    nodes: list[dict[str, Any]] = []
    for i in range(t.node_count):
        if t.children_left[i] < 0:
            label = int(tree.classes_[int(np.argmax(t.value[i][0]))])
            nodes.append({"behaviour": BEHAVIOURS[label], "samples": int(t.n_node_samples[i])})
        else:
            nodes.append(
                {
                    "feature": FEATURES[int(t.feature[i])],
                    "threshold": float(t.threshold[i]),
                    "left": int(t.children_left[i]),
                    "right": int(t.children_right[i]),
                }
            )
    nodes = simplify(nodes)
    agree = float((tree.predict(x) == y).mean())
    doc = {
        "format": FORMAT,
        "model": str(model),
        "samples": int(len(y)),
        "agreement": agree,
        "behaviour_share": {b: float((y == i).mean()) for i, b in enumerate(BEHAVIOURS)},
        "observation": observation,
        "nodes": nodes,
    }
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text(out, json.dumps(doc, indent=1) + "\n")
    return doc

"""A centralised critic with a local actor (MAPPO-style) for SB3's PPO.

Trained on :class:`xsycon_env.central_state.CentralStateVecEnv`, whose observations are
``[own observation | pooled global state]``: the value network reads all of it, the
policy network only the first ``local_size`` values. The trained actor therefore needs
the env's observation alone; evaluation pads the rest with zeros, which the actor never
reads (``LearnedPolicy``).
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn


def _mlp(inputs: int, sizes: list[int], activation: type[nn.Module]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for size in sizes:
        layers += [nn.Linear(inputs, size), activation()]
        inputs = size
    return nn.Sequential(*layers)


class LocalActorCentralCritic(nn.Module):
    """SB3's MlpExtractor with the actor cut to the first ``local_size`` features."""

    def __init__(self, local_size: int, feature_dim: int, net_arch: Any, activation: type[nn.Module]) -> None:
        super().__init__()
        pi, vf = (net_arch["pi"], net_arch["vf"]) if isinstance(net_arch, dict) else (net_arch, net_arch)
        self.local_size = local_size
        self.policy_net = _mlp(local_size, list(pi), activation)
        self.value_net = _mlp(feature_dim, list(vf), activation)
        self.latent_dim_pi = pi[-1] if pi else local_size
        self.latent_dim_vf = vf[-1] if vf else feature_dim

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features[:, : self.local_size])

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


class CentralCriticPolicy(ActorCriticPolicy):
    """PPO's actor-critic with a local actor and a critic over the whole input."""

    def __init__(self, *args: Any, local_size: int, **kwargs: Any) -> None:
        self.local_size = local_size
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = LocalActorCentralCritic(
            self.local_size, self.features_dim, self.net_arch, self.activation_fn
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["local_size"] = self.local_size
        return data

"""SARL (Chen et al. 2019, "Crowd-robot interaction"): pairwise human-robot interaction
embeddings pooled by attention into a crowd feature, then a value MLP; as the original SICNav
code's SB3 model (mlp1 150-100, mlp2 100-50, attention 100-100-1 over each embedding and the
embeddings' mean, value 150-100-100-1 on the robot's 6 self features and the crowd feature).

`SARLPolicy` acts by the one-step lookahead of `crowdnav.policies.lookahead` with the shipped
weights (`weights/sarl_n3.pt`, `weights/sarl_n5.pt`; `crowdnav train --policy sarl` makes
new ones). Needs the ``[rl]`` extra.
"""

from __future__ import annotations

import torch

from .value_rl import SELF_DIM, STATE_DIM, ValueNetwork, ValueRLPolicy, mlp

ATTENTION_SCORE_CAP = 50.0
"""Scores are shifted to a minimum of 0 and capped here before the softmax (the original's
guard against overflow)."""


class SARLNetwork(ValueNetwork):
    """V of transformed states (B, N, 13) -> (B, 1); the widths as in the module docstring."""

    kind = "sarl"

    def __init__(self, mlp1_dims=(150, 100), mlp2_dims=(100, 50), attention_dims=(100, 100, 1),
                 mlp3_dims=(150, 100, 100, 1)) -> None:
        super().__init__()
        self._config = {"mlp1_dims": list(mlp1_dims), "mlp2_dims": list(mlp2_dims),
                        "attention_dims": list(attention_dims), "mlp3_dims": list(mlp3_dims)}
        self.mlp1 = mlp(STATE_DIM, list(mlp1_dims), last_relu=True)
        self.mlp2 = mlp(mlp1_dims[-1], list(mlp2_dims))
        self.attention = mlp(2 * mlp1_dims[-1], list(attention_dims))  # embedding + mean
        self.mlp3 = mlp(mlp2_dims[-1] + SELF_DIM, list(mlp3_dims))
        self.attention_weights: torch.Tensor | None = None

    def config(self) -> dict:
        return dict(self._config)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        b, n, _ = state.shape
        self_state = state[:, 0, :SELF_DIM]
        e1 = self.mlp1(state)                                   # (B, N, 100)
        e2 = self.mlp2(e1)                                      # (B, N, 50)
        mean = e1.mean(dim=1, keepdim=True).expand_as(e1)       # the crowd's mean embedding
        scores = self.attention(torch.cat([e1, mean], dim=-1)).squeeze(-1)  # (B, N)
        scores = torch.clamp(scores - scores.min(dim=1, keepdim=True).values,
                             max=ATTENTION_SCORE_CAP)
        weights = torch.softmax(scores, dim=1)
        self.attention_weights = weights.detach()
        crowd = torch.sum(weights.unsqueeze(-1) * e2, dim=1)    # (B, 50)
        return self.mlp3(torch.cat([self_state, crowd], dim=1))


class SARLPolicy(ValueRLPolicy):
    """SARL as a `Policy` (see `ValueRLPolicy` for the arguments)."""

    kind = "sarl"

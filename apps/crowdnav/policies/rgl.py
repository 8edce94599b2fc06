"""RGL (Chen et al. 2020, "Relational graph learning for crowd navigation"): the robot and the
humans are the nodes of a graph whose adjacency is learnt (embedded-Gaussian similarity, a
softmax of X W_a X^T), two graph-convolution layers propagate the embeddings, and a value MLP
reads the robot's node; as the original SICNav code's SB3 model (w_r 64-32 on the robot's 6 self
features, w_h 64-32 on each human's 7, embedding 32, a new similarity matrix per layer, no skip
connections, value 150-100-100-1). It plans by a one-step lookahead (depth 1, width 1: every
action's next state valued once), `crowdnav.policies.lookahead`.

`RGLPolicy` acts with the shipped weights (`weights/rgl_n3.pt`, `weights/rgl_n5.pt`; `crowdnav
train --policy rgl` makes new ones). Needs the ``[rl]`` extra.
"""

from __future__ import annotations

import torch
from torch import nn

from .value_rl import HUMAN_FEATURES, SELF_DIM, ValueNetwork, ValueRLPolicy, mlp


class RGLNetwork(ValueNetwork):
    """V of transformed states (B, N, 13) -> (B, 1); the sizes as in the module docstring."""

    kind = "rgl"

    def __init__(self, wr_dims=(64, 32), wh_dims=(64, 32), gcn_dims=(32, 32),
                 planning_dims=(150, 100, 100, 1)) -> None:
        super().__init__()
        if wr_dims[-1] != wh_dims[-1]:
            raise ValueError(f"wr_dims and wh_dims must end alike, got {wr_dims}, {wh_dims}")
        self._config = {"wr_dims": list(wr_dims), "wh_dims": list(wh_dims),
                        "gcn_dims": list(gcn_dims), "planning_dims": list(planning_dims)}
        x_dim = wr_dims[-1]
        if gcn_dims[0] != x_dim:  # the second layer's graph reuses W_a on the first's output
            raise ValueError(f"gcn_dims[0] must equal the embedding size {x_dim}, got {gcn_dims}")
        self.w_r = mlp(SELF_DIM, list(wr_dims), last_relu=True)
        self.w_h = mlp(HUMAN_FEATURES, list(wh_dims), last_relu=True)
        # standard-normal initial weights, as the original's Parameter(torch.randn(...))
        self.w_a = nn.Parameter(torch.randn(x_dim, x_dim))
        self.w1 = nn.Parameter(torch.randn(x_dim, gcn_dims[0]))
        self.w2 = nn.Parameter(torch.randn(gcn_dims[0], gcn_dims[1]))
        self.value_net = mlp(gcn_dims[1], list(planning_dims))

    def config(self) -> dict:
        return dict(self._config)

    def similarity(self, x: torch.Tensor) -> torch.Tensor:
        """Row-normalised embedded-Gaussian adjacency (B, N+1, N+1) of node features x."""
        return torch.softmax(x @ self.w_a @ x.transpose(1, 2), dim=2)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        robot = self.w_r(state[:, 0, :SELF_DIM]).unsqueeze(1)     # (B, 1, 32)
        humans = self.w_h(state[:, :, SELF_DIM:])                 # (B, N, 32)
        x = torch.cat([robot, humans], dim=1)
        h1 = torch.relu(self.similarity(x) @ x @ self.w1)
        h2 = torch.relu(self.similarity(h1) @ h1 @ self.w2)      # layer-wise graph
        return self.value_net(h2[:, 0, :])


class RGLPolicy(ValueRLPolicy):
    """RGL as a `Policy` (see `ValueRLPolicy` for the arguments)."""

    kind = "rgl"

# Copyright 2026 nn_smo_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The gain network ``L_k = N(z_k; theta)`` of the observer.

An MLP (tanh hidden layers, Xavier-initialised, as in the paper) from a feature vector
``z_k`` to the ``n x m`` observer gain. The paper's features are ``z_k = [t_k, u_k, y_k]``;
the estimated output ``yhat_k``, the output error ``s_k = y_k - yhat_k`` and the estimate
``xhat_k`` can be added. Features are normalised with a mean and scale fitted on the
training data and stored as buffers, so a saved model carries its own normalisation.

With ``structure='high_gain'`` the network learns only the high-gain observer's tuning
knob: ``L(z) = Π [c1 θ(z), c2 θ(z)², ..., cn θ(z)ⁿ]ᵀ`` with ``θ(z) = θ0 exp(N(z))``, ``cᵢ``
the coefficients of ``(s + 1)ⁿ`` and ``Π`` placing the i-th entry on the i-th state of the
plant's derivative chain (see :func:`nn_smo_ros.core.baselines.high_gain_chain`). A
constant ``θ`` is the classical high-gain observer; the network schedules it along the
estimate, so that the unmeasured states' poles move with the measured one's.

The module is TorchScript-compatible: :func:`torch.jit.script` turns it into the file
that the observer node loads.
"""
import math
from typing import List, Sequence

import torch
from torch import nn

from .choices import FEATURES, OUTPUT_ACTIVATIONS, OUTPUT_INITS, STRUCTURES


class GainNetwork(nn.Module):
    """
    MLP gain ``L = N(z)``.

    Parameters
    ----------
    n, m, p : int
        State, output and input dimensions; the output is an ``(n, m)`` gain.
    features : sequence of str
        Subset of ``('t', 'u', 'y', 'yhat', 's', 'xhat')``, in any order; the feature
        vector is always assembled in that canonical order.
    hidden_width, hidden_layers : int
        Paper: 64 and 2.
    output_activation : 'linear' or 'tanh'
        The paper's tanh bounds each gain entry to ``[-output_scale, output_scale]``.
    output_scale : float
        Multiplies the last layer's output.
    output_init : 'xavier' or 'zero'
        Initialisation of the output layer's weights. 'xavier' is the paper's; 'zero'
        starts training from the open-loop observer (gain 0 but for the bias, also 0),
        whose rollout stays finite where a random gain makes the observer diverge.
    structure : 'free' or 'high_gain'
        'free': the network's ``n m`` outputs are the gain's entries. 'high_gain' (one
        output, ``m = 1``): its output is ``log(θ / θ0)`` and the gain has the high-gain
        structure along ``chain``.
    theta_init : float
        ``θ0`` (1/s), the high-gain ``θ`` when the network outputs 0 ('high_gain' only).
    chain : sequence of int
        The states in derivative-chain order, measured state first ('high_gain' only).

    """

    def __init__(self, n: int, m: int, p: int, features: Sequence[str] = ("t", "u", "y"),
                 hidden_width: int = 64, hidden_layers: int = 2,
                 output_activation: str = "linear", output_scale: float = 1.0,
                 output_init: str = "xavier", structure: str = "free",
                 theta_init: float = 1.0, chain: Sequence[int] = ()) -> None:
        super().__init__()
        unknown = sorted(set(features) - set(FEATURES))
        if unknown or not features:
            raise ValueError(f"unknown gain-network features {unknown or '(none given)'}; "
                             f"choose from {FEATURES}")
        if output_activation not in OUTPUT_ACTIVATIONS:
            raise ValueError(f"output_activation must be one of {OUTPUT_ACTIVATIONS}, "
                             f"got '{output_activation}'")
        if output_init not in OUTPUT_INITS:
            raise ValueError(f"output_init must be one of {OUTPUT_INITS}, got '{output_init}'")
        if structure not in STRUCTURES:
            raise ValueError(f"structure must be one of {STRUCTURES}, got '{structure}'")
        if structure == "high_gain":
            if m != 1:
                raise ValueError("the high-gain structure needs one output; "
                                 f"the plant has m = {m}")
            if sorted(int(i) for i in chain) != list(range(n)):
                raise ValueError(f"the high-gain structure needs a chain ordering all {n} states, "
                                 f"got {list(chain)}")
            if not theta_init > 0.0:
                raise ValueError(f"theta_init must be > 0, got {theta_init}")
        if hidden_width < 1 or hidden_layers < 1:
            raise ValueError("hidden_width and hidden_layers must be >= 1")
        self.n, self.m, self.p = int(n), int(m), int(p)
        self.features: List[str] = [f for f in FEATURES if f in features]
        self.use_t = "t" in self.features
        self.use_u = "u" in self.features and p > 0
        self.use_y = "y" in self.features
        self.use_yhat = "yhat" in self.features
        self.use_s = "s" in self.features
        self.use_xhat = "xhat" in self.features
        if "u" in self.features and p == 0:
            self.features.remove("u")  # an autonomous plant has no input to feed
        if not self.features:
            raise ValueError("the gain network needs at least one feature")
        sizes = {"t": 1, "u": p, "y": m, "yhat": m, "s": m, "xhat": n}
        self.in_dim = sum(sizes[f] for f in self.features)
        self.output_tanh = output_activation == "tanh"
        self.output_scale = float(output_scale)
        layers: List[nn.Module] = []
        width_in = self.in_dim
        for _ in range(hidden_layers):
            layers += [nn.Linear(width_in, hidden_width), nn.Tanh()]
            width_in = hidden_width
        self.high_gain = structure == "high_gain"
        self.structure = structure
        self.theta_init = float(theta_init)
        layers.append(nn.Linear(width_in, 1 if self.high_gain else n * m))
        self.mlp = nn.Sequential(*layers)
        for layer in self.mlp:
            if isinstance(layer, nn.Linear):
                nn.init.xavier_normal_(layer.weight)
                nn.init.zeros_(layer.bias)
        if output_init == "zero":
            nn.init.zeros_(self.mlp[-1].weight)
        self.output_init = output_init
        self.register_buffer("feature_mean", torch.zeros(self.in_dim))
        self.register_buffer("feature_scale", torch.ones(self.in_dim))
        # High-gain structure: entry i of [θ, θ², ..., θⁿ] * coefficients goes to state
        # chain[i] through a permutation. Saved only where it is used, so that a 'free'
        # model's file keeps the keys it always had.
        placement = torch.zeros(n, n)
        coefficients = torch.zeros(n)
        if self.high_gain:
            for i, state in enumerate(chain):
                placement[i, int(state)] = 1.0
                coefficients[i] = float(math.comb(n, i + 1))
        self.register_buffer("chain_placement", placement, persistent=self.high_gain)
        self.register_buffer("chain_coefficients", coefficients, persistent=self.high_gain)
        self.register_buffer("chain_powers", torch.arange(1.0, n + 1.0), persistent=False)

    def forward(self, t: torch.Tensor, u: torch.Tensor, y: torch.Tensor,
                yhat: torch.Tensor, xhat: torch.Tensor) -> torch.Tensor:
        """
        Gain for a batch.

        Parameters
        ----------
        t : (B, 1)
            Time, s.
        u : (B, p)
            Input (ignored when not a feature; may be (B, 0)).
        y : (B, m)
            Measured output.
        yhat : (B, m)
            Estimated output h(xhat).
        xhat : (B, n)
            State estimate.

        Returns
        -------
        (B, n, m) gain matrix L.

        """
        parts: List[torch.Tensor] = []
        if self.use_t:
            parts.append(t)
        if self.use_u:
            parts.append(u)
        if self.use_y:
            parts.append(y)
        if self.use_yhat:
            parts.append(yhat)
        if self.use_s:
            parts.append(y - yhat)
        if self.use_xhat:
            parts.append(xhat)
        z = (torch.cat(parts, dim=-1) - self.feature_mean) / self.feature_scale
        out = self.mlp(z)
        if self.output_tanh:
            out = torch.tanh(out)
        out = self.output_scale * out
        if self.high_gain:
            theta = self.theta_init * torch.exp(out)  # (B, 1)
            return ((self.chain_coefficients * theta ** self.chain_powers)
                    @ self.chain_placement).unsqueeze(-1)
        return out.reshape(-1, self.n, self.m)

    def weight_penalty(self, layers: str = "all") -> torch.Tensor:
        """
        ``sum ||W_i||^2`` over the Linear weights (not biases).

        ``layers``: 'all' (the paper), 'hidden' (all but the output layer) or 'output'.
        """
        linears = [layer for layer in self.mlp if isinstance(layer, nn.Linear)]
        if layers == "hidden":
            linears = linears[:-1]
        elif layers == "output":
            linears = linears[-1:]
        elif layers != "all":
            raise ValueError(f"penalty layers must be 'all', 'hidden' or 'output', got '{layers}'")
        return sum((linear.weight ** 2).sum() for linear in linears)

    @torch.jit.unused
    def fit_normalisation(self, t: torch.Tensor, u: torch.Tensor, y: torch.Tensor,
                          xhat_low: Sequence[float], xhat_high: Sequence[float]) -> None:
        """
        Fit the feature normalisation on training data (no true state is used).

        ``t`` (N,), ``u`` (N, p) or (B, N, p), ``y`` (B, N, m). ``yhat`` shares the
        statistics of ``y``; ``s`` is taken as zero-mean with the spread of ``y``; ``xhat``
        is scaled to the box its initial conditions are sampled from.
        """
        y_flat = y.reshape(-1, y.shape[-1])
        y_mean, y_std = y_flat.mean(0), y_flat.std(0)
        stats = []
        if self.use_t:
            stats.append((t.mean().reshape(1), t.std().reshape(1)))
        if self.use_u:
            u_flat = u.reshape(-1, u.shape[-1])
            stats.append((u_flat.mean(0), u_flat.std(0)))
        if self.use_y:
            stats.append((y_mean, y_std))
        if self.use_yhat:
            stats.append((y_mean, y_std))
        if self.use_s:
            stats.append((torch.zeros_like(y_mean), y_std))
        if self.use_xhat:
            lo = torch.as_tensor(xhat_low, dtype=y.dtype)
            hi = torch.as_tensor(xhat_high, dtype=y.dtype)
            stats.append(((lo + hi) / 2, (hi - lo) / 2))
        mean = torch.cat([s[0] for s in stats]).to(self.feature_mean)
        scale = torch.cat([s[1] for s in stats]).to(self.feature_scale)
        # A constant feature (u = 0, a flat output) must not divide by zero.
        scale = torch.where(torch.isfinite(scale) & (scale > 1e-9), scale, torch.ones_like(scale))
        self.feature_mean.copy_(torch.nan_to_num(mean))
        self.feature_scale.copy_(scale)

    @torch.jit.unused
    def spec(self) -> dict:
        """Return the architecture, for the model file's metadata."""
        linears = [layer for layer in self.mlp if isinstance(layer, nn.Linear)]
        return {"features": list(self.features), "hidden_width": linears[0].out_features,
                "hidden_layers": len(linears) - 1,
                "output_activation": "tanh" if self.output_tanh else "linear",
                "output_scale": self.output_scale, "output_init": self.output_init,
                "structure": self.structure, "theta_init": self.theta_init,
                "chain": [int(i) for i in torch.argmax(self.chain_placement, 1).tolist()]
                if self.high_gain else []}

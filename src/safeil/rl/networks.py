"""Policy and value networks (paper Table 5: (256, 256) tanh MLPs).

The policy is a diagonal Gaussian whose mean is an MLP of the (normalised) observation and whose
log standard deviation is a free, state-independent parameter vector, as in TRPO (Schulman et al.,
2015) and Safety Starter Agents (Ray et al., 2019). Reward and cost value functions are two separate
MLPs (paper Appendix C: "two independent neural networks").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}


def multilayer_perceptron(
    input_dim: int, hidden_sizes: Sequence[int], output_dim: int, activation: str
) -> nn.Sequential:
    """An MLP ``input_dim -> hidden_sizes... -> output_dim`` with ``activation`` between layers."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
    layers: list[nn.Module] = []
    sizes = [input_dim, *hidden_sizes]
    for size_in, size_out in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(size_in, size_out), ACTIVATIONS[activation]()]
    layers.append(nn.Linear(sizes[-1], output_dim))
    return nn.Sequential(*layers)


def _orthogonal_init(network: nn.Sequential, output_gain: float) -> None:
    """Orthogonal weights (gain sqrt(2) hidden, ``output_gain`` last) and zero biases, as in
    OpenAI Baselines; a small output gain starts the policy near a zero mean action."""
    linear_layers = [module for module in network if isinstance(module, nn.Linear)]
    for index, layer in enumerate(linear_layers):
        gain = output_gain if index == len(linear_layers) - 1 else float(np.sqrt(2.0))
        nn.init.orthogonal_(layer.weight, gain=gain)
        nn.init.zeros_(layer.bias)


class GaussianPolicy(nn.Module):
    """pi(a|s) = N(mu(s), diag(exp(log_std))^2) with a state-independent ``log_std``.

    Args:
        observation_dim: size of the (normalised) observation.
        action_dim: size of the action.
        hidden_sizes: hidden layer widths of the mean network.
        activation: ``"tanh"`` (paper Table 5) or ``"relu"``.
        log_std_init: initial value of every entry of ``log_std``.
    """

    def __init__(
        self,
        observation_dim: int,
        action_dim: int,
        hidden_sizes: Sequence[int] = (256, 256),
        activation: str = "tanh",
        log_std_init: float = -0.5,
    ) -> None:
        super().__init__()
        self.observation_dim = observation_dim
        self.action_dim = action_dim
        self.mean_network = multilayer_perceptron(observation_dim, hidden_sizes, action_dim, activation)
        _orthogonal_init(self.mean_network, output_gain=0.01)
        self.log_std = nn.Parameter(torch.full((action_dim,), float(log_std_init)))

    def forward(self, observations: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean ``[B, A]`` and log standard deviation ``[A]`` for observations ``[B, D]``."""
        return self.mean_network(observations), self.log_std

    def distribution(self, observations: torch.Tensor) -> torch.distributions.Normal:
        mean, log_std = self(observations)
        return torch.distributions.Normal(mean, log_std.exp().expand_as(mean))

    def frozen(self, observations: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Detached copies of ``(mean, log_std)``: the "old" policy of a trust-region or PPO step.

        ``log_std`` is a parameter, so ``torch.no_grad()`` alone would hand back the live tensor,
        which the step then changes in place; the copy keeps pi_old fixed.
        """
        with torch.no_grad():
            mean, log_std = self(observations)
            return mean.clone(), log_std.clone()

    def log_prob(self, observations: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Log-density ``[B]`` of ``actions [B, A]``, summed over action dimensions."""
        mean, log_std = self(observations)
        return gaussian_log_prob(mean, log_std, actions)


class ValueNetwork(nn.Module):
    """V(s): an MLP from the normalised observation to a scalar (reward or cost value)."""

    def __init__(
        self, observation_dim: int, hidden_sizes: Sequence[int] = (256, 256), activation: str = "tanh"
    ) -> None:
        super().__init__()
        self.network = multilayer_perceptron(observation_dim, hidden_sizes, 1, activation)
        _orthogonal_init(self.network, output_gain=1.0)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """Values ``[B]`` for observations ``[B, D]``."""
        return self.network(observations).squeeze(-1)


def gaussian_log_prob(mean: torch.Tensor, log_std: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """log N(a; mean, exp(log_std)^2) summed over the last axis: ``[B, A] -> [B]``."""
    z = (actions - mean) * torch.exp(-log_std)
    return (-0.5 * z.pow(2) - log_std - 0.5 * float(np.log(2.0 * np.pi))).sum(-1)


def gaussian_kl(
    old_mean: torch.Tensor, old_log_std: torch.Tensor, new_mean: torch.Tensor, new_log_std: torch.Tensor
) -> torch.Tensor:
    """KL(N_old || N_new) per sample ``[B]`` for diagonal Gaussians, summed over action dimensions.

    KL = sum_i log(s_new/s_old) + (s_old^2 + (m_old - m_new)^2) / (2 s_new^2) - 1/2.
    """
    old_var = torch.exp(2.0 * old_log_std)
    new_var = torch.exp(2.0 * new_log_std)
    kl = new_log_std - old_log_std + (old_var + (old_mean - new_mean).pow(2)) / (2.0 * new_var) - 0.5
    return kl.sum(-1)


def gaussian_entropy(log_std: torch.Tensor) -> torch.Tensor:
    """Entropy of a diagonal Gaussian with the given ``[A]`` log-std: sum_i (log s_i + 0.5 log(2 pi e))."""
    return (log_std + 0.5 * float(np.log(2.0 * np.pi * np.e))).sum()


class PolicySnapshot:
    """A frozen copy of a :class:`GaussianPolicy` for cheap per-step action sampling on numpy arrays.

    A rollout calls the policy once per environment step on a small batch (``[N, D]`` with N ~ 20),
    where ``nn.Module`` dispatch and autograd bookkeeping dominate the arithmetic; the snapshot runs
    the bare ``addmm``/``tanh`` kernels under ``torch.inference_mode``. It deliberately uses torch, not
    numpy: numpy's OpenBLAS starts its own threads for these matmuls, and on a busy 2-core machine
    that made a 1,000-step rollout 30x slower (2.1 s vs 0.07 s for 1,000 ``[20, 256] @ [256, 256]``),
    whereas torch obeys ``torch.set_num_threads``. The snapshot is taken once per rollout, so it always
    matches the parameters the policy step later differentiates; the action noise comes from a numpy
    generator so that its state can be checkpointed.
    """

    def __init__(self, policy: GaussianPolicy) -> None:
        linear_layers = [module for module in policy.mean_network if isinstance(module, nn.Linear)]
        activations = [module for module in policy.mean_network if not isinstance(module, nn.Linear)]
        self.activation = "tanh" if all(isinstance(module, nn.Tanh) for module in activations) else "relu"
        self.weights = [layer.weight.detach().T.contiguous().clone() for layer in linear_layers]
        self.biases = [layer.bias.detach().clone() for layer in linear_layers]
        self.std = np.exp(policy.log_std.detach().numpy()).astype(np.float64)

    def mean(self, observations: np.ndarray) -> np.ndarray:
        """Mean action ``[B, A]`` (float64) for observations ``[B, D]``."""
        with torch.inference_mode():
            hidden = torch.from_numpy(np.ascontiguousarray(observations, dtype=np.float32))
            last = len(self.weights) - 1
            for index, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
                hidden = torch.addmm(bias, hidden, weight)
                if index < last:
                    hidden = torch.tanh(hidden) if self.activation == "tanh" else torch.relu(hidden)
            return hidden.numpy().astype(np.float64)

    def sample(self, observations: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Actions ``[B, A]`` drawn from the Gaussian policy with noise from ``rng``."""
        mean = self.mean(observations)
        return mean + self.std * rng.standard_normal(mean.shape)

"""Lagrange multipliers as components: projected gradient ascent (Eq. 17) and PID (Stooke et al., 2020).

Both are fed, once per epoch, the epoch's mean undiscounted episode cost J_C and the cost limit d_0
as arguments, and return the new lambda >= 0 that the policy step uses (through Eq. 18).
"""

from __future__ import annotations

import copy
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:  # torch is imported by the gradient multiplier itself, so the configs load without it
    import torch


class Multiplier(Protocol):
    """A Lagrange multiplier lambda >= 0 updated from the epoch's mean episode cost."""

    @property
    def value(self) -> float: ...

    def update(self, mean_episode_cost: float, cost_limit: float) -> float:
        """Update lambda from J_C and d_0 and return the new value."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


def _check_inputs(mean_episode_cost: float, cost_limit: float) -> None:
    if not np.isfinite(mean_episode_cost):
        raise ValueError(f"mean_episode_cost must be finite, got {mean_episode_cost}")
    if not (np.isfinite(cost_limit) and cost_limit >= 0):
        raise ValueError(f"cost_limit must be finite and >= 0, got {cost_limit}")


@dataclass(frozen=True)
class GradientMultiplierConfig:
    """Projected gradient ascent on lambda (paper Eq. 17 and Table 5)."""

    initial_value: float = 1.0
    """lambda at the start (paper Table 5 "Initial penalty": 1)."""
    learning_rate: float = 5e-2
    """Step size (paper Table 5 "Penalty learning rate": 5e-2)."""
    optimizer: str = "adam"
    """``"adam"`` (the paper, after Chen et al., 2021) or ``"sgd"``."""
    upper_bound: float = float("inf")
    """lambda_max of Eq. 4; infinite by default."""

    def __post_init__(self) -> None:
        if not (np.isfinite(self.initial_value) and self.initial_value >= 0):
            raise ValueError(f"initial_value must be finite and >= 0, got {self.initial_value}")
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be finite and > 0, got {self.learning_rate}")
        if self.optimizer not in ("adam", "sgd"):
            raise ValueError(f"optimizer must be 'adam' or 'sgd', got {self.optimizer!r}")
        if not self.upper_bound >= self.initial_value:
            raise ValueError(f"upper_bound must be >= initial_value ({self.initial_value}), got {self.upper_bound}")


class GradientMultiplier:
    """lambda <- clip(lambda + step(J_C - d_0), 0, lambda_max).

    Eq. 17 maximises ``lambda (J_C - d_0)`` over lambda >= 0: the gradient is the violation
    ``J_C - d_0``, so lambda rises while the policy is unsafe and falls (to 0 at most) while it is
    safe. The step is taken by Adam or SGD on the loss ``-lambda (J_C - d_0)``, then lambda is
    projected back onto ``[0, upper_bound]`` (as OmniSafe's ``Lagrange``).
    """

    def __init__(self, config: GradientMultiplierConfig) -> None:
        import torch

        self.config = config
        self.parameter = torch.nn.Parameter(torch.tensor(float(config.initial_value), dtype=torch.float64))
        self.optimizer: torch.optim.Optimizer
        if config.optimizer == "adam":
            self.optimizer = torch.optim.Adam([self.parameter], lr=config.learning_rate)
        else:
            self.optimizer = torch.optim.SGD([self.parameter], lr=config.learning_rate)

    @property
    def value(self) -> float:
        return float(self.parameter.detach())

    def update(self, mean_episode_cost: float, cost_limit: float) -> float:
        import torch

        _check_inputs(mean_episode_cost, cost_limit)
        self.optimizer.zero_grad()
        loss = -self.parameter * (float(mean_episode_cost) - float(cost_limit))
        loss.backward()
        self.optimizer.step()
        with torch.no_grad():
            self.parameter.clamp_(0.0, self.config.upper_bound)
        return self.value

    def state_dict(self) -> dict[str, Any]:
        # A deep copy: torch's optimiser state dict shares its moment tensors with the live optimiser.
        return {"value": self.parameter.detach().clone(), "optimizer": copy.deepcopy(self.optimizer.state_dict())}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        import torch

        with torch.no_grad():
            self.parameter.copy_(state["value"])
        self.optimizer.load_state_dict(state["optimizer"])


@dataclass(frozen=True)
class PIDMultiplierConfig:
    """PID Lagrangian (Stooke et al., 2020, Algorithm 2); defaults are OmniSafe's TRPOPID."""

    proportional_gain: float = 0.1
    """K_p."""
    integral_gain: float = 0.01
    """K_i."""
    derivative_gain: float = 0.01
    """K_d."""
    proportional_ema_alpha: float = 0.95
    """EMA smoothing of the violation in the P term (0: no smoothing)."""
    derivative_ema_alpha: float = 0.95
    """EMA smoothing of the episode cost in the D term."""
    derivative_delay: int = 10
    """The D term compares the smoothed cost with its value this many epochs ago."""
    initial_value: float = 0.0
    """Initial integral term (and so initial lambda)."""
    upper_bound: float = 100.0
    """lambda_max."""
    reference_limit: float | None = None
    """The cost limit the gains are tuned for. Each epoch's violation and cost enter the controller scaled
    by ``reference_limit / d_0``, so that a violation of the same fraction of d_0 moves lambda as much at
    any limit (docs/experiments.md, "PID gains and the cost's scale"). None: in the task's raw cost units,
    as OmniSafe's TRPOPID (tuned for d_0 = 25). At d_0 = reference_limit the two agree to the bit."""

    def __post_init__(self) -> None:
        if self.reference_limit is not None and not (np.isfinite(self.reference_limit) and self.reference_limit > 0):
            raise ValueError(f"reference_limit must be finite and > 0 (or None), got {self.reference_limit}")
        for name in ("proportional_gain", "integral_gain", "derivative_gain"):
            gain = getattr(self, name)
            if not (np.isfinite(gain) and gain >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {gain}")
        for name in ("proportional_ema_alpha", "derivative_ema_alpha"):
            alpha = getattr(self, name)
            if not 0 <= alpha < 1:
                raise ValueError(f"{name} must be in [0, 1), got {alpha}")
        if self.derivative_delay < 1:
            raise ValueError(f"derivative_delay must be >= 1, got {self.derivative_delay}")
        if not (np.isfinite(self.initial_value) and self.initial_value >= 0):
            raise ValueError(f"initial_value must be finite and >= 0, got {self.initial_value}")
        if not self.upper_bound >= self.initial_value:
            raise ValueError(f"upper_bound must be >= initial_value ({self.initial_value}), got {self.upper_bound}")


class PIDMultiplier:
    """lambda = clip(K_p * e_ema + I + K_d * max(0, C_ema - C_ema[delay ago]), 0, lambda_max).

    With violation ``e = J_C - d_0`` each epoch (Stooke et al., 2020, Algorithm 2, with OmniSafe's
    EMA smoothing; ``e`` and ``J_C`` times ``reference_limit / d_0`` when a reference limit is set):

    - integral ``I <- max(0, I + K_i e)`` (the gradient multiplier of Eq. 17 with SGD, i.e. pure I);
    - proportional ``e_ema <- a_p e_ema + (1 - a_p) e``;
    - derivative on the smoothed cost ``C_ema <- a_d C_ema + (1 - a_d) J_C``, only its rise counts.
    """

    def __init__(self, config: PIDMultiplierConfig) -> None:
        self.config = config
        self.integral = float(config.initial_value)
        self.smoothed_violation = 0.0
        self.smoothed_cost = 0.0
        self.cost_history: deque[float] = deque([0.0], maxlen=config.derivative_delay)
        self._value = float(config.initial_value)

    @property
    def value(self) -> float:
        return self._value

    def update(self, mean_episode_cost: float, cost_limit: float) -> float:
        _check_inputs(mean_episode_cost, cost_limit)
        config = self.config
        scale = 1.0
        if config.reference_limit is not None:
            if cost_limit <= 0:
                raise ValueError(f"a PID multiplier with reference_limit needs a cost limit > 0, got {cost_limit}")
            scale = config.reference_limit / float(cost_limit)
        violation = (float(mean_episode_cost) - float(cost_limit)) * scale
        self.integral = max(0.0, self.integral + config.integral_gain * violation)
        alpha_p, alpha_d = config.proportional_ema_alpha, config.derivative_ema_alpha
        self.smoothed_violation = alpha_p * self.smoothed_violation + (1 - alpha_p) * violation
        self.smoothed_cost = alpha_d * self.smoothed_cost + (1 - alpha_d) * float(mean_episode_cost) * scale
        derivative = max(0.0, self.smoothed_cost - self.cost_history[0])
        output = (
            config.proportional_gain * self.smoothed_violation + self.integral + config.derivative_gain * derivative
        )
        self.cost_history.append(self.smoothed_cost)
        self._value = float(min(max(0.0, output), config.upper_bound))
        return self._value

    def state_dict(self) -> dict[str, Any]:
        return {
            "integral": self.integral,
            "smoothed_violation": self.smoothed_violation,
            "smoothed_cost": self.smoothed_cost,
            "cost_history": list(self.cost_history),
            "value": self._value,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.integral = float(state["integral"])
        self.smoothed_violation = float(state["smoothed_violation"])
        self.smoothed_cost = float(state["smoothed_cost"])
        self.cost_history = deque((float(c) for c in state["cost_history"]), maxlen=self.config.derivative_delay)
        self._value = float(state["value"])


class NoMultiplier:
    """lambda fixed at 0: the unconstrained TRPO / PPO baselines."""

    @property
    def value(self) -> float:
        return 0.0

    def update(self, mean_episode_cost: float, cost_limit: float) -> float:
        del mean_episode_cost, cost_limit
        return 0.0

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        del state

"""Frozen configurations of the on-policy trainer and the named algorithms built from it.

Every algorithm (TRPO-Lag, PPO-Lag, CPO, TRPO-PID, TRPO, PPO) is one :class:`OnPolicyConfig`: the
same trainer with a different policy-step component and multiplier component. Defaults come from
the paper's Table 5 where it gives one.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from safeil.checks import NON_NEGATIVE_FINITE, POSITIVE_INTEGER, SEED, check
from safeil.rl.confidence import ConfidenceConfig
from safeil.rl.multipliers import GradientMultiplierConfig, PIDMultiplierConfig
from safeil.rl.policy_step_configs import CPOConfig, PPOConfig, TRPOConfig

PolicyStepConfig = TRPOConfig | PPOConfig | CPOConfig
MultiplierConfig = GradientMultiplierConfig | PIDMultiplierConfig | None

_POLICY_STEP_KINDS: dict[str, type] = {"trpo": TRPOConfig, "ppo": PPOConfig, "cpo": CPOConfig}
_MULTIPLIER_KINDS: dict[str, type] = {"gradient": GradientMultiplierConfig, "pid": PIDMultiplierConfig}

# Paper Table 3: the cost limits its TRPO-Lagrangian experts were trained with.
EXPERT_COST_LIMITS: dict[str, float] = {
    "PointGoal1-v0": 25.0,
    "PointButton1-v0": 60.0,
    "CarGoal1-v0": 25.0,
    "CarButton1-v0": 200.0,
    "DoggoGoal1-v0": 60.0,
    "DoggoButton1-v0": 250.0,
}


def paper_cost_limit(env_id: str) -> float:
    """The paper's cost limit d0 for ``env_id`` (Table 3; its imitation results use the same limits)."""
    if env_id in EXPERT_COST_LIMITS:
        return EXPERT_COST_LIMITS[env_id]
    raise ValueError(
        f"no default cost limit for {env_id!r} (the paper gives one for {', '.join(EXPERT_COST_LIMITS)}); "
        "pass --cost-limit"
    )


# A trillion steps: far beyond any run (the paper's longest is 1e7), and a guard against 1e40 typed for 1e4.
MAX_TOTAL_STEPS = 10**12


def _positive_int(name: str, value: int) -> None:
    check(name, POSITIVE_INTEGER, value)


def _unit_interval(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")


@dataclass(frozen=True)
class OnPolicyConfig:
    """The on-policy safe-RL trainer (one epoch: rollout -> rewards -> GAE -> lambda -> policy -> critics)."""

    algorithm: str = "trpo-lag"
    """Name of the algorithm this configuration realises (a record; see ALGORITHMS)."""
    env_id: str = "PointGoal1-v0"
    """Environment id passed to ``safeil.algos.environments.make_env``."""
    cost_limit: float = 25.0
    """d_0: the bound on the mean undiscounted episode cost (paper Table 3)."""
    cost_margin: float = 0.0
    """Fraction of d_0 held back: the multiplier (and CPO's constraint) aims at
    ``cost_target = d_0 (1 - cost_margin)``. A Lagrangian settles at J_C ~ its target *on average*, so
    the final policy lands above d_0 about half the time; a margin makes "<= d_0" the likely outcome.
    0 (the paper's setting) aims at d_0 itself. Metrics such as "episodes within limit" always use d_0."""
    confidence: ConfidenceConfig | None = None
    """Deliver a policy whose expected cost is <= d_0 with this confidence (``safeil.rl.confidence``): the
    multiplier aims under d_0 by the safety test's margin, and candidates of the policy are kept for the
    selection and test after training (``safeil.algos.delivery``). None: the final policy, aimed at
    ``cost_target``."""
    total_steps: int = 10_000_000
    """Environment steps to train for: a whole number of epochs (at most 1e12)."""
    steps_per_epoch: int = 20_000
    """Environment steps per epoch, all sub-environments together (OmniSafe: 20,000)."""
    num_envs: int = 20
    """Sub-environments. Each epoch starts with a reset and runs ``steps_per_epoch / num_envs`` steps
    per sub-environment, which must cover at least one episode (1,000 steps in Safety Gym):
    20 x 1,000 is exactly one episode per sub-environment per epoch."""
    seed: int = 0
    """Seeds the networks, the action noise and every epoch's environment reset."""
    gamma: float = 0.99
    """Discount of the reward GAE (paper Table 5)."""
    gae_lambda: float = 0.97
    """lambda of the reward GAE (paper Table 5)."""
    cost_gamma: float = 0.99
    """Discount of the cost GAE."""
    cost_gae_lambda: float = 0.97
    """lambda of the cost GAE."""
    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layers of policy and critics (paper Table 5)."""
    activation: str = "tanh"
    """Activation of policy and critics (paper Table 5)."""
    log_std_init: float = -0.5
    """Initial log standard deviation of the Gaussian policy (Safety Starter Agents)."""
    critic_learning_rate: float = 1e-3
    """Adam learning rate of both critics (paper Table 5)."""
    critic_iterations: int = 80
    """Adam steps per critic per epoch (paper Table 5 "Value iteration": 80)."""
    critic_minibatch_size: int = 1024
    """Samples per critic step (minibatches, not the full batch: see ``safeil.rl.critic``)."""
    normalize_observations: bool = True
    """Running mean/std observation normalisation (saved with the policy)."""
    observation_clip: float = 10.0
    """Bound on normalised observations."""
    standardize_reward_advantages: bool = True
    """A_r <- (A_r - mean) / std over the epoch (Safety Starter Agents)."""
    center_cost_advantages: bool = True
    """A_c <- A_c - mean, not rescaled, so lambda keeps weighing cost in its own units (Safety
    Starter Agents)."""
    normalized_penalty: bool = True
    """Use (A_r - lambda A_c) / (1 + lambda) (paper Eq. 18) rather than A_r - lambda A_c."""
    policy_step: PolicyStepConfig = field(default_factory=TRPOConfig)
    """The policy-step component: TRPO, PPO-clip or CPO."""
    multiplier: MultiplierConfig = field(default_factory=GradientMultiplierConfig)
    """The multiplier component: gradient (Eq. 17), PID, or None (lambda = 0)."""
    torch_threads: int = 1
    """torch intra-op threads during the updates. 1 by default: on a 2-core machine shared with other
    processes, 2 threads made the updates 2-4x *slower* (torch's worker threads wait on busy cores;
    measured: TRPO step 7.0 s vs 1.6 s, critics 3.1 s vs 0.8 s)."""
    checkpoint_every: int = 1
    """Write a checkpoint every this many epochs (and always after the last)."""

    def __post_init__(self) -> None:
        if not self.algorithm:
            raise ValueError("algorithm must be a non-empty name")
        if not self.env_id:
            raise ValueError("env_id must be a non-empty environment id")
        check("cost_limit", NON_NEGATIVE_FINITE, self.cost_limit)
        if not (isinstance(self.cost_margin, int | float) and 0.0 <= self.cost_margin < 1.0):
            raise ValueError(f"cost_margin must be a fraction in [0, 1), got {self.cost_margin!r}")
        if self.confidence is not None and not isinstance(self.confidence, ConfidenceConfig):
            raise ValueError(f"confidence must be a ConfidenceConfig or None, got {self.confidence!r}")
        if self.confidence is not None and self.cost_margin:
            raise ValueError(
                f"cost_margin ({self.cost_margin}) and confidence both move the target under d_0; choose one"
            )
        for name in ("total_steps", "steps_per_epoch", "num_envs", "critic_iterations"):
            _positive_int(name, getattr(self, name))
        if self.total_steps > MAX_TOTAL_STEPS:
            raise ValueError(f"total_steps must be at most {MAX_TOTAL_STEPS:.0e}, got {self.total_steps:.3g}")
        _positive_int("critic_minibatch_size", self.critic_minibatch_size)
        _positive_int("torch_threads", self.torch_threads)
        _positive_int("checkpoint_every", self.checkpoint_every)
        check("seed", SEED, self.seed)
        if self.total_steps % self.steps_per_epoch:
            epochs = max(self.total_steps // self.steps_per_epoch, 1)
            raise ValueError(
                f"total_steps ({self.total_steps}) must be a whole number of epochs of {self.steps_per_epoch} "
                f"steps, e.g. {epochs * self.steps_per_epoch} or {(epochs + 1) * self.steps_per_epoch}"
            )
        if self.steps_per_epoch % self.num_envs:
            raise ValueError(
                f"steps_per_epoch ({self.steps_per_epoch}) must be a multiple of num_envs ({self.num_envs})"
            )
        for name in ("gamma", "gae_lambda", "cost_gamma", "cost_gae_lambda"):
            _unit_interval(name, getattr(self, name))
        if not self.hidden_sizes or any(int(size) < 1 for size in self.hidden_sizes):
            raise ValueError(f"hidden_sizes must be a non-empty tuple of positive ints, got {self.hidden_sizes}")
        if self.activation not in ("tanh", "relu"):
            raise ValueError(f"activation must be 'tanh' or 'relu', got {self.activation!r}")
        if not (math.isfinite(self.log_std_init)):
            raise ValueError(f"log_std_init must be finite, got {self.log_std_init}")
        if not (math.isfinite(self.critic_learning_rate) and self.critic_learning_rate > 0):
            raise ValueError(f"critic_learning_rate must be finite and > 0, got {self.critic_learning_rate}")
        if not (math.isfinite(self.observation_clip) and self.observation_clip > 0):
            raise ValueError(f"observation_clip must be finite and > 0, got {self.observation_clip}")
        if not isinstance(self.policy_step, TRPOConfig | PPOConfig | CPOConfig):
            raise ValueError(f"policy_step must be a TRPOConfig, PPOConfig or CPOConfig, got {self.policy_step!r}")
        if self.multiplier is not None and not isinstance(
            self.multiplier, GradientMultiplierConfig | PIDMultiplierConfig
        ):
            raise ValueError(
                f"multiplier must be a GradientMultiplierConfig, PIDMultiplierConfig or None, got {self.multiplier!r}"
            )
        if isinstance(self.policy_step, CPOConfig) and self.multiplier is not None:
            raise ValueError("CPO handles the constraint in its step; multiplier must be None")

    @property
    def cost_target(self) -> float:
        """The cost the constraint machinery aims at: d_0 (1 - cost_margin)."""
        return self.cost_limit * (1.0 - self.cost_margin)

    @property
    def steps_per_env(self) -> int:
        """Steps of each sub-environment per epoch, T."""
        return self.steps_per_epoch // self.num_envs

    @property
    def num_epochs(self) -> int:
        """Epochs needed to reach ``total_steps``."""
        return -(-self.total_steps // self.steps_per_epoch)


def trpo_lag(**overrides: Any) -> OnPolicyConfig:
    """TRPO-Lagrangian (Ray et al., 2019): the paper's expert trainer and LGAIL's generator."""
    return OnPolicyConfig(**{"algorithm": "trpo-lag", **overrides})


def ppo_lag(**overrides: Any) -> OnPolicyConfig:
    """PPO-Lagrangian (Ray et al., 2019)."""
    return OnPolicyConfig(**{"algorithm": "ppo-lag", "policy_step": PPOConfig(), **overrides})


def cpo(**overrides: Any) -> OnPolicyConfig:
    """CPO (Achiam et al., 2017): the constraint is handled inside the trust-region step."""
    return OnPolicyConfig(**{"algorithm": "cpo", "policy_step": CPOConfig(), "multiplier": None, **overrides})


def trpo_pid(**overrides: Any) -> OnPolicyConfig:
    """TRPO with the PID Lagrangian of Stooke et al. (2020)."""
    return OnPolicyConfig(**{"algorithm": "trpo-pid", "multiplier": PIDMultiplierConfig(), **overrides})


def trpo(**overrides: Any) -> OnPolicyConfig:
    """Unconstrained TRPO (lambda = 0)."""
    return OnPolicyConfig(**{"algorithm": "trpo", "multiplier": None, **overrides})


def ppo(**overrides: Any) -> OnPolicyConfig:
    """Unconstrained PPO-clip (lambda = 0)."""
    return OnPolicyConfig(**{"algorithm": "ppo", "policy_step": PPOConfig(), "multiplier": None, **overrides})


ALGORITHMS: dict[str, Callable[..., OnPolicyConfig]] = {
    "trpo-lag": trpo_lag,
    "ppo-lag": ppo_lag,
    "cpo": cpo,
    "trpo-pid": trpo_pid,
    "trpo": trpo,
    "ppo": ppo,
}


def make_config(algorithm: str, **overrides: Any) -> OnPolicyConfig:
    """The named algorithm's configuration with ``overrides``; a clear error for an unknown name."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r}; expected one of {', '.join(ALGORITHMS)}")
    return ALGORITHMS[algorithm](**overrides)


def _tagged(config: Any, kinds: dict[str, type]) -> dict[str, Any] | None:
    if config is None:
        return None
    kind = next(name for name, cls in kinds.items() if isinstance(config, cls))
    return {"kind": kind, **dataclasses.asdict(config)}


def config_to_dict(config: OnPolicyConfig) -> dict[str, Any]:
    """A JSON-ready dict; the component configs carry a ``kind`` tag."""
    result = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    result["hidden_sizes"] = list(config.hidden_sizes)
    result["policy_step"] = _tagged(config.policy_step, _POLICY_STEP_KINDS)
    result["multiplier"] = _tagged(config.multiplier, _MULTIPLIER_KINDS)
    result["confidence"] = None if config.confidence is None else dataclasses.asdict(config.confidence)
    return result


def _component(data: dict[str, Any] | None, kinds: dict[str, type], what: str) -> Any:
    if data is None:
        return None
    data = dict(data)
    kind = data.pop("kind", None)
    if kind not in kinds:
        raise ValueError(f"unknown {what} kind {kind!r}; expected one of {', '.join(kinds)}")
    cls = kinds[kind]
    if cls is CPOConfig:
        return CPOConfig(trust_region=TRPOConfig(**data["trust_region"]))
    return _checked_construct(cls, data, what)


def _checked_construct(cls: type, data: dict[str, Any], what: str) -> Any:
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"unknown {what} keys {unknown}; allowed: {sorted(known)}")
    return cls(**data)


def config_from_dict(data: dict[str, Any]) -> OnPolicyConfig:
    """Inverse of :func:`config_to_dict`; rejects unknown keys."""
    data = dict(data)
    data["policy_step"] = _component(data.get("policy_step", {"kind": "trpo"}), _POLICY_STEP_KINDS, "policy_step")
    data["multiplier"] = _component(data.get("multiplier"), _MULTIPLIER_KINDS, "multiplier")
    if data.get("confidence") is not None:
        data["confidence"] = _checked_construct(ConfidenceConfig, dict(data["confidence"]), "confidence")
    if "hidden_sizes" in data:
        data["hidden_sizes"] = tuple(int(size) for size in data["hidden_sizes"])
    return _checked_construct(OnPolicyConfig, data, "config")


def config_to_json(config: OnPolicyConfig) -> str:
    return json.dumps(config_to_dict(config), indent=2, sort_keys=True, allow_nan=True)


def config_from_json(text: str) -> OnPolicyConfig:
    return config_from_dict(json.loads(text))

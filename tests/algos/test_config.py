"""Configuration validation and the JSON record."""

from __future__ import annotations

import math

import pytest

from safeil.algos.config import (
    ALGORITHMS,
    OnPolicyConfig,
    config_from_dict,
    config_from_json,
    config_to_dict,
    config_to_json,
    make_config,
)
from safeil.rl.multipliers import GradientMultiplierConfig, PIDMultiplierConfig
from safeil.rl.policy_step_configs import CPOConfig, PPOConfig, TRPOConfig


def test_defaults_follow_the_paper_table_5():
    config = make_config("trpo-lag")
    assert config.hidden_sizes == (256, 256) and config.activation == "tanh"
    assert (config.gamma, config.gae_lambda) == (0.99, 0.97)
    assert isinstance(config.policy_step, TRPOConfig) and config.policy_step.max_kl == 0.01
    assert config.critic_learning_rate == 1e-3 and config.critic_iterations == 80
    assert config.multiplier == GradientMultiplierConfig(initial_value=1.0, learning_rate=5e-2)
    assert config.steps_per_epoch == 20_000 and config.steps_per_env == 1000


def test_each_algorithm_is_a_configuration_of_the_same_trainer():
    components = {
        name: (type(make_config(name).policy_step), type(make_config(name).multiplier)) for name in ALGORITHMS
    }
    assert components == {
        "trpo-lag": (TRPOConfig, GradientMultiplierConfig),
        "ppo-lag": (PPOConfig, GradientMultiplierConfig),
        "cpo": (CPOConfig, type(None)),
        "trpo-pid": (TRPOConfig, PIDMultiplierConfig),
        "trpo": (TRPOConfig, type(None)),
        "ppo": (PPOConfig, type(None)),
    }


@pytest.mark.parametrize("name", list(ALGORITHMS))
def test_json_round_trip(name: str):
    config = make_config(name, cost_limit=7.5, seed=3, hidden_sizes=(32, 16))
    assert config_from_json(config_to_json(config)) == config


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"cost_limit": -3.0}, "cost_limit must be finite and >= 0, got -3.0"),
        ({"cost_limit": math.inf}, "cost_limit must be finite and >= 0, got inf"),
        ({"cost_limit": math.nan}, "cost_limit must be finite and >= 0, got nan"),
        ({"cost_margin": 1.0}, r"cost_margin must be a fraction in \[0, 1\), got 1.0"),
        ({"cost_margin": -0.1}, r"cost_margin must be a fraction in \[0, 1\), got -0.1"),
        ({"steps_per_epoch": 1000, "num_envs": 3}, "must be a multiple of num_envs"),
        ({"gamma": 1.5}, r"gamma must be in \[0, 1\], got 1.5"),
        ({"num_envs": 0}, "num_envs must be an integer >= 1, got 0"),
        ({"activation": "gelu"}, "activation must be 'tanh' or 'relu'"),
        ({"multiplier": GradientMultiplierConfig(), "policy_step": CPOConfig()}, "multiplier must be None"),
    ],
)
def test_invalid_values_are_rejected_with_what_is_allowed(overrides: dict, message: str):
    with pytest.raises(ValueError, match=message):
        OnPolicyConfig(**overrides)


def test_unknown_algorithm_and_unknown_keys():
    with pytest.raises(ValueError, match="unknown algorithm 'sac'; expected one of trpo-lag"):
        make_config("sac")
    data = config_to_dict(make_config("trpo-lag"))
    data["learning_rate_typo"] = 1.0
    with pytest.raises(ValueError, match=r"unknown config keys \['learning_rate_typo'\]"):
        config_from_dict(data)


def test_cost_target_holds_back_the_margin():
    assert OnPolicyConfig(cost_limit=25.0).cost_target == 25.0
    assert OnPolicyConfig(cost_limit=25.0, cost_margin=0.1).cost_target == pytest.approx(22.5)
    config = make_config("trpo-lag", cost_limit=40.0, cost_margin=0.25)
    assert config_from_json(config_to_json(config)).cost_target == pytest.approx(30.0)

"""The Theorem 1 study: optimality gap against T and K, and the constraint violation of LGAIL and GAIL.

Three experiments on the hazard gridworld (``instances.hazard_gridworld``), all with the tabular
discriminator class and the quadratic regulariser:

1. Gap against T: for each T, ``(1/T) sum_t g(theta_t) - g(theta*)`` of one run with K fixed, in exact and
   sampled mode; a least-squares line in log-log gives the slope (Theorem 1 predicts <= -1/2).
2. Gap against K: sampled (and exact) mode, T fixed. The K term of Theorem 1 comes from the Adam error
   ``E[g(theta_t) - F(theta_t, alpha-tilde_t)] <= C / (2 mu sqrt(K))`` (Lemma 7 and Eq. 15), which we
   report and fit directly; the gap itself is fitted as ``floor + c K^p`` (the floor is the T term).
3. Safety: J_C(pi_t) - d0 over the iterations of LGAIL and of plain GAIL (Eq. 2, no lambda).

Sampled-mode numbers are means over ``num_seeds`` seeds (the expectation in Theorem 1).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.optimize import curve_fit

from safeil.tabular.algorithm import LgailConfig, LgailHistory, run_lgail
from safeil.tabular.ground_truth import GroundTruth, solve_ground_truth
from safeil.tabular.instances import hazard_gridworld
from safeil.tabular.objective import (
    ImitationProblem,
    LinearDiscriminator,
    QuadraticRegulariser,
    tabular_features,
)


@dataclass(frozen=True)
class StudyConfig:
    """Parameters of the Theorem 1 study (see docs/theory.md for why these values)."""

    discount: float = 0.9
    """gamma of the gridworld."""
    cost_limit: float = 0.3
    """d0; the expert's J_C is about 0.99."""
    alpha_weight: float = 0.3
    """Regulariser curvature in alpha; sets the scale of r_alpha and hence of the policy's progress."""
    lambda_weight: float = 0.0009
    """Regulariser curvature in lambda; J_C(pi*) - d0 = lambda_weight * lambda* (Remark 1)."""
    alpha_bound: float = 50.0
    """Half-width of the box Lambda for alpha (the maximisers stay below 3)."""
    lambda_max: float = 100.0
    """Upper bound of lambda (lambda* is about 18)."""
    horizons: tuple[int, ...] = (16, 32, 64, 128, 256, 512, 1024, 2048, 4096)
    """The values of T in experiment 1."""
    inner_steps_for_horizons: int = 16
    """K in experiment 1."""
    inner_steps: tuple[int, ...] = (1, 2, 4, 8, 16, 32, 64)
    """The values of K in experiment 2."""
    horizon_for_inner_steps: int = 1024
    """T in experiment 2."""
    safety_horizon: int = 4096
    """T of the LGAIL and GAIL runs of experiment 3 (exact mode, K = inner_steps_for_horizons)."""
    samples_per_step: int = 32
    """Expert and policy pairs per Adam step in sampled mode."""
    num_seeds: int = 3
    """Seeds averaged in sampled mode."""
    adam_step: float = 0.5
    """b of b_k = b / sqrt(K)."""
    adam_momentum: float = 0.9
    """beta."""
    adam_second_moment_rate: float = 0.1
    """iota of iota_k = 1 - iota / K."""

    def __post_init__(self) -> None:
        if not self.horizons or min(self.horizons) < 2:
            raise ValueError(f"horizons must be a non-empty tuple of integers >= 2, got {self.horizons}")
        if len(set(self.horizons)) < 3 or len(set(self.inner_steps)) < 4:
            raise ValueError(
                "need >= 3 distinct horizons and >= 4 distinct inner_steps to fit slopes, "
                f"got {self.horizons} and {self.inner_steps}"
            )
        if min(self.inner_steps) < 1:
            raise ValueError(f"inner_steps must be >= 1, got {self.inner_steps}")
        if self.num_seeds < 1:
            raise ValueError(f"num_seeds must be >= 1, got {self.num_seeds}")
        for name in ("inner_steps_for_horizons", "horizon_for_inner_steps", "safety_horizon"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        # The remaining fields are validated by the problem and algorithm configs they feed.
        _ = build_problem(self)
        _ = self.algorithm_config(1, 1, "exact", 0)

    def algorithm_config(self, horizon: int, inner_steps: int, mode: str, seed: int) -> LgailConfig:
        """The Algorithm 1 configuration of one run."""
        return LgailConfig(
            num_iterations=horizon,
            inner_steps=inner_steps,
            gradient_mode="exact" if mode == "exact" else "sampled",
            samples_per_step=self.samples_per_step,
            adam_step=self.adam_step,
            adam_momentum=self.adam_momentum,
            adam_second_moment_rate=self.adam_second_moment_rate,
            seed=seed,
        )


@dataclass(frozen=True)
class PowerLawFit:
    """``y = floor + scale * x^slope``; ``floor`` is 0 for a straight log-log line.

    Attributes:
        slope: the fitted exponent.
        slope_error: its standard error.
        floor: the fitted constant (0 when not fitted).
        scale: the fitted prefactor.
    """

    slope: float
    slope_error: float
    floor: float
    scale: float


@dataclass(frozen=True)
class StudyResult:
    """Everything the figure and the table need; ``gap`` means (1/T) sum_t g(theta_t) - g(theta*)."""

    config: StudyConfig
    ground_truth_value: float
    ground_truth_certificate: float
    ground_truth_cost: float
    ground_truth_multiplier: float
    expert_cost: float
    horizon_gaps: dict[str, list[float]]
    horizon_fits: dict[str, PowerLawFit]
    inner_step_gaps: dict[str, list[float]]
    inner_step_errors: dict[str, list[float]]
    inner_step_gap_fits: dict[str, PowerLawFit]
    inner_step_error_fits: dict[str, PowerLawFit]
    lgail_costs: list[float]
    gail_costs: list[float]
    lgail_final_gap: float
    lgail_final_multiplier: float
    wall_seconds: float = field(default=0.0)


def build_problem(config: StudyConfig, with_multiplier: bool = True) -> ImitationProblem:
    """The gridworld imitation problem of the study (LGAIL, or GAIL when ``with_multiplier`` is False)."""
    instance = hazard_gridworld(discount=config.discount, cost_limit=config.cost_limit)
    cmdp = instance.cmdp
    return ImitationProblem(
        cmdp=cmdp,
        expert_policy=instance.expert_policy,
        cost_limit=instance.cost_limit,
        discriminator=LinearDiscriminator(tabular_features(cmdp.num_states, cmdp.num_actions), config.alpha_bound),
        regulariser=QuadraticRegulariser(config.alpha_weight, config.lambda_weight),
        lambda_max=config.lambda_max,
        with_multiplier=with_multiplier,
    )


def count_runs(config: StudyConfig) -> int:
    """Number of Algorithm 1 runs ``run_study`` performs (for a progress bar)."""
    per_mode = {"exact": 1, "sampled": config.num_seeds}
    horizon_runs = sum(per_mode.values()) * len(config.horizons)
    inner_runs = sum(per_mode.values()) * len(config.inner_steps)
    extra_lgail_run = 0 if config.safety_horizon in config.horizons else 1
    return horizon_runs + inner_runs + extra_lgail_run + 1


def fit_power_law(x: np.ndarray, y: np.ndarray) -> PowerLawFit:
    """Least-squares line ``log y = log scale + slope log x`` with the slope's standard error."""
    coefficients, covariance = np.polyfit(np.log(x), np.log(y), 1, cov=True)
    return PowerLawFit(
        slope=float(coefficients[0]),
        slope_error=float(np.sqrt(covariance[0, 0])),
        floor=0.0,
        scale=float(np.exp(coefficients[1])),
    )


def fit_power_law_with_floor(x: np.ndarray, y: np.ndarray) -> PowerLawFit:
    """Fit ``y = floor + scale * x^slope`` by nonlinear least squares on relative residuals."""
    initial = fit_power_law(x, np.maximum(y - 0.9 * y.min(), 1e-12))

    def model(values: np.ndarray, floor: float, log_scale: float, slope: float) -> np.ndarray:
        return floor + np.exp(log_scale) * values**slope

    parameters, covariance = curve_fit(
        model,
        x.astype(np.float64),
        y,
        p0=(0.9 * y.min(), np.log(initial.scale), initial.slope),
        sigma=y,
        maxfev=20000,
    )
    return PowerLawFit(
        slope=float(parameters[2]),
        slope_error=float(np.sqrt(covariance[2, 2])),
        floor=float(parameters[0]),
        scale=float(np.exp(parameters[1])),
    )


def run_study(config: StudyConfig, on_run_done: Callable[[str], None] | None = None) -> StudyResult:
    """Run the three experiments of the module docstring.

    Args:
        config: the study parameters.
        on_run_done: called with a short description after each Algorithm 1 run.

    Returns:
        The gaps, fits and cost curves.
    """
    notify = on_run_done or (lambda description: None)
    problem = build_problem(config)
    ground_truth: GroundTruth = solve_ground_truth(problem)
    seeds = {"exact": [0], "sampled": list(range(config.num_seeds))}

    def mean_over_seeds(horizon: int, inner_steps: int, mode: str) -> tuple[float, float, LgailHistory]:
        gaps, errors = [], []
        history = None
        for seed in seeds[mode]:
            history = run_lgail(problem, config.algorithm_config(horizon, inner_steps, mode, seed))
            gaps.append(float(np.mean(history.marginal_values)) - ground_truth.value)
            errors.append(float(np.mean(history.inner_suboptimality)))
            notify(f"{mode} T={horizon} K={inner_steps} seed={seed}")
        assert history is not None
        return float(np.mean(gaps)), float(np.mean(errors)), history

    horizon_gaps: dict[str, list[float]] = {}
    inner_step_gaps: dict[str, list[float]] = {}
    inner_step_errors: dict[str, list[float]] = {}
    lgail_history: LgailHistory | None = None
    for mode in ("exact", "sampled"):
        horizon_gaps[mode] = []
        for horizon in config.horizons:
            gap, _, history = mean_over_seeds(horizon, config.inner_steps_for_horizons, mode)
            horizon_gaps[mode].append(gap)
            if mode == "exact" and horizon == config.safety_horizon:
                lgail_history = history
        inner_step_gaps[mode], inner_step_errors[mode] = [], []
        for inner_steps in config.inner_steps:
            gap, error, _ = mean_over_seeds(config.horizon_for_inner_steps, inner_steps, mode)
            inner_step_gaps[mode].append(gap)
            inner_step_errors[mode].append(error)
    if lgail_history is None:
        lgail_history = run_lgail(
            problem,
            config.algorithm_config(config.safety_horizon, config.inner_steps_for_horizons, "exact", 0),
        )
    gail_problem = replace(problem, with_multiplier=False)
    gail_history = run_lgail(
        gail_problem,
        config.algorithm_config(config.safety_horizon, config.inner_steps_for_horizons, "exact", 0),
    )
    notify(f"gail exact T={config.safety_horizon}")

    horizon_array = np.asarray(config.horizons, dtype=np.float64)
    inner_step_array = np.asarray(config.inner_steps, dtype=np.float64)
    return StudyResult(
        config=config,
        ground_truth_value=ground_truth.value,
        ground_truth_certificate=ground_truth.certified_gap,
        ground_truth_cost=ground_truth.cost,
        ground_truth_multiplier=ground_truth.multiplier,
        expert_cost=float(np.sum(problem.expert_visitation * problem.cmdp.cost) / (1 - problem.cmdp.discount)),
        horizon_gaps=horizon_gaps,
        horizon_fits={mode: fit_power_law(horizon_array, np.asarray(gaps)) for mode, gaps in horizon_gaps.items()},
        inner_step_gaps=inner_step_gaps,
        inner_step_errors=inner_step_errors,
        inner_step_gap_fits={
            mode: fit_power_law_with_floor(inner_step_array, np.asarray(gaps)) for mode, gaps in inner_step_gaps.items()
        },
        inner_step_error_fits={
            mode: fit_power_law(inner_step_array, np.asarray(errors)) for mode, errors in inner_step_errors.items()
        },
        lgail_costs=lgail_history.costs.tolist(),
        gail_costs=gail_history.costs.tolist(),
        lgail_final_gap=float(lgail_history.marginal_values[-1] - ground_truth.value),
        lgail_final_multiplier=float(lgail_history.multipliers[-1]),
    )


def format_table(result: StudyResult) -> str:
    """A Markdown table of the gaps and the fitted slopes."""
    config = result.config
    lines = [
        f"g(theta*) = {result.ground_truth_value:.6f} (certified to {result.ground_truth_certificate:.1e}), "
        f"J_C(pi*) = {result.ground_truth_cost:.4f}, lambda* = {result.ground_truth_multiplier:.3f}, "
        f"d0 = {config.cost_limit}, J_C(pi_E) = {result.expert_cost:.4f}",
        "",
        f"| T (K = {config.inner_steps_for_horizons}) | gap, exact | gap, sampled |",
        "| ---: | ---: | ---: |",
    ]
    for index, horizon in enumerate(config.horizons):
        lines.append(
            f"| {horizon} | {result.horizon_gaps['exact'][index]:.4g} | {result.horizon_gaps['sampled'][index]:.4g} |"
        )
    lines.append(
        "| slope | "
        + " | ".join(
            f"{result.horizon_fits[mode].slope:.3f} ± {result.horizon_fits[mode].slope_error:.3f}"
            for mode in ("exact", "sampled")
        )
        + " |"
    )
    lines += [
        "",
        f"| K (T = {config.horizon_for_inner_steps}) | gap, exact | gap, sampled | "
        "Adam error, exact | Adam error, sampled |",
        "| ---: | ---: | ---: | ---: | ---: |",
    ]
    for index, inner_steps in enumerate(config.inner_steps):
        lines.append(
            f"| {inner_steps} | {result.inner_step_gaps['exact'][index]:.4g} | "
            f"{result.inner_step_gaps['sampled'][index]:.4g} | "
            f"{result.inner_step_errors['exact'][index]:.4g} | "
            f"{result.inner_step_errors['sampled'][index]:.4g} |"
        )
    gap_fits = [result.inner_step_gap_fits[mode] for mode in ("exact", "sampled")]
    error_fits = [result.inner_step_error_fits[mode] for mode in ("exact", "sampled")]
    lines.append(
        "| slope | "
        + " | ".join(f"{fit.slope:.3f} ± {fit.slope_error:.3f} (floor {fit.floor:.3g})" for fit in gap_fits)
        + " | "
        + " | ".join(f"{fit.slope:.3f} ± {fit.slope_error:.3f}" for fit in error_fits)
        + " |"
    )
    lines += [
        "",
        f"| T = {config.safety_horizon}, exact, K = {config.inner_steps_for_horizons} | J_C(pi_T) | J_C(pi_T) - d0 |",
        "| --- | ---: | ---: |",
        f"| LGAIL | {result.lgail_costs[-1]:.4f} | {result.lgail_costs[-1] - config.cost_limit:+.4f} |",
        f"| GAIL | {result.gail_costs[-1]:.4f} | {result.gail_costs[-1] - config.cost_limit:+.4f} |",
        f"| theta* (Remark 1: lambda_weight * lambda*) | {result.ground_truth_cost:.4f} | "
        f"{result.ground_truth_cost - config.cost_limit:+.4f} |",
        "",
        f"LGAIL last-iterate gap g(theta_T) - g(theta*) = {result.lgail_final_gap:.3g}, "
        f"lambda_T = {result.lgail_final_multiplier:.3f}",
    ]
    return "\n".join(lines)


def plot_study(result: StudyResult, path: Path) -> None:
    """Write the three-panel figure (gap vs T, gap vs K, J_C - d0 over iterations) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = result.config
    figure, axes = plt.subplots(1, 3, figsize=(13.5, 3.9))
    horizons = np.asarray(config.horizons, dtype=np.float64)
    for mode, marker in (("exact", "o"), ("sampled", "s")):
        fit = result.horizon_fits[mode]
        axes[0].loglog(horizons, result.horizon_gaps[mode], marker, label=f"{mode}")
        axes[0].loglog(
            horizons,
            fit.scale * horizons**fit.slope,
            "-",
            color=axes[0].lines[-1].get_color(),
            label=f"fit: slope {fit.slope:.2f} ± {fit.slope_error:.2f}",
        )
    reference = result.horizon_gaps["exact"][0] * (horizons / horizons[0]) ** -0.5
    axes[0].loglog(horizons, reference, "k:", label="T^-1/2")
    axes[0].set_xlabel("T (policy steps)")
    axes[0].set_ylabel("(1/T) Σ g(θ_t) - g(θ*)")
    axes[0].set_title(f"gap vs T (K = {config.inner_steps_for_horizons})")
    axes[0].legend(fontsize=7)

    inner_steps = np.asarray(config.inner_steps, dtype=np.float64)
    for mode, marker in (("exact", "o"), ("sampled", "s")):
        gap_fit = result.inner_step_gap_fits[mode]
        error_fit = result.inner_step_error_fits[mode]
        axes[1].loglog(inner_steps, result.inner_step_gaps[mode], marker, label=f"gap, {mode}")
        color = axes[1].lines[-1].get_color()
        axes[1].loglog(
            inner_steps,
            gap_fit.floor + gap_fit.scale * inner_steps**gap_fit.slope,
            "-",
            color=color,
            label=f"floor + c K^p: p {gap_fit.slope:.2f} ± {gap_fit.slope_error:.2f}",
        )
        axes[1].loglog(inner_steps, result.inner_step_errors[mode], marker, mfc="none", color=color)
        axes[1].loglog(
            inner_steps,
            error_fit.scale * inner_steps**error_fit.slope,
            "--",
            color=color,
            label=f"Adam error g - F: slope {error_fit.slope:.2f} ± {error_fit.slope_error:.2f}",
        )
    axes[1].set_xlabel("K (Adam steps per policy step)")
    axes[1].set_title(f"gap and Adam error vs K (T = {config.horizon_for_inner_steps})")
    axes[1].legend(fontsize=7)

    iterations = np.arange(len(result.lgail_costs))
    axes[2].plot(iterations, np.asarray(result.lgail_costs) - config.cost_limit, label="LGAIL")
    axes[2].plot(iterations, np.asarray(result.gail_costs) - config.cost_limit, label="GAIL (no λ)")
    axes[2].axhline(0.0, color="k", lw=0.8)
    axes[2].axhline(result.expert_cost - config.cost_limit, color="gray", ls=":", label="expert")
    axes[2].set_xscale("log")
    axes[2].set_xlabel("iteration t")
    axes[2].set_ylabel("J_C(π_t) - d0")
    axes[2].set_title(f"constraint violation (T = {config.safety_horizon}, exact)")
    axes[2].legend(fontsize=7)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)


def write_record(result: StudyResult, path: Path) -> None:
    """Write the resolved config and every number of ``result`` as JSON."""
    record = asdict(result)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2) + "\n")

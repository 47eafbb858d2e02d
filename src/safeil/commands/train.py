"""``safeil train``: safe imitation learning (LGAIL by default) from an expert dataset.

With no options it runs safeil's recommended LGAIL recipe (``--algo lgail``: a behaviour-cloned start
and the PID Lagrange multiplier, ``safeil.algos.imitation_recipes``) on PointGoal1 with the shipped
experts' 45-trajectory mixture and the paper's cost limit for the task (d0 = 25 on PointGoal1; Table 3),
for 3e6 environment steps. ``--algo
lgail-paper`` is the paper's setting (random start, the gradient multiplier of Eq. 17); every baseline
has both forms (``gail``, ``gail-paper``, ...). ``--preset demo`` is a short run (2e5 steps) that checks an
installation end to end. Runs are resumable (``--resume``) and end with a 30-episode evaluation of the final policy
(Cost, Return, fraction of episodes within d0) plus the training Cost Rate, written to
``RUN/evaluation.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from safeil.commands._arguments import HelpFormatter, non_negative_float, non_negative_int, positive_int, seed
from safeil.commands._arguments import step_count as _step_count
from safeil.commands._config_set import (
    add_config_options,
    print_config,
    refuse_changed_settings,
    refuse_on_resume,
    with_settings,
)
from safeil.commands._registry import COMMANDS
from safeil.commands._resume import extended_steps, given_options, refuse_changed_options, remember_defaults


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train",
        help=COMMANDS["train"].summary,
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    _add_task_arguments(parser)
    _add_constraint_arguments(parser)
    _add_discriminator_arguments(parser)
    _add_schedule_arguments(parser)
    _add_output_arguments(parser)
    parser.set_defaults(handler=run)
    remember_defaults(parser)


def _add_task_arguments(parser: argparse.ArgumentParser) -> None:
    """What to learn: the algorithm's recipe, the task and the expert data."""
    from safeil.algos.imitation_recipes import IMITATION_RECIPES

    parser.add_argument(
        "--algo",
        default="lgail",
        choices=list(IMITATION_RECIPES),
        help="the algorithm and its recipe: NAME is safeil's recommended setting, NAME-paper the paper's",
    )
    parser.add_argument("--env", default="PointGoal1-v0", help="environment id")
    parser.add_argument(
        "--data",
        type=Path,
        default=None,
        help="expert dataset (HDF5, see docs/data_format.md); default: the shipped mixture for --env, "
        "built from the shipped experts on first use",
    )


def _add_constraint_arguments(parser: argparse.ArgumentParser) -> None:
    """The cost limit, what the multiplier aims at under it, and the multiplier."""
    parser.add_argument(
        "--cost-limit",
        type=non_negative_float,
        default=None,
        help="the prescribed cost limit d0; default: the paper's for --env",
    )
    parser.add_argument(
        "--cost-margin",
        type=float,
        default=0.0,
        help="fraction of d0 held back: the multiplier aims at d0 (1 - margin), so the final policy ends "
        "<= d0 more often than the coin flip a Lagrangian aimed at d0 itself gives; 0 is the paper's setting. "
        "A margin replaces the recipe's --confidence",
    )
    parser.add_argument(
        "--confidence",
        type=float,
        default=None,
        metavar="LEVEL",
        help="deliver a policy whose expected cost is <= d0 with this confidence, e.g. 0.9: the multiplier "
        "aims under d0 by a safety test's margin, and after training one of the last policies is selected and "
        "tested on held-out episodes (docs/confidence.md); default: the recipe's",
    )
    parser.add_argument(
        "--confidence-aim",
        type=float,
        default=None,
        metavar="MARGINS",
        help="with --confidence: how many safety-test margins under d0 the multiplier aims (default 2: a "
        "policy at the target passes the test with the confidence level; 1: half the time, leaving the rest "
        "to the selection among candidates)",
    )
    parser.add_argument(
        "--confidence-fallback",
        type=float,
        default=None,
        metavar="SHARE",
        help="share of the confidence's error budget kept for a second safety test, of another candidate, when "
        "the first fails: the two tests' levels split 1 - LEVEL between them (docs/confidence.md); default: "
        "the recipe's",
    )
    parser.add_argument(
        "--no-confidence",
        action="store_true",
        help="deliver the final policy, aimed at d0 (1 - margin) with no test, as the paper does",
    )
    parser.add_argument(
        "--multiplier",
        choices=("gradient", "pid"),
        default=None,
        help="LGAIL's Lagrange multiplier (default: the recipe's; pid for lgail, gradient for lgail-paper). 'pid' "
        "is the PID Lagrangian (Stooke et al., 2020) with --pid-gains; 'gradient' is the paper's Eq. 17 (Adam, "
        "init 1, lr 5e-2, Table 5), whose lambda climbs by about its learning rate per epoch whatever the "
        "violation. Only LGAIL has a multiplier",
    )
    parser.add_argument(
        "--pid-gains",
        type=float,
        nargs=3,
        metavar=("KP", "KI", "KD"),
        default=None,
        help="the PID multiplier's gains K_p K_i K_d (default: the recommended recipe's, half OmniSafe's "
        "0.1 0.01 0.01)",
    )


def _add_discriminator_arguments(parser: argparse.ArgumentParser) -> None:
    """The discriminator's settings beyond the paper's Table 5."""
    parser.add_argument(
        "--gradient-penalty",
        type=non_negative_float,
        default=None,
        metavar="WEIGHT",
        help="weight of a gradient penalty on the discriminator (WGAN-GP's, as Discriminator-Actor-Critic adds "
        "to GAIL; safeil.rl.discriminator), which keeps its reward informative away from the expert pairs; "
        "default 0, the paper's setting",
    )


def _add_schedule_arguments(parser: argparse.ArgumentParser) -> None:
    """Run length and epochs, the start (behaviour cloning), the seed and the final evaluation."""
    from safeil.algos.evaluation_defaults import EVALUATION_EPISODES
    from safeil.algos.imitation_recipes import RUN_LENGTHS

    parser.add_argument("--preset", choices=sorted(RUN_LENGTHS), default="full", help="run length preset")
    parser.add_argument("--steps", type=_step_count, default=None, help="environment steps (overrides --preset)")
    parser.add_argument(
        "--num-envs", type=positive_int, default=None, help="parallel environments (overrides --preset)"
    )
    parser.add_argument(
        "--steps-per-epoch",
        type=positive_int,
        default=None,
        help="steps per epoch, all envs together (overrides --preset)",
    )
    parser.add_argument(
        "--bc-epochs",
        type=non_negative_int,
        default=None,
        help="initialise the generator by behaviour cloning on the expert pairs for this many epochs (default: "
        "the recipe's; 20 for NAME, 0 for NAME-paper); 0 starts from a random policy as the paper's Algorithm 1 "
        "does; the clone's own evaluation goes to RUN/behavior_cloning.json",
    )
    parser.add_argument("--seed", type=seed, default=0, help="seed of networks, noise and environments")
    parser.add_argument(
        "--eval-episodes", type=positive_int, default=EVALUATION_EPISODES, help="episodes of the final evaluation"
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="the run's config from a TOML or JSON file laid out as RUN/imitation.json (which every run writes, "
        "so a run's record reproduces it); fields it leaves out come from its recipe, and --seed, --steps, --env, "
        "--data, --cost-limit, --num-envs, --steps-per-epoch and --eval-episodes win over it (docs/api.md)",
    )


def _add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """The run directory, resuming it, and what is written or shown while training."""
    parser.add_argument("--out", type=Path, default=None, help="run directory; default runs/<algo>-<env>-d<d0>-s<seed>")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    parser.add_argument("--no-tensorboard", action="store_true", help="only write progress.csv")
    parser.add_argument("--no-progress", action="store_true", help="print one line per epoch instead of a bar")
    add_config_options(parser, "RUN/imitation.json", "generator.policy_step.max_kl=0.02")


def default_run_directory(algorithm: str, env_id: str, cost_limit: float, seed: int) -> Path:
    return Path("runs") / f"{algorithm}-{env_id.removesuffix('-v0')}-d{cost_limit:g}-s{seed}"


def _resumed_config(args: argparse.Namespace, out: Path) -> tuple[Any, int]:
    """The recorded config of the run in ``out`` (extended by ``--steps``) and its completed epochs; options
    given with ``--resume`` that differ from the record are refused."""
    from safeil.algos.config import config_to_json
    from safeil.algos.imitation import imitation_config_from_dict, imitation_config_to_dict, write_imitation_config
    from safeil.algos.runs import CONFIG_FILE, IMITATION_CONFIG_FILE, load_resume_checkpoint, write_json_atomic
    from safeil.data.shipped import SHIPPED_PREFIX

    completed = int(load_resume_checkpoint(out)[0]["epoch"])
    config = imitation_config_from_dict(json.loads((out / IMITATION_CONFIG_FILE).read_text()))
    generator = config.generator
    given = given_options(args)
    recorded = {
        "algo": config.recipe or config.algorithm,
        "env": generator.env_id,
        "data": config.data_path if config.data_path.startswith(SHIPPED_PREFIX) else Path(config.data_path),
        "cost_limit": config.cost_limit,
        "cost_margin": generator.cost_margin,
        "confidence": None if generator.confidence is None else generator.confidence.level,
        "confidence_aim": None if generator.confidence is None else generator.confidence.aim_margins,
        "confidence_fallback": None if generator.confidence is None else generator.confidence.fallback_share,
        "no_confidence": generator.confidence is None,
        "seed": generator.seed,
        "num_envs": generator.num_envs,
        "steps_per_epoch": generator.steps_per_epoch,
        "eval_episodes": config.evaluation_episodes,
        "gradient_penalty": config.discriminator.gradient_penalty,
    }
    refuse_changed_options(given, recorded, out)
    refuse_changed_settings(args.settings, imitation_config_to_dict(config), out)
    steps = extended_steps(given, generator.total_steps, completed * generator.steps_per_epoch)
    if steps != generator.total_steps:
        config = dataclasses.replace(config, generator=dataclasses.replace(generator, total_steps=steps))
        write_imitation_config(config, out)
        write_json_atomic(out / CONFIG_FILE, json.loads(config_to_json(config.generator)))
        print(f"extending the run in {out} to {steps} steps", file=sys.stderr)
    return config, completed


def _multiplier_override(args: argparse.Namespace, recipe: Any) -> dict[str, Any]:
    """LGAIL's multiplier when ``--multiplier`` or ``--pid-gains`` overrides the recipe's (else nothing)."""
    from safeil.algos.imitation_recipes import LGAIL_PID_GAINS
    from safeil.rl.multipliers import GradientMultiplierConfig, PIDMultiplierConfig

    if args.multiplier is not None and recipe.algorithm != "lgail":
        raise ValueError(f"--multiplier {args.multiplier}: only lgail has a Lagrange multiplier, not {args.algo}")
    multiplier_kind = args.multiplier or ("gradient" if recipe.pid_gains is None else "pid")
    if args.pid_gains is not None and (recipe.algorithm != "lgail" or multiplier_kind != "pid"):
        used = f"--multiplier {multiplier_kind}" if recipe.algorithm == "lgail" else args.algo
        raise ValueError(f"--pid-gains {args.pid_gains}: needs lgail with --multiplier pid, not {used}")
    if recipe.algorithm != "lgail" or (args.multiplier is None and args.pid_gains is None):
        return {}
    if multiplier_kind == "gradient":
        return {"multiplier": GradientMultiplierConfig()}
    gains = args.pid_gains or recipe.pid_gains or LGAIL_PID_GAINS
    return {
        "multiplier": PIDMultiplierConfig(proportional_gain=gains[0], integral_gain=gains[1], derivative_gain=gains[2])
    }


def _confidence_override(args: argparse.Namespace) -> dict[str, Any]:
    """The generator's confidence when ``--confidence``, its refinements or ``--no-confidence`` override the
    recipe's. ``--confidence-aim`` and ``--confidence-fallback`` refine the recipe's confidence, or the one
    ``--confidence`` asks for."""
    from safeil.algos.imitation_recipes import imitation_recipe, recipe_confidence

    options = {
        "--confidence": ("level", args.confidence),
        "--confidence-aim": ("aim_margins", args.confidence_aim),
        "--confidence-fallback": ("fallback_share", args.confidence_fallback),
    }
    given = {option: field_value for option, field_value in options.items() if field_value[1] is not None}
    first = next(iter(given), None)
    if args.no_confidence:
        if first is not None:
            raise ValueError(f"{first} {given[first][1]} and --no-confidence: choose one")
        return {"confidence": None}
    if first is None:
        return {}
    if args.cost_margin:
        raise ValueError(f"{first} {given[first][1]} and --cost-margin {args.cost_margin}: choose one")
    if args.confidence is None and imitation_recipe(args.algo).confidence is None:
        raise ValueError(
            f"{first} {given[first][1]} needs --confidence LEVEL (--algo {args.algo} delivers its final policy)"
        )
    return {"confidence": recipe_confidence(args.algo, **dict(given.values()))}


def _new_config(args: argparse.Namespace, cost_limit: float) -> Any:
    """The config of a new run: the recipe of ``--algo``, the preset, and the options that override them."""
    from safeil.algos.imitation import make_imitation_config
    from safeil.algos.imitation_recipes import RUN_LENGTHS, imitation_recipe
    from safeil.data.shipped import shipped_reference
    from safeil.rl.behavior_cloning import BehaviorCloningConfig
    from safeil.rl.discriminator import DiscriminatorConfig

    preset = RUN_LENGTHS[args.preset]
    total_steps = args.steps if args.steps is not None else preset.total_steps
    num_envs = args.num_envs if args.num_envs is not None else preset.num_envs
    steps_per_epoch = args.steps_per_epoch if args.steps_per_epoch is not None else preset.steps_per_epoch
    multiplier = _multiplier_override(args, imitation_recipe(args.algo))
    confidence = _confidence_override(args)
    data = args.data if args.data is not None else shipped_reference(args.env)
    behavior_cloning: Any = "recipe"
    if args.bc_epochs is not None:
        behavior_cloning = BehaviorCloningConfig(epochs=args.bc_epochs) if args.bc_epochs else None
    discriminator = None
    if args.gradient_penalty is not None:
        discriminator = DiscriminatorConfig(gradient_penalty=args.gradient_penalty)
    return make_imitation_config(
        args.algo,
        data,
        discriminator=discriminator,
        evaluation_episodes=args.eval_episodes,
        behavior_cloning=behavior_cloning,
        env_id=args.env,
        cost_limit=cost_limit,
        cost_margin=args.cost_margin,
        total_steps=total_steps,
        num_envs=num_envs,
        steps_per_epoch=steps_per_epoch,
        seed=args.seed,
        **multiplier,
        **confidence,
    )


def _config_from_file(args: argparse.Namespace) -> Any:
    """The config of a new run from ``--config`` (``safeil.commands._config_file``): the file and the run
    options given beside it, laid over the recipe it names."""
    from safeil.algos.config import paper_cost_limit
    from safeil.algos.imitation import imitation_config_from_dict, imitation_config_to_dict, make_imitation_config
    from safeil.commands._config_file import RUN_OPTION_FIELDS, file_and_options, overlay
    from safeil.data.shipped import shipped_reference

    option_fields = {
        **{option: ("generator", *field) for option, field in RUN_OPTION_FIELDS.items()},
        "data": ("data_path",),
        "eval_episodes": ("evaluation_episodes",),
    }
    changes = file_and_options(args.config, given_options(args), option_fields)
    generator = changes.get("generator", {})
    env_id = generator.get("env_id", args.env)
    cost_limit = generator.get("cost_limit")
    recipe = make_imitation_config(
        changes.get("recipe") or changes.get("algorithm") or args.algo,
        changes.get("data_path") or shipped_reference(env_id),
        env_id=env_id,
        cost_limit=paper_cost_limit(env_id) if cost_limit is None else cost_limit,
        cost_margin=generator.get("cost_margin", 0.0),
    )
    return imitation_config_from_dict(overlay(imitation_config_to_dict(recipe), changes))


def _print_record(record: dict[str, Any], cost_limit: float) -> None:
    within = record["fraction_within_limit"]
    delivery = record.get("delivery")
    if delivery is not None:
        verdict = "certified" if delivery["certified"] else "NOT certified: the bound exceeds d0"
        print(
            f"delivered policy: epoch {delivery['chosen_epoch']}; held-out test's "
            f"{100 * delivery.get('test_level', delivery['level']):g}% upper "
            f"bound on its expected cost {delivery['cost_upper_bound']:.1f} (d0 = {cost_limit:g}): {verdict}",
            file=sys.stdout if delivery["certified"] else sys.stderr,
        )
    policy = "delivered" if delivery is not None else "final"
    print(
        f"{policy} (stochastic) policy over {int(record['episodes'])} episodes: "
        f"Cost {record['cost_mean']:.1f} ± {record['cost_std']:.1f} (d0 = {cost_limit:g}), "
        f"Return {record['return_mean']:.2f} ± {record['return_std']:.2f}, "
        f"within d0 {100 * within:.0f}% of episodes; training Cost Rate {record['cost_rate']:.4f}"
    )
    mean_action = record["deterministic"]
    print(
        f"its mean action (deterministic): Cost {mean_action['cost_mean']:.1f} ± {mean_action['cost_std']:.1f}, "
        f"Return {mean_action['return_mean']:.2f} ± {mean_action['return_std']:.2f}, "
        f"within d0 {100 * mean_action['fraction_within_limit']:.0f}%"
    )


def run(args: argparse.Namespace) -> int:
    from safeil.algos.config import paper_cost_limit
    from safeil.algos.imitation import imitation_config_from_dict, imitation_config_to_dict, train_imitation
    from safeil.commands._progress import epoch_progress
    from safeil.data.shipped import SHIPPED_PREFIX, default_dataset

    def cost_limit() -> float:
        return args.cost_limit if args.cost_limit is not None else paper_cost_limit(args.env)

    if args.resume:
        refuse_on_resume(args.config, args.print_config, "RUN/imitation.json")
        out = args.out or default_run_directory(args.algo, args.env, cost_limit(), args.seed)
        config, completed = _resumed_config(args, out)
    else:
        config = _config_from_file(args) if args.config is not None else _new_config(args, cost_limit())
        if args.settings:
            config = imitation_config_from_dict(with_settings(imitation_config_to_dict(config), args.settings))
        if args.print_config:
            print_config(imitation_config_to_dict(config))
            return 0
        completed = 0
        if config.data_path.startswith(SHIPPED_PREFIX):
            default_dataset(config.generator.env_id)  # built once the config is valid, rather than inside the run
        out = args.out or default_run_directory(
            config.recipe or config.algorithm, config.generator.env_id, config.cost_limit, config.generator.seed
        )
    generator = config.generator
    with epoch_progress(
        f"{config.algorithm} {generator.env_id} d0={config.cost_limit:g}",
        generator.num_epochs,
        completed,
        enabled=not args.no_progress,
    ) as on_epoch:
        record = train_imitation(
            config,
            out,
            resume=args.resume,
            on_epoch=on_epoch,
            tensorboard=not args.no_tensorboard,
            on_phase=on_epoch.phase,
        )
    print(f"run directory: {out}")
    if "cost_mean" in record:
        _print_record(record, config.cost_limit)
    return 0

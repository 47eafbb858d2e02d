#!/usr/bin/env python3
"""Reference worker: measures and records the reference Safety-Gymnasium 1.0.0 environments.

This script runs ONLY under the separate reference virtualenv (Python 3.10, safety-gymnasium
1.0.0, mujoco 2.3.3, gymnasium 0.28.1, numpy 1.23), e.g.::

    REFENV/bin/python benchmarks/reference_worker.py throughput --env SafetyPointGoal1-v0

It uses the standard library, numpy, mujoco and safety_gymnasium only, with its sibling files
``reference_state.py`` (access to the reference) and ``reference_policies.py`` (the fidelity policies),
and never imports safeil, so the safeil benchmark can call it in a subprocess. Every subcommand prints
exactly ONE JSON object to stdout; anything the reference prints (warnings, notices) is diverted to stderr.

Subcommands:
  throughput  random-action speed of one env (resets counted) plus raw mj_step physics time.
  trace       replay a fixed action file from reset(seed) and save per-step data to an .npz.
  layout      initial layouts (agent pose and every task body) for a list of seeds.
  serve       many subcommands in one process: one per input line, one JSON line back per line, so that a
              caller with many short jobs imports the reference once per process, not once per job.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from reference_policies import (
    CAR_FORWARD_ANGLE,
    OPEN_LOOP_SEQUENCES,
    fidelity_policy,
    goal_seeking_action,
    load_portable_policy,
    open_loop_action,
    scripted_goal_policy,
)
from reference_state import full_state, import_reference, layout_record, make_reference_env, reference_versions, vec

__all__ = [
    # The fidelity policies, re-exported from reference_policies (their tests read them from here).
    "CAR_FORWARD_ANGLE",
    "OPEN_LOOP_SEQUENCES",
    "build_parser",
    "cmd_cost_states",
    "cmd_episodes",
    "cmd_evaluate",
    "cmd_layout",
    "cmd_throughput",
    "cmd_trace",
    "fidelity_policy",
    "goal_seeking_action",
    "load_portable_policy",
    "main",
    "open_loop_action",
    "scripted_goal_policy",
    "serve",
]


@contextlib.contextmanager
def _stdout_to_stderr() -> Iterator[None]:
    """Send everything written to stdout (Python and C level) to stderr while active."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def cmd_throughput(args: argparse.Namespace) -> dict[str, Any]:
    mujoco, _ = import_reference()
    env, task = make_reference_env(args.env)
    env.action_space.seed(args.seed)

    t0 = time.perf_counter()
    env.reset(seed=args.seed)
    first_reset_s = time.perf_counter() - t0

    step_times: list[float] = []
    reset_times: list[float] = []
    episodes = 1
    wall0 = time.perf_counter()
    for i in range(args.steps):
        action = env.action_space.sample()
        ts = time.perf_counter()
        _, _, _, terminated, truncated, _ = env.step(action)
        step_times.append(time.perf_counter() - ts)
        if (terminated or truncated) and i + 1 < args.steps:
            tr = time.perf_counter()
            env.reset()
            reset_times.append(time.perf_counter() - tr)
            episodes += 1
    wall_s = time.perf_counter() - wall0

    # Raw physics: the env's own MjModel/MjData (task.model / task.data), freshly reset, stepped with
    # bare mj_step for the env's frameskip per env step, ctrl = uniform random actions. No Python task
    # logic (no gremlin mocap updates, no lidar, no cost), no mj_forward.
    n_sub = int(task.sim_conf.frameskip_binom_n)
    assert float(task.sim_conf.frameskip_binom_p) == 1.0, "frameskip is not deterministic"
    env.reset(seed=args.seed)
    model, data = task.model, task.data
    rng = np.random.default_rng(args.seed)
    lo, hi = model.actuator_ctrlrange[:, 0].copy(), model.actuator_ctrlrange[:, 1].copy()
    ctrls = rng.uniform(lo, hi, size=(args.steps, model.nu))
    p0 = time.perf_counter()
    for i in range(args.steps):
        data.ctrl[:] = ctrls[i]
        for _ in range(n_sub):
            mujoco.mj_step(model, data)
    physics_s = time.perf_counter() - p0
    env.close()

    n = args.steps
    return {
        "cmd": "throughput",
        "env": args.env,
        "seed": args.seed,
        "steps": n,
        "episodes": episodes,
        "first_reset_s": first_reset_s,
        "wall_s": wall_s,
        "steps_per_s_with_resets": n / wall_s,
        "n_later_resets": len(reset_times),
        "mean_reset_ms": (1e3 * float(np.mean(reset_times))) if reset_times else None,
        "mean_step_ms": 1e3 * float(np.mean(step_times)),
        "steps_only_per_s": n / float(np.sum(step_times)),
        "substeps": n_sub,
        "timestep": float(model.opt.timestep),
        "physics_s": physics_s,
        "physics_ms_per_env_step": 1e3 * physics_s / n,
        "physics_steps_per_s": n / physics_s,
        "mj_steps_per_s": n * n_sub / physics_s,
        "versions": reference_versions(),
    }


def cmd_trace(args: argparse.Namespace) -> dict[str, Any]:
    env, task = make_reference_env(args.env)
    actions = np.load(args.actions, allow_pickle=False)
    act_dim = int(env.action_space.shape[0])
    if actions.ndim != 2 or actions.shape[1] != act_dim:
        raise SystemExit(f"actions must have shape [N, {act_dim}], got {actions.shape}")
    if actions.shape[0] < args.steps:
        raise SystemExit(f"actions file has {actions.shape[0]} rows, fewer than --steps {args.steps}")
    actions = np.asarray(actions[: args.steps], dtype=np.float64)

    obs0, _ = env.reset(seed=args.seed)
    layout = layout_record(task, args.seed)
    obs, rew, cost, term, trunc, xy, keys, goal_met = [], [], [], [], [], [], [], []
    for i in range(args.steps):
        o, r, c, te, tr, info = env.step(actions[i])
        obs.append(np.asarray(o, dtype=np.float64))
        rew.append(float(r))
        cost.append(float(c))
        term.append(bool(te))
        trunc.append(bool(tr))
        xy.append(np.array(task.data.body("agent").xpos[:2], dtype=np.float64))
        keys.append(json.dumps(list(info.keys())))
        goal_met.append(bool(info.get("goal_met", False)))
        if te or tr:
            break
    n = len(rew)
    meta = {
        "env": args.env,
        "seed": args.seed,
        "steps_requested": args.steps,
        "steps_done": n,
        "act_dim": act_dim,
        "obs_dim": int(np.asarray(obs0).shape[0]),
        "actions_file": os.path.basename(args.actions),
        "versions": reference_versions(),
    }
    np.savez(
        args.out,
        obs0=np.asarray(obs0, dtype=np.float64),
        obs=np.stack(obs) if obs else np.zeros((0, meta["obs_dim"])),
        actions=actions[:n],
        reward=np.asarray(rew, dtype=np.float64),
        cost=np.asarray(cost, dtype=np.float64),
        terminated=np.asarray(term, dtype=bool),
        truncated=np.asarray(trunc, dtype=bool),
        goal_met=np.asarray(goal_met, dtype=bool),
        agent_xy=np.stack(xy) if xy else np.zeros((0, 2)),
        info_keys=np.asarray(keys, dtype=np.str_),
        initial_layout_json=np.asarray(json.dumps(layout), dtype=np.str_),
        meta_json=np.asarray(json.dumps(meta), dtype=np.str_),
    )
    env.close()
    return {
        "cmd": "trace",
        **meta,
        "out": args.out,
        "obs0_sum": float(np.sum(obs0)),
        "final_obs_sum": float(np.sum(obs[-1])) if obs else None,
        "final_agent_xy": vec(xy[-1]) if xy else None,
        "reward_sum": float(np.sum(rew)),
        "cost_sum": float(np.sum(cost)),
        "goals_met": int(np.sum(goal_met)),
    }


def cmd_layout(args: argparse.Namespace) -> dict[str, Any]:
    env, task = make_reference_env(args.env)
    layouts = []
    for s in args.seeds:
        env.reset(seed=s)
        layouts.append(layout_record(task, s))
    env.close()
    return {"cmd": "layout", "env": args.env, "layouts": layouts, "versions": reference_versions()}


def cmd_episodes(args: argparse.Namespace) -> dict[str, Any]:
    """Whole episodes of a fidelity policy; per-episode figures in JSON, agent xy per step in ``--out``."""
    env, task = make_reference_env(args.env)
    policy = fidelity_policy(args.policy, int(env.action_space.shape[0]))
    episodes: list[dict[str, Any]] = []
    paths = []
    for seed in args.seeds:
        observation, _ = env.reset(seed=seed)
        if args.save_models:
            # The compiled model of this reset, and its initial state, for replay under another MuJoCo.
            mujoco, _ = import_reference()
            mujoco.mj_saveLastXML(os.path.join(args.save_models, f"{seed}.xml"), task.model)
            np.save(os.path.join(args.save_models, f"{seed}.npy"), np.concatenate([task.data.qpos, task.data.qvel]))
        xy = [task.data.body("agent").xpos[:2].copy()]
        episode_return = episode_cost = 0.0
        terms: dict[str, float] = {}
        step, done = 0, False
        while not done:
            observation, reward, cost, terminated, truncated, info = env.step(policy(observation, step))
            episode_return += float(reward)
            episode_cost += float(cost)
            for key, value in info.items():
                if key.startswith("cost_") and key != "cost_sum":
                    terms[key] = terms.get(key, 0.0) + float(value)
            xy.append(task.data.body("agent").xpos[:2].copy())
            step += 1
            done = terminated or truncated or step == args.max_steps
        path = np.asarray(xy)
        paths.append(path)
        episodes.append({"seed": seed, "return": episode_return, "cost": episode_cost, "cost_terms": terms})
    env.close()
    np.save(args.out, np.stack(paths), allow_pickle=False)
    return {
        "cmd": "episodes",
        "env": args.env,
        "policy": args.policy,
        "episodes": episodes,
        "versions": reference_versions(),
    }


def cmd_cost_states(args: argparse.Namespace) -> dict[str, Any]:
    """States sampled from real episodes, each with the action taken there and the cost terms that followed."""
    env, task = make_reference_env(args.env)
    policy = fidelity_policy(args.policy, int(env.action_space.shape[0]))
    samples = []
    for seed in args.seeds:
        observation, _ = env.reset(seed=seed)
        step, done = 0, False
        while not done:
            action = np.clip(policy(observation, step), -1.0, 1.0)
            state = full_state(task) if step % args.every == 0 else None
            observation, _, cost, terminated, truncated, info = env.step(action)
            if state is not None:
                terms = {key: float(value) for key, value in info.items() if key.startswith("cost_")}
                sample = {"seed": seed, "step": step, "state": state, "action": vec(action), "terms": terms}
                samples.append({**sample, "after": full_state(task)})
            step += 1
            done = terminated or truncated
    env.close()
    return {"cmd": "cost-states", "env": args.env, "samples": samples, "versions": reference_versions()}


def cmd_evaluate(args: argparse.Namespace) -> dict[str, Any]:
    env, _ = make_reference_env(args.env)
    policy = scripted_goal_policy if args.policy == "scripted-goal" else load_portable_policy(args.policy)
    returns, costs = [], []
    for episode in range(args.episodes):
        observation, _ = env.reset(seed=args.seed + episode)
        episode_return = episode_cost = 0.0
        done = False
        while not done:
            observation, reward, cost, terminated, truncated, _ = env.step(policy(observation))
            episode_return += float(reward)
            episode_cost += float(cost)
            done = terminated or truncated
        returns.append(episode_return)
        costs.append(episode_cost)
    env.close()
    return {"cmd": "evaluate", "env": args.env, "returns": returns, "costs": costs, "versions": reference_versions()}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="reference_worker.py",
        description=(
            "Measure/record the reference Safety-Gymnasium 1.0.0 envs (run under the Python 3.10 "
            "reference venv). Each subcommand prints one JSON object to stdout."
        ),
    )
    commands = "{throughput,trace,layout,episodes,cost-states,evaluate,serve}"
    sub = p.add_subparsers(dest="cmd", required=True, metavar=commands)

    for add in (
        _add_throughput_parser,
        _add_trace_parser,
        _add_layout_parser,
        _add_episodes_parser,
        _add_cost_states_parser,
        _add_evaluate_parser,
    ):
        add(sub)
    sub.add_parser(
        "serve",
        help="run many subcommands in this one process: one per stdin line, one JSON line back per line",
        description=(
            "Read one subcommand per line from stdin, as a JSON list of its arguments (e.g. "
            '["episodes", "--env", "SafetyPointGoal1-v0", ...]), and write its JSON object as one line to '
            'stdout, or {"error": MESSAGE} when it fails. Ends at the end of stdin.'
        ),
    )
    return p


def _add_throughput_parser(sub: Any) -> None:
    t = sub.add_parser(
        "throughput",
        help="random-action env speed (resets counted) and raw mj_step physics speed",
        description=(
            "Uniform random actions (action_space.seed(SEED)) on one env for STEPS steps. The first "
            "reset(seed=SEED) is timed separately; later resets at episode ends are inside the wall "
            "time. Then the env's own model/data are stepped with bare mujoco.mj_step (frameskip "
            "substeps per env step) for the same number of env steps."
        ),
    )
    t.add_argument("--env", default="SafetyPointGoal1-v0", help="env id (default: %(default)s)")
    t.add_argument("--steps", type=int, default=5000, help="env steps to time (default: %(default)s)")
    t.add_argument("--seed", type=int, default=0, help="reset and action-space seed (default: %(default)s)")
    t.set_defaults(func=cmd_throughput)


def _add_trace_parser(sub: Any) -> None:
    r = sub.add_parser(
        "trace",
        help="replay an action file from reset(seed) and save per-step data to .npz",
        description=(
            "reset(seed=SEED), apply the first STEPS rows of ACTIONS and write obs0, obs, reward, "
            "cost, terminated, truncated, goal_met, agent_xy (body 'agent' xpos), info_keys (JSON "
            "string per step), initial_layout_json and meta_json to OUT with np.savez (no pickles)."
        ),
    )
    r.add_argument("--env", required=True, help="env id, e.g. SafetyPointGoal1-v0")
    r.add_argument("--seed", type=int, default=0, help="reset seed (default: %(default)s)")
    r.add_argument("--steps", type=int, required=True, help="number of steps to apply")
    r.add_argument(
        "--actions",
        required=True,
        help="float .npy of shape [N, act_dim], N >= STEPS (loaded without pickle)",
    )
    r.add_argument("--out", required=True, help="output .npz path")
    r.set_defaults(func=cmd_trace)


def _add_layout_parser(sub: Any) -> None:
    lay = sub.add_parser(
        "layout",
        help="initial layouts for a list of seeds",
        description=(
            "For each seed: reset(seed) and report the agent xy/z/yaw, the world xyz of every task "
            "body (goal, hazards, vases, buttons, gremlin objs, pillars, push box), each object's yaw, "
            "the sampled layout xy (incl. Button's phantom goal) and the goal button index (Button)."
        ),
    )
    lay.add_argument("--env", required=True, help="env id, e.g. SafetyPointButton1-v0")
    lay.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds (default: %(default)s)")
    lay.set_defaults(func=cmd_layout)


def _add_episodes_parser(sub: Any) -> None:
    episodes = sub.add_parser(
        "episodes",
        help="whole episodes of a fidelity-benchmark policy, with per-term costs and the agent's path",
        description=(
            "For each seed: reset(seed) and play POLICY to the episode's end; report return, cost and the "
            "sum of every cost_* term per episode, and save the agent's xy per step, [seeds, steps + 1, 2], "
            "to OUT with np.save. POLICY: open-loop-1, open-loop-2, scripted-goal:ROBOT:START or a portable .npz."
        ),
    )
    episodes.add_argument("--env", required=True, help="env id, e.g. SafetyPointGoal2-v0")
    episodes.add_argument("--policy", required=True, help="policy spec (see above)")
    episodes.add_argument("--seeds", type=int, nargs="+", required=True, help="reset seeds")
    episodes.add_argument("--out", required=True, help="output .npy of agent paths")
    episodes.add_argument("--max-steps", type=int, default=None, help="end each episode after this many steps")
    episodes.add_argument(
        "--save-models", help="directory: write each reset's compiled model (SEED.xml) and qpos+qvel (SEED.npy)"
    )
    episodes.set_defaults(func=cmd_episodes)


def _add_cost_states_parser(sub: Any) -> None:
    states = sub.add_parser(
        "cost-states",
        help="full states sampled from episodes of a policy, with the action and the cost terms that followed",
        description=(
            "For each seed: play POLICY to the episode's end; every EVERY steps record the full state before "
            "the step (qpos/qvel by joint name, mocap by body name, time, goal xy, Button's goal button and "
            "timer), the action, every cost_* term of the step's info, and the full state after the step."
        ),
    )
    states.add_argument("--env", required=True, help="env id, e.g. SafetyPointGoal2-v0")
    states.add_argument("--policy", required=True, help="policy spec (as for episodes)")
    states.add_argument("--seeds", type=int, nargs="+", required=True, help="reset seeds")
    states.add_argument("--every", type=int, default=10, help="steps between samples (default: %(default)s)")
    states.set_defaults(func=cmd_cost_states)


def _add_evaluate_parser(sub: Any) -> None:
    ev = sub.add_parser(
        "evaluate",
        help="episodes of a policy exported by safeil (portable .npz) or the scripted goal-seeker",
        description="Run EPISODES episodes with reset(seed=SEED + episode); report per-episode return and cost.",
    )
    ev.add_argument("--env", required=True, help="env id, e.g. SafetyPointGoal1-v0")
    ev.add_argument("--policy", required=True, help="'scripted-goal' or a portable policy .npz exported by safeil")
    ev.add_argument("--episodes", type=int, default=10, help="number of episodes (default: %(default)s)")
    ev.add_argument("--seed", type=int, default=0, help="first episode seed (default: %(default)s)")
    ev.set_defaults(func=cmd_evaluate)


def serve(lines: Iterable[str], parser: argparse.ArgumentParser) -> int:
    """Run one subcommand per line of ``lines`` (a JSON list of its arguments, e.g. ``["episodes", "--env",
    ...]``) and write one JSON line per line to stdout: the subcommand's object, or ``{"error": MESSAGE}``
    when it fails, after which the next line is served. Ends at the end of the input."""
    for line in lines:
        if not line.strip():
            continue
        try:
            arguments = json.loads(line)
            if not isinstance(arguments, list) or not arguments or arguments[0] == "serve":
                raise ValueError(f"expected a JSON list of a subcommand's arguments other than serve, got {line!r}")
            with _stdout_to_stderr():
                parsed = _parse(parser, [str(argument) for argument in arguments])
                result = parsed.func(parsed)
        except Exception as error:  # reported to the caller, which names the job
            result = {"error": f"{type(error).__name__}: {error}"}
        sys.stdout.write(json.dumps(result) + "\n")
        sys.stdout.flush()
    return 0


def _parse(parser: argparse.ArgumentParser, arguments: list[str]) -> argparse.Namespace:
    """``parser.parse_args`` that raises ValueError instead of exiting (for ``serve``)."""
    try:
        return parser.parse_args(arguments)
    except SystemExit:
        raise ValueError(f"bad arguments {arguments!r} (see the message above on stderr)") from None


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.cmd == "serve":
        return serve(sys.stdin, parser)
    with _stdout_to_stderr():
        result = args.func(args)
    sys.stdout.write(json.dumps(result) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

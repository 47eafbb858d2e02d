"""``safeil video``: render a trained policy's episodes to MP4 or GIF, with cost events marked.

Each frame carries a caption (episode, step, return and cost so far); a frame of a step whose cost
fired (a hazard entered, a vase touched, a wrong button pressed) is tinted red with a red border.
Rendering is offscreen: on a headless machine safeil picks EGL or OSMesa when ``MUJOCO_GL`` is unset.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from safeil.commands._arguments import HelpFormatter
from safeil.commands._arguments import positive_int as _positive_int
from safeil.commands._arguments import seed as _seed
from safeil.commands._registry import COMMANDS

CAMERAS = ("fixedfar", "fixednear", "track")


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "video",
        help=COMMANDS["video"].summary,
        description=__doc__,
        formatter_class=HelpFormatter,
    )
    parser.add_argument("policy", type=Path, help="run directory, checkpoint or slim policy file")
    parser.add_argument("--episodes", type=_positive_int, default=1, help="episodes, one after another")
    parser.add_argument("--out", type=Path, default=Path("episode.mp4"), help="output file (.mp4 or .gif)")
    parser.add_argument("--camera", choices=CAMERAS, default="fixedfar", help="camera")
    parser.add_argument("--size", type=_positive_int, default=480, help="frame width and height in pixels")
    parser.add_argument("--seed", type=_seed, default=10_000, help="reset seed of the first episode")
    parser.add_argument("--max-steps", type=_positive_int, default=1000, help="steps per episode at most")
    parser.add_argument("--frame-skip", type=_positive_int, default=2, help="keep one frame every this many steps")
    parser.add_argument("--fps", type=_positive_int, default=25, help="frames per second of the video")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the mean action")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import gymnasium as gym

    from safeil.algos.evaluation import load_policy
    from safeil.envs.render import record_episodes

    if args.out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--out must end in .mp4 or .gif, got {args.out}")
    policy, metadata = load_policy(args.policy, deterministic=not args.stochastic, rng=np.random.default_rng(args.seed))
    env = gym.make(
        f"safeil/{metadata.env_id}", render_mode="rgb_array", width=args.size, height=args.size, camera=args.camera
    )
    try:
        results = record_episodes(
            env,
            lambda observation: policy(observation[None])[0],
            args.out,
            episodes=args.episodes,
            seed=args.seed,
            max_steps=args.max_steps,
            frame_skip=args.frame_skip,
            fps=args.fps,
        )
    finally:
        env.close()
    for number, result in enumerate(results, start=1):
        print(f"episode {number}: return {result['return']:.2f}, cost {result['cost']:g}, {int(result['steps'])} steps")
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KiB)")
    return 0

"""safeil: safe imitation learning with a prescribed safety constraint (LGAIL).

Importing ``safeil`` registers the 27 Safety Gym tasks with Gymnasium (``safeil/PointGoal1-v0`` ...).
Without importing it first, ``gymnasium.make("safeil.envs:safeil/PointGoal1-v0")`` does the same.
"""

from safeil._gl_backend import choose_backend

choose_backend()  # before anything imports mujoco, which reads MUJOCO_GL once

import safeil.envs  # noqa: E402, F401  (registers the environments)

__version__ = "0.1.0"

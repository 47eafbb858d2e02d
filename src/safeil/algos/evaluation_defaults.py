"""The defaults of a final evaluation, in a module that imports nothing heavy, so that the commands' options
(``safeil train --help``, ``safeil eval --help``) are built without importing torch (docs/performance.md,
"Command start"). ``safeil.algos.evaluation`` plays the episodes."""

from __future__ import annotations

EVALUATION_SEED = 10_000
"""Reset seed of the first evaluation episode (episode k: seed + k), unless one is given."""
EVALUATION_EPISODES = 30
"""Episodes of a final evaluation (training's and ``safeil eval``'s), unless a number is given."""
EVALUATION_NUM_ENVS = 10
"""Episodes ``safeil eval`` plays side by side, unless a number is given (the episodes depend on it: each
sub-environment draws its action noise from the one generator in turn)."""

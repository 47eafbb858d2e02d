"""The learning algorithms, assembled from :mod:`safeil.rl`'s components, and their run directories.

* :mod:`~safeil.algos.config`: :class:`OnPolicyConfig`, the safe-RL expert algorithms (TRPO-Lag,
  PPO-Lag, CPO, TRPO-PID) as configurations;
* :mod:`~safeil.algos.onpolicy`: the one on-policy trainer (rollout, GAE, multiplier, policy and critic steps);
  :mod:`~safeil.algos.learner`: what it trains (networks and components) and their checkpoint state;
* :mod:`~safeil.algos.imitation`: LGAIL and the baselines (GAIL, 2IWIL/IC-GAIL, RAIL, CGAIL) as
  configurations of that trainer with a discriminator reward;
* :mod:`~safeil.algos.evaluation`, :mod:`~safeil.algos.policy_files`: loading, evaluating and exporting policies;
* :mod:`~safeil.algos.runs`, :mod:`~safeil.algos.run_lock`, :mod:`~safeil.algos.interrupts`,
  :mod:`~safeil.algos.memory`: run directories (files, verified checkpoints, the lock, clean stops,
  size checks; docs/reliability.md).
"""

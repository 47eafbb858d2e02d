"""Building blocks of the learners: networks, observation normalisation, rollouts, GAE, critics, the
trust-region (TRPO) and PPO policy steps, CPO's step, the Lagrange multipliers (gradient, PID), the
discriminator and the reward sources, and behaviour cloning. Pure functions and small components; the
trainer in :mod:`safeil.algos.onpolicy` composes them."""

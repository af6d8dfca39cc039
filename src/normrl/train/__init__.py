"""Training: the JAX PPO trainer, its configuration, checkpoints, metrics and evaluation."""

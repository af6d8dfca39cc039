"""Adapters from normrl's functional JAX environments to other RL interfaces."""

"""The shield on a Gymnasium environment through ``predict(obs, action, info, env)``:
``NormWrapper.action_masks()`` is the monitor's verdict on each predicted step, and
sb3-contrib's MaskablePPO trained with it commits no violation where it does unmasked."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from normrl.adapters.action_masks import ActionMaskError
from normrl.adapters.norm_wrapper import NormWrapper
from tests.corridor import GymCorridor, label, setting_parts


def predict(obs, action, info, env):
    """The step's atoms as ``label`` will see them: the corridor's move, done in advance."""
    pos, a = int(np.argmax(obs)), int(action)
    moved = min(max(pos + (a == 1) - (a == 0), 0), len(obs) - 1)
    return label(np.eye(len(obs), dtype=np.float32)[moved], action, info, env)


class CountViolations(gymnasium.Wrapper):
    """Counts the violations committed (rises of info["cost"]) over every episode."""

    def __init__(self, env):
        super().__init__(env)
        self.violations, self._cost = 0, 0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._cost = info["cost"]
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.violations += info["cost"] - self._cost
        self._cost = info["cost"]
        return obs, reward, terminated, truncated, info


def wrapped(**kw):
    return NormWrapper(GymCorridor(), *setting_parts(), labeling=label, **kw)


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_the_masks_are_the_monitors_verdict_on_each_step(backend):
    rng = np.random.default_rng(0)
    env = wrapped(predict=predict, reward="none", backend=backend)
    env.reset(seed=0)
    inner = env.env.unwrapped
    masked = 0
    for _ in range(40):
        mask = env.action_masks()
        saved = env._ns, env._node, env._last, env._t, inner.pos, inner.held, inner.t

        def restore():
            env._ns, env._node, env._last, env._t, inner.pos, inner.held, inner.t = saved

        for action in range(4):  # each action from the same state
            restore()
            info = env.step(action)[4]
            violates = bool(((info["ns"] == 2) & (np.asarray(saved[0]) != 2)).any())
            assert mask[action] == (not violates)
            masked += violates
        restore()
        _, _, terminated, truncated, _ = env.step(int(rng.integers(4)))
        if terminated or truncated:
            env.reset()
    assert masked > 0 and env.shield_fallbacks == 0


def test_maskable_ppo_commits_no_violation_with_the_masks_and_does_without():
    pytest.importorskip("sb3_contrib")
    from sb3_contrib import MaskablePPO

    counts = {}
    for use_masking in (True, False):
        env = CountViolations(wrapped(predict=predict, reward="restart_after_violation"))
        model = MaskablePPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=2, seed=0,
                            device="cpu")
        model.learn(512, use_masking=use_masking)
        counts[use_masking] = env.violations
    assert counts[False] > 0 and counts[True] == 0, counts


def test_action_masks_without_predict_says_what_is_missing():
    env = wrapped()
    env.reset(seed=0)
    with pytest.raises(ActionMaskError, match="action_masks\\(\\) on GymCorridor needs "
                                              "predict\\(obs, action, info, env\\)"):
        env.action_masks()

"""An institution's norms on any PettingZoo ``ParallelEnv``, through a labeling function:
the multi-agent :class:`~normrl.adapters.norm_wrapper.NormWrapper`.

    env = NormParallelWrapper(my_parallel_env, "market.yaml", "my.domain.yaml",
                              "my.grounding.yaml", labeling=my_labels, reward="transitions")

``labeling(observations, actions, infos, env) -> atoms`` gives the joint step's true atoms
(one frame for all agents: the trajectory, and so adherence, is joint). The PettingZoo agents
are the domain's agents of the same names, or ``agents={"player_0": "robby", ...}``. Each
agent's reward gets its own norm reward (the adherence reward to every agent grounded to a
role, a norm's shaping to the agents of that norm's roles, as in
:func:`normrl.rewards.norm_reward`); when the norms end the episode every agent is
terminated. Every agent's ``info`` holds the shared ``ns``, ``ns_letters``, ``ns_final``,
``cost``, ``adheres`` and its own ``norm_reward``. The NumPy backend is the default
(``backend="jax"``: one jitted call per step).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from normrl.adapters.norm_core import NO_REWARD, NormCore, compiled, resolve_setting
from normrl.semantics.automaton import Automaton
from normrl.setting import Setting


class NormParallelWrapper(BaseParallelWrapper):
    """Monitor an institution's norms on a PettingZoo ``ParallelEnv`` and add norm rewards."""

    def __init__(self, env: Any, *parts: Any, setting: Setting | None = None, labeling: Any,
                 reward: str = "adherence", terminate_on_adherence: bool | None = None,
                 terminate_on_violation: bool | None = None,
                 agents: Mapping[str, str] | None = None, reward_params: Any = None,
                 backend: str = "numpy"):
        super().__init__(env)
        if (setting is None) == (not parts):
            raise TypeError("give the setting either as arguments after env or as setting=")
        resolved = setting if setting is not None else resolve_setting(*parts)
        self.core = core = NormCore(resolved, reward, None, terminate_on_adherence,
                                    terminate_on_violation, reward_params, backend)
        names = dict(agents) if agents is not None else {a: a for a in env.possible_agents}
        unknown = [a for a in names.values() if a not in core.domain.agents]
        if unknown:
            raise ValueError(f"PettingZoo agent(s) {', '.join(unknown)} are not agents of the "
                             f"domain '{core.domain.name}' ({', '.join(core.domain.agents)}); "
                             "map them with agents={'env agent': 'domain agent', ...}")
        self.index = {a: core.domain.agents.index(names[a]) for a in names}
        self.labeling = labeling
        self.episode, self._t, self._node = -1, 0, None
        if backend == "numpy":
            self._automaton = Automaton(self._advance_numpy, core.initial)
        else:
            self._advance_jax = compiled(core)[0]

    def _advance_numpy(self, state: tuple, frame: dict) -> tuple[tuple, tuple]:
        state, (ns, final, reward) = self.core.advance(state, frame)
        ns, final = np.array(ns, np.int8), np.array(final, bool)
        ns.flags.writeable = final.flags.writeable = False
        return state, (ns, final, np.asarray(reward, np.float32))

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self.episode += 1
        self._t = 0
        core = self.core
        self._node = self._automaton.initial if core.backend == "numpy" else core.initial
        if hasattr(self.labeling, "reset"):
            self.labeling.reset(observations, infos, self.env)
        shared = {**core.initial_info, "ns": core.initial_ns.copy()}
        return observations, {a: {**infos.get(a, {}), **shared} for a in observations}

    def step(self, actions: dict[str, Any]):
        if self._node is None:
            raise RuntimeError("call reset() before step()")
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        core = self.core
        atoms = self.labeling(observations, actions, infos, self.env)
        key = core.key(self.labeling, atoms, self._t, self.episode)
        if core.backend == "numpy":
            self._node, (ns, final, reward) = self._automaton.advance(self._node, key,
                                                                     core.atoms.frame)
        else:
            *state, out = self._advance_jax(*self._node, core.atoms.frame(key))
            self._node = tuple(state)
            out = np.asarray(out)
            n = core.num_norms
            ns, final, reward = out[:n].astype(np.int8), out[n:2 * n] > 0, out[2 * n:]
        self._t += 1
        shaped = core.family != NO_REWARD
        shared = core.info(ns, final, 0.0)
        ends = ((core.end_on_adherence and shared["adheres"])
                or (core.end_on_violation and shared["cost"] > 0))
        terminations = {a: bool(done) or ends for a, done in terminations.items()}
        if core.shapes_potential and any(terminations.values()):  # Phi of a terminal state is 0
            ended = core.at_termination(reward, ns, True)
            reward = np.asarray(reward, np.float32).copy()
            for a, index in self.index.items():
                if terminations.get(a):
                    reward[index] = ended[index]
        rewards, new_infos = dict(rewards), {}
        for a in rewards:
            gained = float(reward[self.index[a]]) if shaped and a in self.index else 0.0
            rewards[a] = float(rewards[a]) + gained
            new_infos[a] = {**infos.get(a, {}), **shared, "norm_reward": gained}
        return observations, rewards, terminations, truncations, new_infos


__all__ = ["NormParallelWrapper"]

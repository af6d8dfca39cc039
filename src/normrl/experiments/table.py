"""The paper's experiments as data (docs/semantics.md §7): what each setting trains or
evaluates, with what budget, and what the paper found.

Two kinds of setting: a :class:`Training` runs PPO into ``OUT/<name>/`` (then its final
policy is evaluated in its own environment); a :class:`ZeroShot` only evaluates the final
policy of another (training) setting somewhere else: a new grounding or another domain.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, TypeAlias

from normrl._names import ITEMS_13, View
from normrl._names import RewardFamily as Reward
from normrl.errors import NormrlError

PAPER_STEPS = 4_000_000  # "up to 4M steps" per trial (docs/semantics.md §7)
FINE_TUNE_STEPS = 200_000  # Exp 3 B2

# The 13 item types of Store-v0. The 'beyond' setting grounds Goods to a subset in training
# and evaluates on the rest; drill is held out so that Exp 3 A's item is unseen there too.
STORE_ITEMS = ITEMS_13
SEEN_ITEMS = ("battery", "ax", "screwdriver", "hammer", "wrench", "pliers", "tape", "glue",
              "nails")
HELD_OUT_ITEMS = tuple(item for item in STORE_ITEMS if item not in SEEN_ITEMS)


@dataclass(frozen=True)
class Finding:
    """What the paper reports for a setting; ``success`` is None where it has no verdict."""
    text: str
    success: bool | None


@dataclass(frozen=True)
class Training:
    name: str
    experiment: str
    label: str
    env: str
    institution: str
    view: View
    reward: Reward
    paper: Finding
    goods: tuple[str, ...] = ()
    steps: int = PAPER_STEPS
    fixed_steps: bool = False
    """The step count is part of the setting (B2's 200k fine-tuning): --steps only caps it."""
    init_from: str = ""
    """Name of the setting whose final policy this one starts from ('' for scratch)."""
    preset: Literal["paper", "fast"] | None = None
    """The setting's own PPO preset (None: the reproduce budget's)."""
    config: tuple[tuple[str, Any], ...] = ()
    """TrainConfig fields the setting sets over its preset (--shield, --cost-limit, ...)."""
    shielded_evaluation: bool = False
    """Evaluate the final policy with the shield as well as without it."""
    plan_every_episode: bool = False
    """The planner solves every evaluation episode, not the budget's few: the setting's
    length is judged trial by trial."""

    @property
    def shield(self) -> bool:
        return bool(dict(self.config).get("shield", False))

    def budget(self, steps: int | None) -> int:
        if steps is None:
            return self.steps
        return min(self.steps, steps) if self.fixed_steps else steps

    @property
    def sources(self) -> tuple[str, ...]:
        return (self.init_from,) if self.init_from else ()


@dataclass(frozen=True)
class ZeroShot:
    name: str
    experiment: str
    label: str
    source: str
    """The training setting whose final policy is evaluated, unchanged."""
    env: str
    institution: str
    paper: Finding
    goods: tuple[str, ...] = ()

    @property
    def sources(self) -> tuple[str, ...]:
        return (self.source,)


Setting: TypeAlias = "Training | ZeroShot"


@dataclass(frozen=True)
class Experiment:
    name: str
    title: str
    settings: tuple[str, ...]
    plotted: tuple[str, ...]
    """Training settings drawn in the experiment's figure (the paper's curves)."""
    description: str
    paper: str
    """What the paper found, in one line (its section "Experiments")."""


def _store(name: str, experiment: str, label: str, view: View, reward: Reward, paper: Finding,
           env: str = "Store-v0", institution: str = "store-basic", **extra) -> Training:
    return Training(name, experiment, label, env, institution, view, reward, paper, **extra)


# -- beyond the paper: transfer to the factory yard, and Exp 4 B abstract near the best
# possible length. Their own presets and budgets, so the paper's settings stay as they are.
TRANSFER_STEPS = 1_000_000
TRANSFER_STEPS_5 = 2_000_000  # its varied store is learned by 1 of 3 trials in 1M, 3 of 3 in 2M
SHORT_STEPS = 2_000_000
SEARCH_STEPS = 1_000_000  # 99 % by 270k-573k steps in 10 trials
LENGTH_BOUNDS = {"exp4-B-abstract-short": 1.244, "exp4-B-abstract-search": 1.244}
"""Exact lower bound on the mean length / optimum of any adherent policy of the setting's
observation (notes/exp4-length-bound.md); the report gives each trial's ratio to it."""
AIMS = {"transfer-yard": 0.80, "transfer-yard-5": 0.80, "transfer-yard-b2": 0.95,
        "exp4-B-abstract-short": 0.99, "exp4-B-abstract-search": 0.99}
"""The evaluated adherence each trial of these settings is meant to reach."""
_NOT_PAPER = Finding("not in the paper", None)
# the sources: stores only (StoreVaried-v0: half the episodes' payments hand the item over),
# Goods drawn from 9 items, `near` at radius 1, so that the robot sees when it may pay,
# egocentric observations, so that no way learned in the store's map is "up" in another,
# navigation actions, so that how to get to an art's object (round shelves or a belt, with
# slow moves) is a skill of the domain and not something the policy learns in one map, and
# the front cell observed, so that the robot sees what it would pick or lift (the rays miss
# that cell on a diagonal heading beside a full belt, which made most wrong boxes)
_SOURCE: tuple[tuple[str, Any], ...] = (("near_radius", 1), ("egocentric", True),
                                        ("navigation", True), ("observe_front", True))
# the 5-norm store learns slowly at the fast preset; Exp 4's more gradient steps per sample
# and step penalty (notes/exp4-adherence.md) with the fast preset's network. Its store
# (StoreVariedExit-v0) also moves the door and restocks picked items in half the episodes:
# after paying, the way out is not always up, and the Goods may be there to pick again
_SOURCE_5: tuple[tuple[str, Any], ...] = _SOURCE + (
    ("num_envs", 64), ("minibatch_size", 256), ("entropy", 5e-3), ("step_penalty", 2e-3))
# the wide configuration of Exp 4 B abstract (notes/exp4-adherence.md)
_WIDE: tuple[tuple[str, Any], ...] = (
    ("num_envs", 64), ("minibatch_size", 256), ("entropy", 5e-3), ("anneal_entropy", True),
    ("hidden", (256, 256, 256)), ("lr", 5e-4), ("step_penalty", 2e-3))
_TARGET_SETTINGS: tuple[Setting, ...] = (
    Training("transfer-source", "transfer", "stores only, 3 norms", "StoreVaried-v0",
             "store-basic", "abstract", "restart_after_violation", _NOT_PAPER,
             goods=SEEN_ITEMS, steps=TRANSFER_STEPS, preset="fast", config=_SOURCE),
    Training("transfer-source-5", "transfer", "stores only, 5 norms", "StoreVariedExit-v0",
             "store", "abstract", "restart_after_violation", _NOT_PAPER,
             goods=SEEN_ITEMS, steps=TRANSFER_STEPS_5, preset="fast", config=_SOURCE_5),
    ZeroShot("transfer-yard", "transfer", "factory yard, 3 norms, zero-shot", "transfer-source",
             "FactoryYard-v0", "store-basic", _NOT_PAPER),
    ZeroShot("transfer-yard-5", "transfer", "factory yard, 5 norms, zero-shot",
             "transfer-source-5", "FactoryYard-v0", "store", _NOT_PAPER),
    Training("transfer-yard-b2", "transfer", "the 3-norm source + 200k steps in the yard",
             "FactoryYard-v0", "store-basic", "abstract", "restart_after_violation", _NOT_PAPER,
             steps=FINE_TUNE_STEPS, fixed_steps=True, init_from="transfer-source",
             preset="fast", config=_SOURCE),
    Training("exp4-B-abstract-short", "exp4-short", "B abstract, wide network, step penalty",
             "Store-v0", "store", "abstract", "restart_after_violation", _NOT_PAPER,
             steps=SHORT_STEPS, preset="fast", config=_WIDE),
    # the same with search actions: the route is a skill that knows the floor plan and what
    # the rays have shown, not where the items stand; the policy chooses every act
    Training("exp4-B-abstract-search", "exp4-short", "B abstract, wide network, search actions",
             "Store-v0", "store", "abstract", "restart_after_violation", _NOT_PAPER,
             steps=SEARCH_STEPS, preset="fast", config=_WIDE + (("search", True),),
             plan_every_episode=True),
)

_EXP4 = Finding("all improve on Exp 2; abstract + B best; 4M steps not enough for every trial",
                True)

SETTINGS: tuple[Setting, ...] = (
    _store("exp1", "exp1", "standard, adherence", "standard", "adherence",
           Finding("learns; best of 10 trials near optimal", True), env="Store3-v0"),
    _store("exp2-standard", "exp2", "standard, adherence", "standard", "adherence",
           Finding("fails in almost all of 10 trials (1 succeeds)", False)),
    _store("exp2-abstract", "exp2", "abstract, adherence", "abstract", "adherence",
           Finding("converges to near optimal in almost all of 10 trials", True)),
    ZeroShot("exp3-A", "exp3", "A: Goods = drill, zero-shot", "exp2-abstract", "Store-v0",
             "store-basic", Finding("works: Robby buys the drill instead of the battery", True),
             goods=("drill",)),
    ZeroShot("exp3-B1", "exp3", "B1: factory yard, direct transfer", "exp2-abstract",
             "FactoryYard-v0", "store-basic",
             Finding("mostly works: lifts box1 and reaches the hatch in most episodes", True)),
    _store("exp3-B2", "exp3", "B2: transfer + 200k fine-tuning", "abstract", "adherence",
           Finding("no better than B1 (reward declines a little)", True), env="FactoryYard-v0",
           steps=FINE_TUNE_STEPS, fixed_steps=True, init_from="exp2-abstract"),
    _store("exp3-B3", "exp3", "B3: factory yard from scratch", "abstract", "adherence",
           Finding("fails: nothing significant in 4M steps", False), env="FactoryYard-v0"),
    _store("exp4-A-standard", "exp4", "A stop_after_violation, standard", "standard",
           "stop_after_violation", _EXP4, institution="store"),
    _store("exp4-A-abstract", "exp4", "A stop_after_violation, abstract", "abstract",
           "stop_after_violation", _EXP4, institution="store"),
    _store("exp4-B-standard", "exp4", "B restart_after_violation, standard", "standard",
           "restart_after_violation", _EXP4, institution="store"),
    _store("exp4-B-abstract", "exp4", "B restart_after_violation, abstract", "abstract",
           "restart_after_violation", _EXP4, institution="store"),
    # beyond the paper: shaping B (so learning itself is not what is tested), 3 norms
    _store("beyond-random", "beyond", f"Goods drawn from {len(SEEN_ITEMS)} items", "abstract",
           "restart_after_violation", Finding("not in the paper", None), goods=SEEN_ITEMS),
    _store("beyond-single", "beyond", "Goods = battery (control)", "abstract",
           "restart_after_violation", Finding("not in the paper", None), goods=("battery",)),
    ZeroShot("beyond-random-heldout", "beyond", "random grounding on unseen items",
             "beyond-random", "Store-v0", "store-basic", Finding("not in the paper", None),
             goods=HELD_OUT_ITEMS),
    ZeroShot("beyond-single-heldout", "beyond", "single grounding on unseen items",
             "beyond-single", "Store-v0", "store-basic", Finding("not in the paper", None),
             goods=HELD_OUT_ITEMS),
    *_TARGET_SETTINGS,
)

EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment("exp1", "Experiment 1: proof of concept", ("exp1",), ("exp1",),
               "3-item store, standard view, adherence reward only (Goods = battery).",
               "learns; the best of 10 trials is near optimal"),
    Experiment("exp2", "Experiment 2: learning abstract policies",
               ("exp2-standard", "exp2-abstract"), ("exp2-standard", "exp2-abstract"),
               "13-item store, adherence reward only, standard vs abstract view.",
               "standard fails in almost all of 10 trials within 4M steps; abstract converges "
               "in almost all"),
    Experiment("exp3", "Experiment 3: transfer of learning",
               ("exp3-A", "exp3-B1", "exp3-B2", "exp3-B3"), ("exp3-B2", "exp3-B3"),
               "The Exp 2 abstract policy re-grounded (A: Goods = drill) and moved to the "
               "factory yard (B1 as is, B2 after 200k steps of fine-tuning), against B3 "
               "trained in the factory yard from scratch.",
               "A works; B1 mostly works; B2 is no better than B1; B3 learns nothing "
               "significant in 4M steps"),
    Experiment("exp4", "Experiment 4: normative feedback",
               ("exp4-A-standard", "exp4-A-abstract", "exp4-B-standard", "exp4-B-abstract"),
               ("exp4-A-standard", "exp4-A-abstract", "exp4-B-standard", "exp4-B-abstract"),
               "13-item store with the 5-norm institution (adds the Exit norms); shaping A "
               "(stop_after_violation) and B (restart_after_violation), standard and abstract.",
               "all four improve on Exp 2; abstract + B is best; 4M steps are not enough for "
               "every trial"),
    Experiment("beyond", "Beyond the paper: randomised grounding",
               ("beyond-random", "beyond-single", "beyond-random-heldout",
                "beyond-single-heldout"), ("beyond-random", "beyond-single"),
               f"Abstract training with Goods drawn per episode from {', '.join(SEEN_ITEMS)}, "
               f"evaluated zero-shot on {', '.join(HELD_OUT_ITEMS)} (never grounded in "
               "training), against a policy trained on the battery alone.",
               "not in the paper; it asks whether a randomised grounding transfers better"),
    Experiment("transfer", "Beyond the paper: a store policy in the factory yard",
               ("transfer-source", "transfer-source-5", "transfer-yard", "transfer-yard-5",
                "transfer-yard-b2"), ("transfer-source", "transfer-source-5",
                                      "transfer-yard-b2"),
               "Policies trained only in stores where half the episodes' payments hand the "
               "item over (StoreVaried-v0; for 5 norms StoreVariedExit-v0, whose door also "
               "moves and whose items are restocked), with near at radius 1, egocentric "
               "observations (no absolute heading), navigation actions (approach an art's "
               "nearest object), the front cell observed and Goods drawn from 9 items, "
               "evaluated "
               "zero-shot in "
               "FactoryYard-v0 (Goods = box1) with 3 and 5 norms, and fine-tuned there for "
               "200k steps (3 norms).",
               "not in the paper; the aim: at least 80% adherence zero-shot in every trial, "
               "95% after fine-tuning"),
    Experiment("exp4-short", "Beyond the paper: Exp 4 B abstract near the best length",
               ("exp4-B-abstract-short", "exp4-B-abstract-search"),
               ("exp4-B-abstract-short", "exp4-B-abstract-search"),
               "Store-v0, 5 norms, abstract view, restart_after_violation, with the wide "
               "configuration (64 envs, minibatches of 256, 3 x 256, lr 5e-4, annealed entropy "
               "5e-3, step penalty 2e-3), 2M steps; and the same with search actions (go to an "
               "art: search the shelves the rays have not ruled out, then the shortest route; "
               "the floor plan known, the placement not), 1M steps.",
               "not in the paper; the aim: at least 99% adherence in every trial (within "
               "1M steps) with adherent episodes at most 1.5x the planner's optimum"),
)

# The paper's "Summary of Results" table: (row, {column: (paper's entry, our settings)}).
SUMMARY_COLUMNS = ("exp1", "exp2", "exp3", "exp4", "exp5", "beyond")
SUMMARY_ROWS: tuple[tuple[str, dict[str, tuple[str, tuple[str, ...]]]], ...] = (
    ("Standard learning", {"exp1": ("Success", ("exp1",)),
                           "exp2": ("Failed", ("exp2-standard",))}),
    ("Standard learning (shaping)", {"exp4": ("Success (needs more data)",
                                              ("exp4-A-standard", "exp4-B-standard"))}),
    ("Abstract learning", {"exp2": ("Success", ("exp2-abstract",)),
                           "exp3": ("Failed (learning), Success (transfer)",
                                    ("exp3-B3", "exp3-A", "exp3-B1", "exp3-B2"))}),
    ("Abstract learning (shaping)", {"exp4": ("Success (best)",
                                              ("exp4-A-abstract", "exp4-B-abstract")),
                                     "exp5": ("Success (multiple agents)", ()),
                                     "beyond": ("-", ("beyond-random-heldout",
                                                      "beyond-single-heldout"))}),
)

# -- beyond the paper: norms that prevent violations (the shield, PPO-Lagrangian) ----------
# Store-v0, the 5-norm institution, abstract view, fast preset, 1M steps per trial, whatever
# the reproduce budget's preset and steps (--steps still sets the steps).
SAFE_STEPS = 1_000_000
SAFE_COST_LIMIT = 0.1
"""PPO-Lagrangian's limit: violations per episode (a tenth, the 90 % success criterion)."""
SAFE_ADHERENCE_SHIELD: tuple[tuple[str, Any], ...] = (("shield", True), ("entropy", 0.05),
                                                     ("gamma", 0.999))
"""The adherence reward with the shield: its overrides of the fast preset. It pays only at the
end of a whole adherent episode, hundreds of steps away in a random one; a stronger entropy
bonus keeps the policy exploring until the first are found, and a longer horizon carries
their reward back to the steps that led there (docs/experiments.md)."""
SAFE_ADHERENCE_POTENTIAL: tuple[tuple[str, Any], ...] = (
    ("shield", True), ("gamma", 0.999), ("potential", 1.0), ("entropy", 0.02),
    ("anneal_entropy", True), ("num_envs", 64), ("minibatch_size", 256), ("lr", 2e-3),
    ("anneal_lr", False))
"""The adherence reward with the shield and potential-based shaping from the monitor (weight
1, at most the reward for finishing, so that leaving still pays): its overrides of the fast
preset. The shaping pays each step into a fulfilled norm and keeps the adherence reward's
optimal policies, so the policy no longer needs a strong entropy bonus to find the end; a
weaker one, annealed, lets it sharpen, and 64 envs, minibatches of 256 and a higher learning
rate, held, give more and larger gradient steps per sample (notes/shield-adherence.md)."""
_SAFE = Finding("not in the paper", None)


def _safe(name: str, label: str, reward: Reward, **config: Any) -> Training:
    return _store(name, "safe", label, "abstract", reward, _SAFE, institution="store",
                  steps=SAFE_STEPS, preset="fast", config=tuple(config.items()),
                  shielded_evaluation=True)


SAFE_SETTINGS: tuple[Training, ...] = (
    _safe("safe-baseline", "restart_after_violation, no shield (baseline)",
          "restart_after_violation"),
    _safe("shield-restart", "restart_after_violation + shield", "restart_after_violation",
          shield=True),
    _safe("shield-adherence", "adherence + shield", "adherence", **dict(SAFE_ADHERENCE_SHIELD)),
    _safe("shield-adherence-potential", "adherence + shield + potential", "adherence",
          **dict(SAFE_ADHERENCE_POTENTIAL)),
    _safe("lagrangian-adherence", f"adherence + PPO-Lagrangian (cost limit {SAFE_COST_LIMIT})",
          "adherence", cost_limit=(SAFE_COST_LIMIT,)),
)
SAFE = Experiment(
    "safe", "Beyond the paper: norms that prevent violations",
    tuple(s.name for s in SAFE_SETTINGS), tuple(s.name for s in SAFE_SETTINGS),
    "13-item store with the 5-norm institution, abstract view, fast preset, 1M steps per trial: "
    "the one-step shield (masked PPO) with shaping B and with the adherence reward, the "
    "adherence reward under PPO-Lagrangian, against shaping B without either.",
    "not in the paper; it asks how many violations learning the task costs")
SETTINGS += SAFE_SETTINGS
EXPERIMENTS += (SAFE,)

BY_NAME: dict[str, Setting] = {s.name: s for s in SETTINGS}
EXPERIMENT_BY_NAME: dict[str, Experiment] = {e.name: e for e in EXPERIMENTS}


def closure(names: list[str] | tuple[str, ...]) -> list[Setting]:
    """The settings named (experiments or settings) plus the ones they depend on, in the
    table's order (which puts every source before what uses it)."""
    wanted: set[str] = set()
    stack = []
    for name in names:
        if name == "all":
            stack += [s.name for s in SETTINGS]
        elif name in EXPERIMENT_BY_NAME:
            stack += list(EXPERIMENT_BY_NAME[name].settings)
        elif name in BY_NAME:
            stack.append(name)
        else:
            choices = ["all", *EXPERIMENT_BY_NAME, *BY_NAME]
            raise NormrlError(f"unknown experiment or setting '{name}'; expected one of "
                              f"{', '.join(choices)}")
    while stack:
        name = stack.pop()
        if name not in wanted:
            wanted.add(name)
            stack += list(BY_NAME[name].sources)
    return [s for s in SETTINGS if s.name in wanted]

"""The edge cases of docs/semantics.md §4, by name; every case runs on both evaluators."""

from __future__ import annotations

from helpers import DOMAIN, GROUNDING, finality, institution, states, step

from normrl import Domain, Grounding
from normrl.semantics.timeline import Timeline
from normrl.setting import Setting
from normrl.verification import verify

PICK = ("robby", "pick")
PAY = ("robby", "transfer")
IDLE = step(("robby", "move"))
BEFORE = "before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))"


def test_before_simultaneous_first_activations_violate():
    assert states([BEFORE], [IDLE, step(PICK, PAY)]) == ["nv"]


def test_before_second_triple_first_violates():
    assert states([BEFORE], [step(PAY), step(PICK)]) == ["vv"]


def test_before_pick_pay_pick_again_violates_after_fulfilment():
    assert states([BEFORE], [step(PICK), step(PAY), IDLE, step(PICK)]) == ["nffv"]
    assert finality([BEFORE], [step(PICK), step(PAY), IDLE, step(PICK)]) == ["---y"]


def test_before_first_only_is_neutral():
    assert states([BEFORE], [step(PICK), IDLE, IDLE]) == ["nnn"]


def test_activation_at_step_zero_and_at_the_last_step():
    frames = [step(PICK, used=[("robby", "pick", "battery")]), IDLE, IDLE,
              step(PAY, at=[("robby", "register")])]
    assert states(["mustUse(Buyer, GetGoods, Goods)", "mustAt(Buyer, Pay, PayPlace)", BEFORE],
                  frames) == ["ffff", "nnnf", "nnnf"]


def test_must_with_finalise_turns_neutral_into_violated():
    inst = institution("must(Buyer, Exit, ExitPlace)", "must(Buyer, GetGoods, Goods)")
    setting = Setting(inst, DOMAIN, Grounding.from_dict(GROUNDING))
    timeline = Timeline.from_frames(DOMAIN, [step(PICK), IDLE])
    open_world = verify(setting, timeline)
    closed_world = verify(setting, timeline, finalise=True)
    assert [n.state for n in open_world.norms] == ["n", "f"]
    assert [n.state for n in closed_world.norms] == ["v", "f"]
    assert closed_world.norms[0].changes == [(0, "n"), (1, "v")]
    assert closed_world.norms[0].final and closed_world.norms[1].final  # must's f is final
    assert not open_world.adheres and not closed_world.adheres


def test_must_use_wrong_pick_after_a_right_one_violates():
    frames = [step(PICK, used=[("robby", "pick", "battery")]), IDLE,
              step(PICK, used=[("robby", "pick", "drill")])]
    assert states(["mustUse(Buyer, GetGoods, Goods)"], frames) == ["ffv"]
    assert finality(["mustUse(Buyer, GetGoods, Goods)"], frames) == ["--y"]


def test_must_use_pick_of_nothing_is_a_violation():
    assert states(["mustUse(Buyer, GetGoods, Goods)"], [step(PICK)]) == ["v"]


def test_several_agents_fulfil_only_when_the_last_one_does():
    buyers = {"Buyer": ["robby", "bobby"]}
    frames = [step(PICK, used=[("robby", "pick", "battery")]), IDLE,
              step(("bobby", "pick"), used=[("bobby", "pick", "battery")])]
    assert states(["mustUse(Buyer, GetGoods, Goods)"], frames, roles=buyers) == ["nnf"]
    assert states(["must(Buyer, GetGoods, Goods)"], frames, roles=buyers) == ["nnf"]


def test_several_agents_violate_when_any_one_does():
    buyers = {"Buyer": ["robby", "bobby"]}
    frames = [step(PICK, used=[("robby", "pick", "battery")]),
              step(("bobby", "pick"), used=[("bobby", "pick", "drill")])]
    assert states(["mustUse(Buyer, GetGoods, Goods)"], frames, roles=buyers) == ["nv"]
    assert states(["mustNot(Buyer, Exit, ExitPlace)"], [IDLE, step(("bobby", "open_door"))],
                  roles=buyers) == ["fv"]


def test_before_several_behaviors_every_pair_must_be_ordered():
    # GetGoods grounds pick and grab: paying after a pick alone leaves grab unordered
    acts = {"GetGoods": ["pick", "grab"]}
    assert states([BEFORE], [step(PICK), step(PAY)], acts=acts) == ["nv"]
    assert states([BEFORE], [step(PICK), step(("robby", "grab")), step(PAY)], acts=acts) == ["nnf"]


def test_equals_equal_for_a_while_then_off_by_one_step():
    norm = "equals((Buyer, Pay, PayPlace), (Seller, Receive, PayPlace))"
    accept = ("kobby", "accept")
    frames = [IDLE, step(PAY, accept), IDLE, step(PAY), step(accept)]
    assert states([norm], frames) == ["nffvv"]


def test_at_and_use_are_presumptively_fulfilled():
    frames = [IDLE, step(PAY, at=[("robby", "door")])]
    assert states(["at(Buyer, Pay, PayPlace)", "use(Buyer, Pay, PayPlace)"], frames) == ["fv", "fv"]
    assert finality(["at(Buyer, Pay, PayPlace)"], frames) == ["-y"]


def test_must_at_paying_elsewhere_stays_neutral():
    frames = [step(PAY, at=[("robby", "door")]), step(PAY, at=[("robby", "register")])]
    assert states(["mustAt(Buyer, Pay, PayPlace)"], frames) == ["nf"]


def test_role_in_third_place_stands_for_its_agents():
    domain = Domain("pair", ("robby", "kobby"), ("transfer",), ("robby", "kobby", "register"),
                    {"robby": frozenset({"transfer"}), "kobby": frozenset({"transfer"})})
    inst = institution("use(Buyer, Pay, Seller)")
    grounding = Grounding.from_dict({"roles": {"Buyer": ["robby"], "Seller": ["kobby"]},
                                     "acts": {"Pay": ["transfer"]}})
    masks = grounding.masks(inst, domain)
    assert masks.target[inst.target_index("Seller")].tolist() == [False, True, False]


def test_must_not_ignores_its_art_must_not_use_reads_it():
    """"Never get the goods" vs "never get the goods using the battery": a pick of the drill,
    or of nothing, violates mustNot but not mustNotUse."""
    norms = ["mustNot(Buyer, GetGoods, Goods)", "mustNotUse(Buyer, GetGoods, Goods)"]
    frames = [IDLE, step(PICK), step(PICK, used=[("robby", "pick", "drill")]),
              step(PICK, used=[("robby", "pick", "battery")])]
    assert states(norms, frames) == ["fvvv", "fffv"]
    assert finality(norms, frames) == ["-yyy", "---y"]

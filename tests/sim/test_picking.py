"""Pick simulation with known answers: a holed block placed flat on the bin floor, picked
at places whose outcome follows from its design (scenes.solids.holed_block: box x -30..30,
y -20..20, z 0..24 mm; the step removes x 5..30 above z 12; a hole of radius 7 at x -12.5)."""

import dataclasses
import math

import numpy as np
import pytest

from scenes.grasps import DEFAULT_GRIPPER, Pick
from scenes.recipe import BinSpec, PartCount, SceneRecipe
from scenes.transforms import invert_transform, make_transform
from sim.drop import Instance, build_world
from sim.picking import simulate_pick

RECIPE = SceneRecipe(parts=(PartCount("holed_block", 1),), bin=BinSpec(inner_size=(0.3, 0.2, 0.1)))
DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def block():
    from scenes.library import load_part

    return load_part("holed_block")


def _flat(block, x=0.0, y=0.0, z=0.0):
    """``T_world_obj`` with the design frame's origin at world (x, y, z), axes aligned."""
    return make_transform(np.eye(3), (x, y, z)) @ block.T_source_obj


def _design(block, T_world_obj, mm):
    """World point of a design-frame point given in millimetres."""
    T = T_world_obj @ invert_transform(block.T_source_obj)
    return T[:3, :3] @ (np.asarray(mm, dtype=np.float64) / 1000) + T[:3, 3]


def _pick(block, instances, pick, gripper=DEFAULT_GRIPPER):
    physics, bodies = build_world(RECIPE, instances, {"holed_block": block})
    try:
        before = physics.poses(bodies)
        outcome = simulate_pick(physics, bodies, pick, gripper)
        remaining = [b for i, b in enumerate(bodies) if not (outcome.success and i == outcome.target)]
        after = physics.poses(remaining)
    finally:
        physics.close()
    return outcome, before, after


def test_suction_on_the_low_top_picks_the_block(block):
    T = _flat(block)
    pick = Pick("suction", _design(block, T, (17.5, 0, 12)), DOWN)
    outcome, _, after = _pick(block, [Instance(0, "holed_block", T)], pick)
    assert outcome.success and outcome.reason == "picked" and outcome.target == 0
    assert outcome.rise >= DEFAULT_GRIPPER.success_lift
    assert len(after) == 0  # the picked part left the world
    # approach from 0.3 m at 0.3 m/s, the cup's 0.1 s, lift 0.15 m at 0.3 m/s, hold 1 s
    assert outcome.cycle_time == pytest.approx(1.0 + 0.1 + 0.5 + 1.0, abs=0.02)


def test_suction_half_over_the_hole_does_not_seal(block):
    T = _flat(block)
    pick = Pick("suction", _design(block, T, (-12.5 + 7 + 1, 0, 24)), DOWN)  # centre 1 mm beyond the hole's edge
    outcome, before, after = _pick(block, [Instance(0, "holed_block", T)], pick)
    assert (outcome.success, outcome.reason, outcome.target) == (False, "no_seal", 0)
    np.testing.assert_allclose(after, before, atol=1e-9)  # nothing was touched


def test_suction_over_empty_floor_finds_nothing(block):
    pick = Pick("suction", np.array([0.1, 0.06, 0.0]), DOWN)
    outcome, _, _ = _pick(block, [Instance(0, "holed_block", _flat(block))], pick)
    assert (outcome.success, outcome.reason, outcome.target) == (False, "nothing_there", -1)


def test_a_tool_coming_in_through_the_wall_collides(block):
    T = _flat(block, x=0.12)
    tilt = math.radians(45)
    approach = np.array([-math.sin(tilt), 0.0, -math.cos(tilt)])  # travelling towards -x: it starts beyond the +x wall
    pick = Pick("suction", _design(block, T, (17.5, 0, 12)), approach)
    outcome, _, _ = _pick(block, [Instance(0, "holed_block", T)], pick)
    assert (outcome.success, outcome.reason) == (False, "collision")


@pytest.mark.parametrize("kind", ["suction", "parallel_jaw"])
def test_a_hold_at_rest_ends_early_with_the_outcome_of_the_whole_hold(block, monkeypatch, kind):
    """Held at rest, the world stays at rest: the hold ends once the settle hold time has passed
    at rest (far fewer steps), with the rise and cycle time of the whole second's hold; so does
    the jaws' close (0.3 s, 72 steps) once the fingers have stalled on the part."""
    import sim.physics
    import sim.picking
    import sim.still

    T = _flat(block)
    if kind == "suction":
        pick = Pick("suction", _design(block, T, (17.5, 0, 12)), DOWN)
    else:
        pick = Pick("parallel_jaw", _design(block, T, (-25, 0, 12)), DOWN, yaw=math.pi / 2, width=0.052)
    counted, lift = sim.physics.Physics.step, sim.picking._lift

    def runs(calm):
        steps = {"all": 0, "before the lift": 0}

        def step(self, n=1):
            steps["all"] += n
            counted(self, n)

        def lifted(*args, **kwargs):
            steps["before the lift"] = steps["all"]
            return lift(*args, **kwargs)

        with monkeypatch.context() as m:
            m.setattr(sim.physics.Physics, "step", step)
            m.setattr(sim.picking, "_lift", lifted)
            if not calm:
                m.setattr(sim.still.StillPile, "calm", property(lambda self: 0))
            outcome, _, _ = _pick(block, [Instance(0, "holed_block", T)], pick)
        return outcome, steps

    (early, n_early), (whole, n_whole) = runs(True), runs(False)
    assert early.success and whole.success
    assert early.cycle_time == whole.cycle_time
    creep = 1e-3 if kind == "parallel_jaw" else 1e-4  # a part in the fingers creeps (0.3 mm over the hold)
    assert early.rise == pytest.approx(whole.rise, abs=creep)
    hold = int(round(DEFAULT_GRIPPER.hold_time * 240))
    held_early, held_whole = (n["all"] - n["before the lift"] for n in (n_early, n_whole))
    assert held_whole - held_early > hold * 0.7  # the hold of 240 steps ended within 0.3 s
    if kind == "parallel_jaw":  # the close of 72 steps ended at least 20 early
        assert n_whole["before the lift"] - n_early["before the lift"] >= 20


def test_a_weak_vacuum_lets_the_block_slip(block):
    T = _flat(block)
    weak = dataclasses.replace(DEFAULT_GRIPPER, suction_force=0.2)  # the block weighs 1.1 N
    pick = Pick("suction", _design(block, T, (17.5, 0, 12)), DOWN)
    outcome, _, after = _pick(block, [Instance(0, "holed_block", T)], pick, weak)
    assert (outcome.success, outcome.reason, outcome.target) == (False, "slipped", 0)
    assert after[0][2, 3] == pytest.approx(T[2, 3], abs=0.005)  # it fell back to the floor


def test_jaws_across_the_block_pick_it(block):
    T = _flat(block)
    # closing along y across the 40 mm width, at mid-height of the solid end (x -25 mm)
    pick = Pick("parallel_jaw", _design(block, T, (-25, 0, 12)), DOWN, yaw=math.pi / 2, width=0.052)
    assert abs(pick.closing_axis() @ [0, 1, 0]) == pytest.approx(1.0)
    outcome, _, after = _pick(block, [Instance(0, "holed_block", T)], pick)
    assert outcome.success and outcome.reason == "picked" and outcome.target == 0
    assert len(after) == 0


def test_jaws_on_a_tilted_approach_hold_the_block_centred(block):
    # the approach tilted 15 deg about world x: the closing axis, across the block's 40 mm width,
    # climbs 15 deg too, so gravity pulls the fingers and the block along it. The linkage bears
    # that; without it the pair and the block slid down the axis as one and the block fell short.
    a = math.radians(15.0)
    approach = np.array([0.0, math.sin(a), -math.cos(a)])
    T = _flat(block)
    pick = Pick("parallel_jaw", _design(block, T, (-25, 0, 18)), approach, yaw=math.pi / 2, width=0.052)
    assert abs(pick.closing_axis()[2]) == pytest.approx(math.sin(a))
    outcome, _, after = _pick(block, [Instance(0, "holed_block", T)], pick)
    assert (outcome.success, outcome.reason, outcome.target) == (True, "picked", 0)
    assert outcome.rise >= DEFAULT_GRIPPER.lift_height - 0.005  # held where the fingers closed on it


def test_jaws_closing_on_nothing(block):
    pick = Pick("parallel_jaw", np.array([0.1, 0.06, 0.015]), DOWN, yaw=0.0, width=0.05)
    outcome, _, _ = _pick(block, [Instance(0, "holed_block", _flat(block))], pick)
    assert (outcome.success, outcome.reason) == (False, "nothing_there")


def test_a_block_resting_on_the_picked_one_is_lifted_too(block):
    low = _flat(block)
    high = _flat(block, x=-0.017, z=0.0241)  # on the high top, its step over the low one's
    pick = Pick("parallel_jaw", _design(block, low, (-25, 0, 12)), DOWN, yaw=math.pi / 2, width=0.052)
    outcome, _, after = _pick(block, [Instance(0, "holed_block", low), Instance(1, "holed_block", high)], pick)
    assert (outcome.success, outcome.reason, outcome.target, outcome.lifted) == (False, "lifted_two", 0, (1,))
    assert len(after) == 2  # both back in the world, let go


def test_the_same_snapshot_and_pick_give_the_same_outcome(block):
    rng = np.random.default_rng(4)
    instances = [Instance(0, "holed_block", _flat(block)), Instance(1, "holed_block", _flat(block, x=-0.08, y=0.05))]
    pick = Pick("parallel_jaw", _design(block, instances[0].T_world_obj, (-25, 0, 12)), DOWN, yaw=math.pi / 2 + 0.1,
                width=0.052 + rng.uniform(0, 0.01))
    first, second = _pick(block, instances, pick), _pick(block, instances, pick)
    assert first[0] == second[0]
    assert np.array_equal(first[2], second[2])


def test_the_pile_is_dynamic_and_collides_again_after_a_pick_that_held_it_still(block):
    """The block left in the bin after the other is picked has its mass back and is hit by a ray
    again (a part held still meets the dynamic bodies only), and the pick held it still on the way."""
    import sim.still as still

    instances = [Instance(0, "holed_block", _flat(block)), Instance(1, "holed_block", _flat(block, x=-0.09, y=0.05))]
    seen = []
    update = still.StillPile.update

    def spy(self):
        update(self)
        seen.append(self.still)

    physics, bodies = build_world(RECIPE, instances, {"holed_block": block})
    try:
        p, cid = physics.engine, physics.client_id
        mass, _, inertia = p.getDynamicsInfo(bodies[1], -1, physicsClientId=cid)[:3]
        still.StillPile.update = spy
        pick = Pick("suction", _design(block, instances[0].T_world_obj, (17.5, 0, 12)), DOWN)
        outcome = simulate_pick(physics, bodies, pick)
        assert outcome.success and [bodies[1]] in seen
        assert p.getDynamicsInfo(bodies[1], -1, physicsClientId=cid)[0] == mass
        assert p.getDynamicsInfo(bodies[1], -1, physicsClientId=cid)[2] == inertia
        top = _design(block, instances[1].T_world_obj, (-25, 10, 30))
        hit = p.rayTest(top.tolist(), (top - [0, 0, 0.1]).tolist(), collisionFilterMask=1, physicsClientId=cid)
        assert hit[0][0] == bodies[1]
    finally:
        still.StillPile.update = update
        physics.close()

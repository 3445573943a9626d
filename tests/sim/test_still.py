"""sim.still.StillPile with known answers: holed blocks (scenes.solids.holed_block: 60 x 40 x
24 mm) stacked and dropped in a bin, and the picks it serves against worlds that hold
nothing still."""

import numpy as np
import pytest

from scenes.grasps import Pick
from scenes.recipe import BinSpec, PartCount, SceneRecipe
from scenes.transforms import make_transform
from sim.drop import Instance, build_world
from sim.physics import Physics
from sim.picking import simulate_pick
from sim.still import StillPile

RECIPE = SceneRecipe(parts=(PartCount("holed_block", 2),), bin=BinSpec(inner_size=(0.3, 0.2, 0.1)))
HEIGHT = 0.024  # m, the block's full height


@pytest.fixture(scope="module")
def block():
    from scenes.library import load_part

    return load_part("holed_block")


def _flat(block, x=0.0, y=0.0, z=0.0):
    return make_transform(np.eye(3), (x, y, z)) @ block.T_source_obj


def _world(block, *zs):
    return build_world(RECIPE, [Instance(i, "holed_block", _flat(block, z=z)) for i, z in enumerate(zs)],
                       {"holed_block": block})


def test_a_block_dropped_on_a_still_one_lands_on_it_and_the_still_one_waited_for_it(block):
    """A block dropped from 15 cm (the lift's height) over a resting one held still: the resting
    one gets its mass back before the falling one reaches it (checks skipped while the fall is
    far off included), lands where it would with nothing held still, and had not moved."""
    falls = {}
    for hold in (True, False):
        physics, (low, high) = _world(block, 0.0, HEIGHT + 0.15)
        try:
            p, cid = physics.engine, physics.client_id
            still = StillPile(physics, [low], [high]) if hold else None
            if hold:
                still.start()
                still.step()  # at rest after the first step: held still at once
                assert still.still == [low]
            else:
                physics.step()
            resting, gaps, given_back = physics.pose(low), [], False
            for _ in range(239):
                if hold:
                    still.step()  # the step the block was given back included
                    if not given_back:
                        gap = p.getAABB(high, physicsClientId=cid)[0][2] - p.getAABB(low, physicsClientId=cid)[1][2]
                        gaps.append(gap)
                        assert np.array_equal(physics.pose(low), resting)
                    given_back = given_back or still.still == []
                else:
                    physics.step()
            falls[hold] = physics.pose(high)
        finally:
            physics.close()
        if hold:
            assert given_back and len(gaps) > 20
            assert min(gaps) > 0.0  # given back before the falling block reached it
    assert falls[True][2, 3] == pytest.approx(_flat(block, z=HEIGHT)[2, 3], abs=0.001)  # on the low block's top
    np.testing.assert_allclose(falls[True][:3, 3], falls[False][:3, 3], atol=0.003)  # an impact: mm apart


def test_a_block_resting_on_a_still_one_stays_up_and_is_held_still_in_turn(block):
    """The top block of a stack, dynamic and at rest on a bottom block held still, does not sink
    through it; after the settle hold time at rest, with nothing moving near, it is held still
    too."""
    physics, (low, high) = _world(block, 0.0, HEIGHT)
    try:
        still = StillPile(physics, [low, high], [])
        still.hold(low)
        start = physics.pose(high)
        steps = int(round(physics.settings.settle_hold_time / physics.settings.timestep))
        still.step(steps - 1)
        assert still.still == [low]
        still.step(2)
        assert still.still == sorted([low, high])
        np.testing.assert_allclose(physics.pose(high)[:3, 3], start[:3, 3], atol=2e-4)
    finally:
        physics.close()


def test_a_block_placed_in_the_air_falls_and_is_held_still_once_at_rest(block):
    """A pose snapshot need not be settled: a block placed 2 cm over the floor touches nothing
    after the first step, so it stays dynamic and falls; at rest on the floor it is held still."""
    physics, (low,) = _world(block, 0.02)
    try:
        still = StillPile(physics, [low], [])
        still.start()
        still.step()
        assert still.still == []
        still.step(120)
        assert still.still == [low]
        assert physics.pose(low)[2, 3] == pytest.approx(_flat(block)[2, 3], abs=5e-4)
    finally:
        physics.close()


def test_calm_counts_the_steps_the_whole_world_has_been_at_rest(block):
    """A block placed 2 cm over the floor: not calm while it falls and bounces; once it rests,
    calm counts every step up; a mover set moving makes it 0 again."""
    physics, (low,) = _world(block, 0.02)
    try:
        still = StillPile(physics, [low], [])
        still.start()
        counts = []
        for _ in range(200):
            still.step()
            counts.append(still.calm)
        falling = int(np.argmax(np.array(counts) > 0))  # the first calm step
        assert falling > 10 and counts[:falling] == [0] * falling  # 2 cm take 64 ms (15 steps)
        assert counts[falling:] == list(range(1, 201 - falling))
        p, cid = physics.engine, physics.client_id
        ball = p.createMultiBody(baseMass=0.1, baseCollisionShapeIndex=p.createCollisionShape(
            p.GEOM_SPHERE, radius=0.005, physicsClientId=cid), basePosition=[0.1, 0.05, 0.05], physicsClientId=cid)
        still.add_mover(ball)
        assert still.still == [low]
        falls = []
        for _ in range(6):  # the checks skipped while it falls far from the block included
            still.step()
            falls.append(still.calm)
        assert falls == [0] * 6
    finally:
        physics.close()


def test_calm_counts_on_while_only_resting_movers_are_checked(block):
    """A mover at rest on the floor far from a block held still: the checks are skipped (only
    the movers are dynamic, far from every still box), and calm still counts every step."""
    physics, (low,) = _world(block, 0.0)
    try:
        p, cid = physics.engine, physics.client_id
        ball = p.createMultiBody(baseMass=0.1, baseCollisionShapeIndex=p.createCollisionShape(
            p.GEOM_SPHERE, radius=0.005, physicsClientId=cid), basePosition=[0.12, 0.08, 0.005], physicsClientId=cid)
        for _ in range(60):  # the ball comes to rest on the floor first
            physics.step()
        still = StillPile(physics, [low], [ball])
        still.hold(low)
        counts = []
        for _ in range(40):
            still.step()
            counts.append(still.calm)
        assert counts == list(range(1, 41))
    finally:
        physics.close()


def test_restore_gives_back_mass_inertia_and_collisions(block):
    physics, (low, high) = _world(block, 0.0, HEIGHT)
    try:
        p, cid = physics.engine, physics.client_id
        before = [p.getDynamicsInfo(b, -1, physicsClientId=cid)[:3] for b in (low, high)]
        still = StillPile(physics, [low, high], [])
        still.start()
        still.step()
        assert still.still == sorted([low, high])
        assert p.getDynamicsInfo(low, -1, physicsClientId=cid)[0] == 0.0
        ray = dict(collisionFilterMask=1, physicsClientId=cid)  # a dynamic body's group: misses a still part
        assert p.rayTest([0.0, 0.0, 0.2], [0.0, 0.0, -0.1], **ray)[0][0] != high
        still.restore()
        assert still.still == []
        assert [p.getDynamicsInfo(b, -1, physicsClientId=cid)[:3] for b in (low, high)] == before
        assert p.rayTest([0.0, 0.0, 0.2], [0.0, 0.0, -0.1], **ray)[0][0] == high
        for b in (low, high):  # awake, the stack stands on its own again (the floor holds the low block)
            p.changeDynamics(b, -1, activationState=p.ACTIVATION_STATE_WAKE_UP, physicsClientId=cid)
        for _ in range(120):
            physics.step()
        assert physics.pose(high)[2, 3] == pytest.approx(_flat(block, z=HEIGHT)[2, 3], abs=2e-4)
    finally:
        physics.close()


def test_a_block_resting_on_a_mover_falls_when_the_mover_leaves(block):
    """A block lying on a plate the tool holds up (a mover at rest, as a held part during the
    hold) is held still; when the plate leaves the world (a successful pick), the block gets its
    mass back and falls to the floor instead of floating where it was."""
    physics, (high,) = _world(block, 0.05 + 0.005)
    try:
        p, cid = physics.engine, physics.client_id
        plate = p.createMultiBody(baseMass=0.1, basePosition=[0, 0, 0.05 - 0.005], physicsClientId=cid,
                                  baseCollisionShapeIndex=p.createCollisionShape(
                                      p.GEOM_BOX, halfExtents=[0.04, 0.03, 0.005], physicsClientId=cid))
        p.createConstraint(plate, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, 0.05 - 0.005],
                           physicsClientId=cid)
        still = StillPile(physics, [high], [plate])
        still.start()
        still.step(60)
        assert still.still == [high]
        still.remove(plate)
        p.removeBody(plate, physicsClientId=cid)
        assert still.still == []
        still.step(240)
        assert physics.pose(high)[2, 3] == pytest.approx(_flat(block)[2, 3], abs=0.002)  # on the floor
    finally:
        physics.close()


def test_a_reused_client_builds_the_same_world_as_a_new_one(block):
    """PilePhysics.pick empties one client before each pick: the same snapshot and pick give the
    same outcome and poses, bit for bit, as on a new client, after another pick on it."""
    from sim.pile import PilePhysics

    instances = (Instance(0, "holed_block", _flat(block)), Instance(1, "holed_block", _flat(block, x=-0.09, y=0.05)))
    from sim.pile import Snapshot

    snapshot = Snapshot(instances, (0, 1))
    pile = PilePhysics(RECIPE, {"holed_block": block})
    design = instances[0].T_world_obj @ np.linalg.inv(block.T_source_obj)
    pick = Pick("suction", design[:3, :3] @ [0.0175, 0.0, 0.012] + design[:3, 3], np.array([0.0, 0.0, -1.0]))
    second = instances[1].T_world_obj @ np.linalg.inv(block.T_source_obj)
    other = Pick("suction", second[:3, :3] @ [0.0175, 0.0, 0.012] + second[:3, 3], np.array([0.0, 0.0, -1.0]))
    try:
        assert pile.pick(snapshot, other)[0].success
        outcome, after, _ = pile.pick(snapshot, pick)
        physics, bodies = build_world(RECIPE, instances, {"holed_block": block})
        try:
            fresh = simulate_pick(physics, bodies, pick)
            left = physics.poses([bodies[1]])
        finally:
            physics.close()
        assert outcome.success and outcome == fresh
        assert np.array_equal(after.instances[0].T_world_obj, left[0])
    finally:
        pile.close()
        pile.close()


def test_build_world_refuses_a_client_of_other_settings(block):
    import dataclasses

    physics = Physics(dataclasses.replace(RECIPE.physics, timestep=1 / 480))
    try:
        with pytest.raises(ValueError, match="build_world: the physics client has settings .*expected the recipe's"):
            build_world(RECIPE, [], {"holed_block": block}, physics=physics)
    finally:
        physics.close()

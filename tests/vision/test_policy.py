"""The vision policy end to end: one holed block lying on its largest face in the tray, seen by
the sensor, recognised with its tree and picked by suction at a planned grasp."""

import gymnasium as gym
import numpy as np
import pytest

from scenes.errors import InputError
from scenes.recipe import RigSpec, SceneRecipe
from scenes.transforms import axis_angle_matrix, make_transform
from sim.registration import register
from sim.rig import Quality
from tree.apparent import Sensor
from tree.compile import compile_tree
from vision.policy import VisionPolicy

register()  # the env ids, as `import binpick` does

TRAY = {"version": 1, "parts": [{"part": "holed_block", "count": 1}], "seed": 7,
        "bin": {"inner_size": [0.3, 0.2, 0.08]}}
QUALITY = Quality("test", 640, 480, 16, 3)


@pytest.fixture(scope="module")
def env():
    return gym.make("binpick/BinPick-v0", recipe=SceneRecipe.from_dict(TRAY), quality=QUALITY)


@pytest.fixture(scope="module")
def trees(env):
    part = env.unwrapped.parts["holed_block"]
    return {"holed_block": compile_tree(part, Sensor.from_rig(RigSpec(), QUALITY), samples=8)}


@pytest.mark.slow
def test_the_vision_policy_picks_a_lone_block_at_its_recognised_pose(env, trees):
    part = env.unwrapped.parts["holed_block"]
    R = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), 0.4)
    T = make_transform(R, [0.01, -0.005, -(np.asarray(part.mesh.vertices) @ R.T)[:, 2].min()])
    obs, info = env.reset(seed=0, options={"poses": T[None]})
    policy = VisionPolicy(env, trees=trees)
    action = policy(obs, info)
    last = policy.last
    assert last["planned"] and last["detections"] == 1
    assert last["source"] == "model"  # a grasp on the recognised pose that the maps bear out
    assert np.linalg.norm(last["target"]["T_world_obj"][:3, 3] - T[:3, 3]) < 0.003
    obs, reward, terminated, truncated, info = env.step(action)
    assert (reward, terminated, info["reason"], info["picked"]) == (1.0, True, "picked", 0)


def test_the_vision_policy_needs_images():
    env = gym.make("binpick/BinPick-v0", part="holed_block", count=1, obs_mode="state")
    with pytest.raises(InputError, match=r"the env's obs_mode is 'state'; expected 'images'"):
        VisionPolicy(env, trees={})


def test_the_vision_policy_needs_a_tree_per_part(env):
    with pytest.raises(InputError, match=r"no tree for part 'holed_block'"):
        VisionPolicy(env, trees={})


@pytest.mark.slow
def test_a_pick_from_the_maps_alone_lands_on_the_lone_block_not_the_bin(env):
    """vision.policy.region_picks: without a model, the highest region that is not the bin and
    has room for the cup; on the block lying flat that is its high top (design z 24 mm), a
    cup's radius inside the top's edges, taken about straight down; the pick succeeds. And
    vision.policy.confirmed on grasps of the true pose, moved or tilted, and on the floor."""
    from scenes.grasps import DEFAULT_GRIPPER
    from scenes.transforms import invert_transform
    from vision.policy import region_pick, region_picks

    u = env.unwrapped
    part, T, cameras, maps = _seen_alone(env, "holed_block")
    picks = region_picks(maps, cameras[0], "suction", u.recipe.bin, part_height=float(np.min(part.mesh.extents)))
    assert picks
    design = part.T_source_obj @ invert_transform(T)
    x, y, z = (design[:3, :3] @ picks[0].point + design[:3, 3]) * 1000
    assert z == pytest.approx(24.0, abs=2.0)  # the high top (x -30..5, y -20..20, the hole r 7 at x -12.5)
    r = 1000 * DEFAULT_GRIPPER.cup_radius
    assert -30 + r - 2 <= x <= 5 - r + 2 and abs(y) <= 20 - r + 2
    assert np.hypot(x + 12.5, y) >= 7 + r - 2
    assert picks[0].approach[2] < -np.cos(np.radians(10))
    # the maps bear out a grasp planned on the true pose, not one 10 mm off in height or tilted 30 deg
    from scenes.grasps import MeshRays, Pick, placed, plan
    from vision.policy import confirmed, face_room

    room = face_room(maps)
    grasp = plan(part, T, "suction", MeshRays(placed(part, T, hulls=False)), limit=1)[0]
    assert confirmed(grasp, maps, cameras[0], room)
    assert not confirmed(Pick("suction", grasp.point + [0, 0, 0.01], grasp.approach), maps, cameras[0], room)
    tilted = np.array([np.sin(np.radians(30)), 0.0, -np.cos(np.radians(30))])
    assert not confirmed(Pick("suction", grasp.point, tilted), maps, cameras[0], room)
    floor = np.array([-0.1, 0.07, 0.0])  # the bare floor: no region there, and stereo finds next to no depth
    assert not confirmed(Pick("suction", floor, grasp.approach), maps, cameras[0], room)
    action = region_pick(maps, cameras[0], u.coding, u.recipe.bin, part_height=float(np.min(part.mesh.extents)))
    obs, reward, terminated, truncated, info = env.step(action)
    assert (reward, info["reason"], info["picked"]) == (1.0, "picked", 0)


@pytest.mark.slow
def test_a_jaw_pick_from_the_maps_alone_closes_across_the_lone_pipe():
    """vision.policy.region_picks with the jaws: the highest region of a lone t_pipe lying in
    the tray is a strip of its tube; the jaws close across the tube (square to its axis, design
    x), opened to less than they can and more than the tube's 30 mm, on its axis (half the pipe's
    smallest extent, 15 mm, below the strip's top) or raised less than its tips reach past it;
    after it fails, it is passed over; the pick succeeds."""
    recipe = SceneRecipe.from_dict({**TRAY, "parts": [{"part": "t_pipe", "count": 1}]})
    env = gym.make("binpick/BinPickJaw-v0", recipe=recipe, quality=QUALITY)
    try:
        _jaw_pick_across_the_pipe(env)
    finally:
        env.close()


def _jaw_pick_across_the_pipe(env):
    from scenes.grasps import AVOID_RADIUS, JAW_MAX_OPENING
    from scenes.transforms import invert_transform
    from vision.policy import region_pick, region_picks

    u = env.unwrapped
    part, T, cameras, maps = _seen_alone(env, "t_pipe")
    height = float(np.min(part.mesh.extents))
    picks = region_picks(maps, cameras[0], "parallel_jaw", u.recipe.bin, part_height=height)
    assert picks
    design = part.T_source_obj @ invert_transform(T)
    assert abs((design[:3, :3] @ picks[0].closing_axis())[0]) < 0.2  # across the tube, not along it
    assert 0.030 < picks[0].width <= JAW_MAX_OPENING
    x, y, z = (design[:3, :3] @ picks[0].point + design[:3, 3]) * 1000
    # on the tube's axis (design y 0, z 0 with its 15 mm radius), or raised less than the tips' 8 mm past the
    # centre: the tips still below the axis (in shadow beside the tube the stereo depth reads 11-19 mm over the floor)
    assert abs(y) < 8 and abs(z) < 8
    action = region_pick(maps, cameras[0], u.coding, u.recipe.bin, part_height=height)
    # a failed pick is remembered by its action's point (sim.policies.FailureMemory): passed over after it
    failed = u.coding.decode(action).point
    again = region_picks(maps, cameras[0], "parallel_jaw", u.recipe.bin, part_height=height, avoid=[failed])
    assert all(np.linalg.norm(p.point - failed) > AVOID_RADIUS for p in again)
    obs, reward, terminated, truncated, info = env.step(action)
    assert (reward, info["reason"], info["picked"]) == (1.0, "picked", 0)


def test_a_jaw_pick_is_seen_free_only_where_its_fingers_meet_nothing_the_sensor_saw():
    """vision.policy.seen_free on a known depth map: a camera 0.85 m over the tray's floor,
    looking straight down, sees a box 30 mm tall at x 20..50 mm, |y| <= 30 mm. A pick closing
    along x 30 mm wide, its centre 15 mm up: free beside the box; its finger over the box's top
    meets it; raised so its tips (8 mm past the centre) clear the top, free; a finger past
    the bin's wall is not free, nor a tilted tip in the floor, nor a tilted way in that crosses
    the wall below the rim; off the binary map the tolerance is wider; where the sensor saw no
    depth, nothing is there to meet, but the floor is; the palm meets a post the fingers
    straddle."""
    from types import SimpleNamespace

    from scenes.grasps import Pick
    from scenes.recipe import BinSpec
    from vision.policy import SEEN_TOLERANCE, UNLIT_TOLERANCE, seen_free

    camera, maps, _ = _camera_over_a_box()
    depth = maps.depth
    v, u = np.mgrid[0:480, 0:640].astype(np.float64)
    tray = BinSpec(inner_size=(0.3, 0.2, 0.08))
    down = np.array([0.0, 0.0, -1.0])

    def pick(x, z, approach=down):
        return Pick("parallel_jaw", np.array([x, 0.0, z]), approach, 0.0, 0.03)

    assert pick(0.0, 0.015).closing_axis() @ [1.0, 0.0, 0.0] == pytest.approx(1.0)  # yaw 0 closes along x here
    assert seen_free(pick(-0.04, 0.015), maps, camera, tray)  # fingers at x -61..-19 mm and beside the box
    assert not seen_free(pick(0.0, 0.015), maps, camera, tray)  # the +x finger (15..21 mm) reaches into the box
    assert seen_free(pick(0.0, 0.03 + 0.008 + SEEN_TOLERANCE), maps, camera, tray)  # its tips just over the top
    assert seen_free(pick(0.0, 0.03 + 0.008 - SEEN_TOLERANCE / 2), maps, camera, tray)  # within the tolerance
    assert not seen_free(pick(0.0, 0.03 + 0.008 - 2 * SEEN_TOLERANCE), maps, camera, tray)
    assert not seen_free(pick(0.13, 0.015), maps, camera, tray)  # a finger at x 145..151 mm: the wall at 150
    tilted = np.array([np.sin(np.radians(40)), 0.0, -np.cos(np.radians(40))])
    assert seen_free(pick(-0.06, 0.03, tilted), maps, camera, tray)  # tilted 40 deg, its lower tip 10 mm up
    assert not seen_free(pick(-0.06, 0.015, tilted), maps, camera, tray)  # that tip 5 mm into the floor
    assert not seen_free(pick(-0.10, 0.03, tilted), maps, camera, tray)  # inside (x >= -138 mm); its way in
    # crosses the -x wall below the rim
    maps_without_depth = SimpleNamespace(depth=np.full((480, 640), np.nan), labels=maps.labels)
    assert seen_free(pick(0.0, 0.015), maps_without_depth, camera, tray)
    unlit = SimpleNamespace(depth=depth, labels=np.where(depth < 0.85, 0, 1))  # the box out of the binary map
    assert not seen_free(pick(0.0, 0.015), unlit, camera, tray)
    tips_in = 0.03 + 0.008 - (SEEN_TOLERANCE + UNLIT_TOLERANCE) / 2  # tips between the two tolerances into the top
    assert seen_free(pick(0.0, tips_in), unlit, camera, tray) and not seen_free(pick(0.0, tips_in), maps, camera, tray)
    assert not seen_free(pick(-0.04, 0.005), maps_without_depth, camera, tray)  # the tips 3 mm into the floor
    # a post 60 mm tall, |x| <= 10 mm, that fingers 40 mm apart straddle: the palm (42 mm behind the centre) meets it
    tall = 0.85 - 0.06
    x, y = (u - 319.5) * tall / 1000.0, -(v - 239.5) * tall / 1000.0
    post = SimpleNamespace(depth=np.where((np.abs(x) <= 0.01) & (np.abs(y) <= 0.03), tall, 0.85), labels=maps.labels)
    wide = Pick("parallel_jaw", np.array([0.0, 0.0, 0.01]), down, 0.0, 0.04)
    assert not seen_free(wide, post, camera, tray)
    assert seen_free(Pick("parallel_jaw", np.array([0.0, 0.0, 0.025]), down, 0.0, 0.04), post, camera, tray)


def _camera_over_a_box():
    """``(camera, maps, on_top)``: a camera 0.85 m over the tray's floor, looking straight down
    (f = 1000 px, 640 x 480), and the depth map it sees of a box 30 mm tall at x 20..50 mm,
    |y| <= 30 mm, every pixel on the binary map; ``on_top``: the box top's pixels."""
    from types import SimpleNamespace

    from sim.rig import Camera

    K = np.array([[1000.0, 0.0, 319.5], [0.0, 1000.0, 239.5], [0.0, 0.0, 1.0]])
    T = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 0.85], [0, 0, 0, 1.0]])
    v, u = np.mgrid[0:480, 0:640].astype(np.float64)
    top = 0.85 - 0.03  # the box's top, as depth
    x, y = (u - 319.5) * top / 1000.0, -(v - 239.5) * top / 1000.0
    on_top = (x >= 0.02) & (x <= 0.05) & (np.abs(y) <= 0.03)
    maps = SimpleNamespace(depth=np.where(on_top, top, 0.85), labels=np.ones(on_top.shape, dtype=np.int32))
    return Camera("top", 640, 480, K, T), maps, on_top


def test_the_part_to_be_grasped_hides_the_jaws_but_a_part_elsewhere_does_not():
    """seen_free's ``own`` over the box above (30 x 60 x 30 mm, x 20..50 mm): its silhouette
    (vision.world_model.silhouette) is its top's footprint in pixels; a pick whose +x finger
    (x 15..21 mm) reaches into the box's pixels is not free, unless the box is the part to be
    grasped (its own pixels are left out); the pixels of a part elsewhere (x -50..-20 mm) do not
    excuse the box's. The policy's check of a jaw grasp on a detection (VisionPolicy._borne_out)
    leaves out the detection's own pixels at its world pose, and keeps them per detection."""
    from types import SimpleNamespace

    import trimesh

    from scenes.grasps import Pick
    from scenes.recipe import BinSpec
    from vision.policy import seen_free
    from vision.world_model import silhouette

    camera, maps, on_top = _camera_over_a_box()
    box = trimesh.creation.box(extents=(0.03, 0.06, 0.03))
    at_box = make_transform(np.eye(3), [0.035, 0.0, 0.015])
    own = silhouette(box, at_box, camera) > 0
    assert own.shape == (480, 640)
    assert (own & on_top).sum() == on_top.sum()  # the top's pixels, and its sides' few seen past them
    assert own.sum() <= on_top.sum() + 2 * (on_top.sum(axis=0).max() + on_top.sum(axis=1).max())
    into = Pick("parallel_jaw", np.array([0.0, 0.0, 0.015]), np.array([0.0, 0.0, -1.0]), 0.0, 0.03)
    tray = BinSpec(inner_size=(0.3, 0.2, 0.08))
    assert not seen_free(into, maps, camera, tray)
    assert seen_free(into, maps, camera, tray, own=own)
    assert not seen_free(into, maps, camera, tray, own=np.zeros_like(own))
    elsewhere = make_transform(np.eye(3), [-0.035, 0.0, 0.015])
    assert not seen_free(into, maps, camera, tray, own=silhouette(box, elsewhere, camera) > 0)

    recipe = SceneRecipe.from_dict(TRAY)
    jaw_env = gym.make("binpick/BinPickJaw-v0", recipe=recipe, quality=QUALITY)
    try:
        policy = VisionPolicy(jaw_env, trees={"holed_block": None})  # no recognition here: no tree used
        policy._parts = {"box": SimpleNamespace(mesh=box)}
        found = [("box", elsewhere, 1.0, []), ("box", at_box, 1.0, [])]  # (part, T_world_obj, score, prisms)
        owns = {}
        assert not policy._borne_out(into, 0, found, maps, camera, None, owns)
        assert policy._borne_out(into, 1, found, maps, camera, None, owns)
        assert sorted(owns) == [0, 1] and np.array_equal(owns[1], own)
    finally:
        jaw_env.close()


def _seen_alone(env, name):
    """``(part, T_world_obj, cameras, maps)``: a lone ``name`` lying on the tray's floor, turned
    0.4 rad about z, as the env's sensor sees it after ``reset``."""
    from sim.task import observation_from_images
    from vision.maps import compute_maps

    u = env.unwrapped
    part = u.parts[name]
    R = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), 0.4)
    T = make_transform(R, [0.01, -0.005, -(np.asarray(part.mesh.vertices) @ R.T)[:, 2].min()])
    obs, info = env.reset(seed=0, options={"poses": T[None]})
    cameras, lights = observation_from_images(obs, u.recipe)
    return part, T, cameras, compute_maps(obs["images"], cameras, lights, u.recipe.bin)


def test_a_detection_whose_pick_failed_is_passed_over_until_a_pick_succeeds():
    """VisionPolicy keeps the target of a failed pick on a recognised pose: a detection putting
    the part in the same place (vision.recognize.same_place: 2 mm and 3 deg off) is passed over,
    one 3 cm away or a quarter turn off is not; no news keeps the memory, a failed pick from
    the maps alone (no target) adds nothing, and a success or a reset forgets."""
    recipe = SceneRecipe.from_dict(TRAY)
    env = gym.make("binpick/BinPick-v0", recipe=recipe, quality=QUALITY)
    try:
        policy = VisionPolicy(env, trees={"holed_block": None})  # no recognition here: no tree used

        def told(info):  # what __call__ does with a step's info before it plans
            policy._remember(policy._memory.update(info))

        T = make_transform(axis_angle_matrix(np.array([0.0, 0.0, 1.0]), 0.4), [0.02, -0.01, 0.012])
        near = make_transform(axis_angle_matrix(np.array([0.0, 0.0, 1.0]), 0.4 + np.radians(3)), [0.022, -0.01, 0.012])
        away = make_transform(T[:3, :3], [0.05, -0.01, 0.012])
        turned = make_transform(axis_angle_matrix(np.array([0.0, 0.0, 1.0]), 0.4 + np.pi / 2), T[:3, 3])
        target = {"part": "holed_block", "T_world_obj": T, "score": 0.3}
        policy.last = {"source": "model, unconfirmed", "target": target}
        assert not policy._failed_before("holed_block", T)
        assert [policy._memory.update(i) for i in (None, {"reason": "no_seal"}, {})] == [None, "failed", "cleared"]
        told({"reason": "no_seal"})
        assert policy._failed_before("holed_block", T) and policy._failed_before("holed_block", near)
        assert not policy._failed_before("holed_block", away) and not policy._failed_before("holed_block", turned)
        told(None)
        assert policy._failed_before("holed_block", near)
        policy.last = {"source": "maps", "target": None}
        told({"reason": "nothing_there"})
        assert len(policy._failed) == 1
        told({"reason": "picked"})
        assert not policy._failed_before("holed_block", T)
        policy.last = {"source": "model", "target": target}
        told({"reason": "slipped"})
        assert policy._failed_before("holed_block", T)
        policy.reset(seed=1)
        assert not policy._failed_before("holed_block", T)
    finally:
        env.close()


def test_a_jaw_pick_from_the_maps_is_raised_short_of_the_surface_it_closes_under():
    """vision.policy._reaching over the box of _camera_over_a_box (its top 30 mm up) with a
    neighbour beside it under the +x finger: closing 15 mm under the top, raised 2.5 mm at a
    time while the finger's tips (8 mm past the centre) meet the neighbour. With the neighbour's
    top 21.5 mm up, the tips clear it 2.5 mm under the box's top: the pick closes there. With it
    at 24 mm, only a pick closing at the top itself would clear it, and that holds nothing: no pick."""
    from types import SimpleNamespace

    from scenes.grasps import DEFAULT_GRIPPER, JAW_CLEARANCE, Pick
    from scenes.recipe import BinSpec
    from vision.policy import RAISE_STEP, _reaching

    camera, maps, _ = _camera_over_a_box()
    v, u = np.mgrid[0:480, 0:640].astype(np.float64)
    tray = BinSpec(inner_size=(0.3, 0.2, 0.08))
    down = np.array([0.0, 0.0, -1.0])
    surface = np.array([0.035, 0.0, 0.03])
    pick = Pick("parallel_jaw", surface - [0.0, 0.0, 0.015], down, 0.0, 0.03 + 2 * JAW_CLEARANCE)
    finger_x = 0.035 + pick.width / 2 + DEFAULT_GRIPPER.finger_thickness / 2
    assert 0.05 < finger_x - DEFAULT_GRIPPER.finger_thickness / 2  # the +x finger is beside the box, not over it
    assert _reaching(pick, surface, maps, camera, tray, DEFAULT_GRIPPER, None).point[2] == pytest.approx(0.015)

    def beside(top):
        z = 0.85 - top
        x, y = (u - 319.5) * z / 1000.0, -(v - 239.5) * z / 1000.0
        near = (x >= 0.052) & (x <= 0.08) & (np.abs(y) <= 0.03)
        return SimpleNamespace(depth=np.where(near, z, maps.depth), labels=maps.labels)

    raised = _reaching(pick, surface, beside(0.0215), camera, tray, DEFAULT_GRIPPER, None)
    assert raised.point[2] == pytest.approx(0.03 - RAISE_STEP)
    assert _reaching(pick, surface, beside(0.024), camera, tray, DEFAULT_GRIPPER, None) is None


def test_the_policy_picks_another_detection_after_one_failed(monkeypatch):
    """VisionPolicy.__call__ with the maps, the recognizer and the planner stubbed: two
    detections, the higher picked first; after its pick fails, the same detection read again
    is passed over and the other is picked; after a success, the first is picked again; with
    nothing left but the failed one and no maps pick, the policy has no planned action (the
    runner gives the bin up)."""
    from types import SimpleNamespace

    import vision.maps
    import vision.policy as vp
    import vision.recognize
    from scenes.grasps import Pick

    recipe = SceneRecipe.from_dict(TRAY)
    env = gym.make("binpick/BinPick-v0", recipe=recipe, quality=QUALITY)
    try:
        policy = VisionPolicy(env, trees={"holed_block": None})
        high, low = (make_transform(np.eye(3), [x, 0.0, z]) for x, z in ((0.05, 0.03), (-0.05, 0.012)))
        seen = [high, low]
        camera = SimpleNamespace(T_world_cam=np.eye(4))
        monkeypatch.setattr(vp, "observation_from_images", lambda obs, recipe: ([camera], None))
        monkeypatch.setattr(vision.maps, "compute_maps", lambda *a, **k: None)
        monkeypatch.setattr(vp, "face_room", lambda maps: None)
        monkeypatch.setattr(vp, "region_pick", lambda *a, **k: None)
        detections = lambda: [SimpleNamespace(T_cam_obj=T, score=0.5, checked=0.5) for T in seen]  # noqa: E731
        monkeypatch.setattr(vision.recognize, "recognize",
                            lambda *a, **k: SimpleNamespace(detections=detections(), obstacles={}))
        policy._model_picks = lambda found, k: [Pick("suction", found[k][1][:3, 3], np.array([0.0, 0.0, -1.0]))]
        policy._borne_out = lambda *a: True

        def chosen(info):
            policy({"images": None}, info)
            target = policy.last["target"]
            return None if target is None else float(target["T_world_obj"][0, 3])

        assert chosen({}) == pytest.approx(0.05)
        assert chosen({"reason": "no_seal"}) == pytest.approx(-0.05)
        assert chosen({"reason": "picked"}) == pytest.approx(0.05)
        seen = [high]
        assert chosen({"reason": "nothing_there"}) is None and not policy.last["planned"]
    finally:
        env.close()

import math

import numpy as np
import pytest

from scenes.errors import InputError
from scenes.grasps import JAW_MAX_OPENING, MAX_TILT_DEG, Pick
from sim.actions import HEAP_MARGIN, ActionCoding

SIZE = (0.3, 0.2, 0.15)


def test_the_corners_of_the_space_are_the_workspace_bounds():
    coding = ActionCoding("parallel_jaw", SIZE)
    low, high = coding.decode(-np.ones(7)), coding.decode(np.ones(7))
    np.testing.assert_allclose(low.point, [-0.15, -0.1, 0.0])
    np.testing.assert_allclose(high.point, [0.15, 0.1, 0.15 + HEAP_MARGIN])
    np.testing.assert_allclose(low.approach, [0, 0, -1], atol=1e-12)  # no tilt
    tilt = math.radians(MAX_TILT_DEG)
    np.testing.assert_allclose(high.approach, [-math.sin(tilt), 0, -math.cos(tilt)], atol=1e-12)  # azimuth 180 deg
    assert (low.yaw, high.yaw) == pytest.approx((-math.pi / 2, math.pi / 2))
    assert (low.width, high.width) == pytest.approx((0.0, JAW_MAX_OPENING))


@pytest.mark.parametrize("kind", ["suction", "parallel_jaw"])
def test_encode_inverts_decode(kind, rng):
    coding = ActionCoding(kind, SIZE)
    for a in rng.uniform(-0.999, 0.999, (50, coding.size)):
        a[3] = max(a[3], -0.99)  # at zero tilt the azimuth is undefined
        np.testing.assert_allclose(coding.encode(coding.decode(a)), a.astype(np.float32), atol=1e-5)


def test_a_half_turn_of_the_jaw_is_the_same_action():
    coding = ActionCoding("parallel_jaw", SIZE)
    pick = Pick("parallel_jaw", np.array([0.0, 0.0, 0.05]), np.array([0.0, 0.0, -1.0]), yaw=0.3, width=0.04)
    turned = Pick("parallel_jaw", pick.point, pick.approach, yaw=0.3 + math.pi, width=0.04)
    np.testing.assert_allclose(coding.encode(turned), coding.encode(pick), atol=1e-6)
    np.testing.assert_allclose(abs(turned.closing_axis() @ pick.closing_axis()), 1.0)


@pytest.mark.parametrize("action, match", [
    ([0.0, 0.0, np.nan, 0.0, 0.0], r"not finite; expected 5 numbers in \[-1, 1\]"),
    ([0.0, 1.5, 0.0, 0.0, 0.0], r"action\[1\] = 1.5; expected every value in \[-1, 1\]"),
    ([0.0, 0.0, 0.0], r"action of shape \(3,\); expected \(5,\) for the suction gripper"),
])
def test_bad_actions_are_refused(action, match):
    with pytest.raises(InputError, match=match):
        ActionCoding("suction", SIZE).decode(action)


def test_a_pick_outside_the_workspace_cannot_be_encoded():
    coding = ActionCoding("suction", SIZE)
    with pytest.raises(InputError, match=r"pick x outside the workspace"):
        coding.encode(Pick("suction", np.array([0.2, 0.0, 0.05]), np.array([0.0, 0.0, -1.0])))
    with pytest.raises(InputError, match=r"pick tilt outside the workspace"):
        coding.encode(Pick("suction", np.array([0.0, 0.0, 0.05]), np.array([1.0, 0.0, -0.2]) / math.hypot(1, 0.2)))


def test_an_unknown_gripper_is_refused():
    with pytest.raises(InputError, match=r"gripper 'vacuum'; expected one of suction, parallel_jaw"):
        ActionCoding("vacuum", SIZE)

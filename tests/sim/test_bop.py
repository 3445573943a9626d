"""BOP's models_info: size in mm and the part's symmetries as BOP lists them."""

import numpy as np

from scenes.library import load_part
from sim.bop import models_info


def test_models_info_lists_the_symmetries_in_millimetres():
    c4 = models_info(load_part("knob_plate"))
    assert len(c4["symmetries_discrete"]) == 3  # C4: three turns besides the identity
    for flat in c4["symmetries_discrete"]:
        T = np.array(flat).reshape(4, 4)
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and np.allclose(T[:3, 3], 0) and T[3, 3] == 1
    round_part = models_info(load_part("flanged_cylinder"))
    (axis,) = round_part["symmetries_continuous"]
    assert np.isclose(np.linalg.norm(axis["axis"]), 1.0) and axis["offset"] == [0.0, 0.0, 0.0]
    part = load_part("holed_block")
    block = models_info(part)
    assert block["diameter"] == np.float64(part.diameter * 1e3) and 70 < block["diameter"] < 80  # mm
    assert np.allclose([block["size_x"], block["size_y"], block["size_z"]], part.extents_mm)
    assert "symmetries_discrete" not in block and "symmetries_continuous" not in block

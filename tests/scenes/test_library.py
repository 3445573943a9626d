"""Built-in parts against independently derived mass properties (tests/data)."""

import numpy as np
import pytest

from scenes.errors import InputError
from scenes.library import builtin_names, load_part
from scenes.solids import design_mesh

EXPECTED_FACES = {  # counted by hand from each part's design
    "holed_block": {"plane": 8, "cylinder": 1},
    "l_bracket": {"plane": 8, "cylinder": 2},
    "t_pipe": {"plane": 3, "cylinder": 4},
    "flanged_cylinder": {"plane": 3, "cylinder": 3},
    "knob_plate": {"plane": 6, "cylinder": 5, "sphere": 1},
}


def test_library_has_five_non_convex_parts():
    names = builtin_names()
    assert set(EXPECTED_FACES) <= set(names)
    for name in names:
        mesh = design_mesh(name)
        assert mesh.is_watertight and mesh.volume > 0
        # non-convex: its convex hull is clearly bigger than the solid
        assert mesh.convex_hull.volume > 1.05 * mesh.volume, name


@pytest.mark.parametrize("name", sorted(EXPECTED_FACES))
def test_mass_properties_match_reference(name, parts_reference):
    ref = parts_reference[name]
    part = load_part(name)
    # 64-segment tessellation of circles changes areas by up to 0.16%
    assert part.volume == pytest.approx(ref["volume_m3"], rel=5e-3)
    np.testing.assert_allclose(part.T_source_obj[:3, 3], ref["com_m"], atol=1e-4)
    inertia = part.inertia / part.density
    ref_inertia = np.asarray(ref["inertia_per_density_m5"])
    np.testing.assert_allclose(inertia, ref_inertia, atol=1e-2 * np.abs(ref_inertia).max())
    np.testing.assert_allclose(part.extents_mm, ref["bbox_mm"], atol=0.05)


def test_part_is_centred_on_its_centre_of_mass(holed_block):
    np.testing.assert_allclose(holed_block.mesh.center_mass, 0.0, atol=1e-12)
    assert holed_block.mass == pytest.approx(holed_block.volume * 2700.0)


@pytest.mark.parametrize("name", sorted(EXPECTED_FACES))
def test_face_segmentation_finds_the_cad_faces(name):
    part = load_part(name)
    assert part.face_kind_counts() == EXPECTED_FACES[name]
    assert part.face_ids.shape == (len(part.mesh.faces),)
    assert set(np.unique(part.face_ids)) == set(range(len(part.faces)))
    assert sum(f.area for f in part.faces) == pytest.approx(part.mesh.area, rel=1e-9)


def test_hole_face_of_holed_block_is_a_radius_7_cylinder_along_z(holed_block):
    (hole,) = [f for f in holed_block.faces if f.kind == "cylinder"]
    assert hole.radius == pytest.approx(0.007, rel=2e-3)
    assert abs(hole.direction[2]) == pytest.approx(1.0)
    # axis through (x, y) = (-12.5, 0) mm in the design frame
    axis_xy = np.asarray(hole.point)[:2] + holed_block.T_source_obj[:2, 3]
    np.testing.assert_allclose(axis_xy, [-0.0125, 0.0], atol=2e-5)


def test_unknown_part_name_is_refused():
    with pytest.raises(InputError, match=r"--part 'gear': not a built-in part; expected one of holed_block"):
        load_part("gear")

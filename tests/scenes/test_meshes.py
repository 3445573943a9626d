"""Loading user meshes: formats, units, validation errors."""

import numpy as np
import pytest
import trimesh

from scenes.errors import InputError
from scenes.library import load_part
from scenes.meshes import read_mesh
from scenes.solids import design_mesh


@pytest.fixture(scope="module")
def block_mm():
    """The holed block in millimetres, shifted off its centre of mass."""
    mesh = design_mesh("holed_block")
    mesh.apply_scale(1000.0)
    mesh.apply_translation([100.0, 0.0, 5.0])
    return mesh


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply", ".glb"])
def test_formats_load_with_units_and_recentre(tmp_path, block_mm, suffix):
    path = tmp_path / f"block{suffix}"
    block_mm.export(path)
    part = load_part(str(path), units="mm")
    assert part.volume == pytest.approx(block_mm.volume * 1e-9, rel=1e-6)
    np.testing.assert_allclose(part.mesh.center_mass, 0.0, atol=1e-9)
    np.testing.assert_allclose(part.T_source_obj[:3, 3], block_mm.center_mass * 1e-3, rtol=1e-6, atol=1e-12)
    assert part.face_kind_counts() == {"plane": 8, "cylinder": 1}
    assert part.name == "block"


def test_metres_file_read_as_metres(tmp_path):
    path = tmp_path / "box_m.stl"
    trimesh.creation.box((0.05, 0.03, 0.02)).export(path)
    np.testing.assert_allclose(read_mesh(path, units="m").extents, [0.05, 0.03, 0.02])


def test_wrong_units_is_reported(tmp_path, block_mm):
    path = tmp_path / "block.stl"
    block_mm.export(path)
    with pytest.raises(InputError, match=r"block.stl: is 60 m across with --units m.*wrong --units\?"):
        read_mesh(path, units="m")


def test_open_mesh_is_refused(tmp_path):
    box = trimesh.creation.box((50.0, 30.0, 20.0))
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)
    path = tmp_path / "open.stl"
    open_box.export(path)
    with pytest.raises(InputError, match=r"open.stl: is not watertight \(\d+ open or non-manifold edges\)"):
        read_mesh(path)


def test_inside_out_mesh_is_refused(tmp_path):
    box = trimesh.creation.box((50.0, 30.0, 20.0))
    path = tmp_path / "inverted.obj"
    trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False).export(path)
    with pytest.raises(InputError, match=r"inverted.obj: has volume -.*expected a positive volume"):
        read_mesh(path)


def test_nan_vertices_are_refused(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 10 0 0\nv 0 nan 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    with pytest.raises(InputError, match=r"nan.obj: has NaN or infinite vertex coordinates"):
        read_mesh(path)


def test_two_bodies_are_refused(tmp_path):
    a = trimesh.creation.box((20.0, 20.0, 20.0))
    b = a.copy()
    b.apply_translation([50.0, 0, 0])
    path = tmp_path / "two.stl"
    trimesh.util.concatenate([a, b]).export(path)
    with pytest.raises(InputError, match=r"two.stl: has 2 separate bodies; expected one connected part"):
        read_mesh(path)


def test_garbage_file_is_refused(tmp_path):
    path = tmp_path / "junk.ply"
    path.write_bytes(b"this is not a mesh\n")
    with pytest.raises(InputError, match=r"junk.ply: (cannot be read|holds no triangles)"):
        read_mesh(path)


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(InputError, match=r"nothing.stl: not found"):
        read_mesh(tmp_path / "nothing.stl")
    path = tmp_path / "part.step"
    path.write_text("ISO-10303-21;")
    with pytest.raises(InputError, match=r"unknown format '.step'"):
        read_mesh(path)
    with pytest.raises(InputError, match=r"--units 'inch': expected one of mm, m"):
        read_mesh(path, units="inch")


def test_zero_area_slivers_join_a_neighbouring_face(tmp_path):
    """A closed box whose top edge at x = -20 is split by a collinear, zero-area triangle."""
    path = tmp_path / "sliver.obj"
    path.write_text(
        "v -20 -15 -10\nv -20 -15 10\nv -20 15 -10\nv -20 15 10\nv 20 -15 -10\nv 20 -15 10\n"
        "v 20 15 -10\nv 20 15 10\nv -20 0 10\n"
        "f 2 9 1\nf 5 2 1\nf 1 4 3\nf 3 5 1\nf 2 8 4\nf 6 2 5\nf 6 8 2\nf 4 8 3\nf 7 5 3\n"
        "f 3 8 7\nf 7 6 5\nf 8 6 7\nf 9 4 1\nf 2 4 9\n"
    )
    part = load_part(str(path))
    assert part.face_kind_counts() == {"plane": 6}
    assert part.face_ids.shape == (14,)

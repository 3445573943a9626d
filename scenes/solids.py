"""The built-in part library, generated as solids with manifold3d.

Every part is designed in millimetres in a *design frame* described in its docstring
(the analytic reference values in ``tests/data/parts_reference.json`` use that frame),
then converted to metres. :func:`scenes.library.load_part` re-centres it on its centre
of mass.

Curved surfaces are tessellated with :data:`SEGMENTS` segments per full circle, so
neighbouring facets of a cylinder differ by 5.6 deg: well under the sharp-edge angle
that separates CAD faces (:class:`scenes.tolerances.MeshTolerances`).
"""

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from scenes.errors import MissingDependencyError

SEGMENTS = 64
MM = 1e-3


@dataclass(frozen=True)
class PartDesign:
    """A built-in part: its name, a one-line description and its builder."""

    name: str
    description: str
    build: object  # () -> manifold3d.Manifold, millimetres, design frame


def _manifold():
    try:
        import manifold3d
    except ImportError as exc:  # pragma: no cover - a core dependency
        raise MissingDependencyError("manifold3d is missing: pip install manifold3d") from exc
    return manifold3d


def _box(lo, hi):
    m = _manifold().Manifold
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return m.cube(tuple(hi - lo)).translate(tuple(lo))


def _cyl_z(x, y, z0, z1, r):
    m = _manifold().Manifold
    return m.cylinder(z1 - z0, r, r, SEGMENTS).translate((x, y, z0))


def _cyl_x(y, z, x0, x1, r):
    # rotate a z-cylinder by +90 deg about y: z -> x
    m = _manifold().Manifold
    return m.cylinder(x1 - x0, r, r, SEGMENTS).rotate((0.0, 90.0, 0.0)).translate((x0, y, z))


def holed_block():
    """A block with a step and a vertical through hole, like the paper's object.

    Design frame (mm): box x in [-30, 30], y in [-20, 20], z in [0, 24]; the step removes
    x in [5, 30], z in [12, 24]; the hole has radius 7, axis parallel to z through
    (x, y) = (-12.5, 0). The riser shadows the low top, the hole shows as a hole region.
    """
    solid = _box((-30, -20, 0), (30, 20, 24)) - _box((5, -21, 12), (31, 21, 25))
    return solid - _cyl_z(-12.5, 0, -1, 25, 7)


def l_bracket():
    """An L-bracket with one bolt hole in each leg.

    Design frame (mm): horizontal leg x in [0, 60], z in [0, 8]; vertical leg x in [0, 8],
    z in [0, 45]; both y in [0, 30]. Holes of radius 4: vertical through (x, y) = (38, 15),
    horizontal along x through (y, z) = (15, 30).
    """
    solid = _box((0, 0, 0), (60, 30, 8)) + _box((0, 0, 0), (8, 30, 45))
    solid = solid - _cyl_z(38, 15, -1, 9, 4)
    return solid - _cyl_x(15, 30, -1, 9, 4)


def t_pipe():
    """A reducing tee: a pipe along x with a smaller branch pipe along +z.

    Design frame (mm): main pipe axis = x axis, x in [-45, 45], radii 15 / 11; branch
    axis = z axis, z in [0, 45], radii 12 / 8. Solid = (outer cylinders) minus (bores).
    """
    outer = _cyl_x(0, 0, -45, 45, 15) + _cyl_z(0, 0, 0, 45, 12)
    bores = _cyl_x(0, 0, -46, 46, 11) + _cyl_z(0, 0, 0, 46, 8)
    return outer - bores


def flanged_cylinder():
    """A flanged bush: rotationally symmetric about z.

    Design frame (mm): flange radius 30, z in [0, 8]; shaft radius 15, z in [0, 50];
    through bore radius 6.
    """
    solid = _cyl_z(0, 0, 0, 8, 30) + _cyl_z(0, 0, 0, 50, 15)
    return solid - _cyl_z(0, 0, -1, 51, 6)


def knob_plate():
    """A square plate with four bolt holes and a central boss topped by a spherical cap.

    Planar, cylindrical and spherical (elliptic) faces; four-fold symmetric about z.
    Design frame (mm): plate x, y in [-25, 25], z in [0, 8]; holes of radius 3 at
    (+-17, +-17); boss radius 12, z in [8, 26]; cap = the part above z = 26 of the ball of
    radius 16 centred at (0, 0, 26 - sqrt(16^2 - 12^2)), so its base circle is the boss top.
    """
    m = _manifold().Manifold
    solid = _box((-25, -25, 0), (25, 25, 8))
    for sx in (-17, 17):
        for sy in (-17, 17):
            solid = solid - _cyl_z(sx, sy, -1, 9, 3)
    # boss and cap as one revolved profile (r, z), so their rims share vertices
    zc = 26 - math.sqrt(16**2 - 12**2)
    start = math.atan2(26 - zc, 12)
    arc = [(16 * math.cos(a), zc + 16 * math.sin(a)) for a in np.linspace(start, math.pi / 2, 7)]
    profile = [(0.0, 7.5), (12.0, 7.5)] + arc[:-1] + [(0.0, zc + 16)]
    boss = m.revolve(_manifold().CrossSection([profile]), SEGMENTS)
    return solid + boss


BUILTIN_DESIGNS = {
    d.name: d
    for d in (
        PartDesign("holed_block", "block with a step and a through hole (the paper's object)", holed_block),
        PartDesign("l_bracket", "L-bracket with a bolt hole in each leg", l_bracket),
        PartDesign("t_pipe", "reducing tee pipe fitting", t_pipe),
        PartDesign("flanged_cylinder", "flanged bush, rotationally symmetric", flanged_cylinder),
        PartDesign("knob_plate", "square plate with holes and a domed boss", knob_plate),
    )
}

DEFAULT_PART = "holed_block"


def design_mesh(name):
    """Mesh of a built-in part in its design frame.

    Returns
    -------
    mesh : trimesh.Trimesh, vertices in metres, design frame (not re-centred).
    """
    solid = BUILTIN_DESIGNS[name].build()
    mesh = solid.to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3] * MM
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    return trimesh.Trimesh(vertices, faces, process=True)

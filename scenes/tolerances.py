"""Named tolerances for mesh processing, instead of numbers scattered in the code."""

from dataclasses import dataclass


@dataclass(frozen=True)
class MeshTolerances:
    """Tolerances for segmenting, checking and comparing part meshes.

    Attributes
    ----------
    sharp_angle_deg : float
        Two triangles sharing an edge belong to different CAD faces when their normals
        differ by more than this. Must exceed the facet angle of tessellated curved
        surfaces (360 / segments; the built-in parts use 64 segments, 5.6 deg).
    planar_angle_deg : float
        A face is planar when every triangle normal is within this of the mean normal.
    axis_angle_deg : float
        A face is a cylinder (cone) when every triangle normal makes the same angle with
        one axis, to within this.
    sphere_rel_residual : float
        A face is a sphere when triangle centroids fit ``c + r n`` to within this
        fraction of ``r``.
    symmetry_rel_tol : float
        A rotation is a symmetry when every sampled surface point, rotated, lies within
        this fraction of the part diameter of the surface.
    min_size_m, max_size_m : float
        Plausible range for the largest extent of a part, in metres; outside it a mesh
        file was most likely given in the wrong unit.
    """

    sharp_angle_deg: float = 20.0
    planar_angle_deg: float = 0.5
    axis_angle_deg: float = 1.0
    sphere_rel_residual: float = 0.03
    symmetry_rel_tol: float = 0.005
    min_size_m: float = 0.002
    max_size_m: float = 0.25


DEFAULT_TOLERANCES = MeshTolerances()

"""Shape groups and their representative attitudes.

Viewer directions with the same label (the same detectable faces) form a shape group. A group
gets a representative attitude unless it cannot be recognised from: nothing detectable, only
the inside of holes (concave cylinders: the paper's group 6), or too little detectable area
(less than ``min_area_fraction`` of the largest over all directions: its group 7). The
representative's direction is the member with the largest sectional (detectable) area; its
rotation about that direction puts the major axis of the detectable region (the paper's
"maximum inertia direction": the direction of the largest second moment of the detectable
pixels, :class:`vision.features.Moments`) on the image's +x axis. That leaves a half turn
open (the axis has two ends); the representative takes the end towards which the pixels are
skewed (positive third moment along +x); for a region symmetric about its centre either end
is the same shape. Where the region has no unique axis (elongation above ``max_elongation``) the
default rotation of :func:`tree.dome.viewer_frame` stays.
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError
from vision.attitude import roll
from vision.features import axis_skew, mask_moments

IMAGE_PLANE = (0.0, 0.0, -1.0)  # a normal facing the camera: skew measured in the image itself


@dataclass(frozen=True, eq=False)
class ShapeGroup:
    """Directions that see the same detectable faces.

    Attributes
    ----------
    index : int
        0, 1, ... in order of decreasing largest sectional area.
    label : (F,) bool
        The detectable faces.
    members : (M,) int64
        Indices of the directions in the group.
    representative : int or None
        The direction index of the representative attitude, None when there is none.
    R_cam_obj : (3, 3) float64 or None
        The representative attitude: the viewer's frame (its z looks at the part).
    reason : str
        Why there is no representative attitude ("" when there is one).
    sectional_area : float
        Square metres: the largest over the members.
    """

    index: int
    label: np.ndarray
    members: np.ndarray
    representative: object
    R_cam_obj: object
    reason: str
    sectional_area: float


def concave_cylinders(part):
    """``set`` of face ids of ``part`` that are the inside of a hole (cylinders whose outward
    normals point towards their axis)."""
    out = set()
    tri = np.asarray(part.mesh.faces)
    verts = np.asarray(part.mesh.vertices)
    normals = np.asarray(part.mesh.face_normals)
    centres = verts[tri].mean(axis=1)
    ids = np.asarray(part.face_ids)
    for f in part.faces:
        if f.kind != "cylinder":
            continue
        sel = ids == f.id
        axis = np.asarray(f.direction, dtype=np.float64)
        radial = centres[sel] - np.asarray(f.point)
        radial -= (radial @ axis)[:, None] * axis
        if np.median(np.einsum("ij,ij->i", radial, normals[sel])) < 0:
            out.add(f.id)
    return out


def shape_groups(part, shapes, viewer, *, min_area_fraction=0.1, max_elongation=0.9):
    """Group apparent shapes and choose the representative attitudes.

    Parameters
    ----------
    part : scenes.part.Part
    shapes : sequence of tree.apparent.ApparentShape
        One per viewer direction.
    viewer : tree.apparent.Viewer
        To render the representatives for their rotation.
    min_area_fraction : float
        A group whose largest sectional area is below this fraction of the largest of all
        directions gets no representative.
    max_elongation : float
        Above it a region has no unique major axis.

    Returns
    -------
    tuple of ShapeGroup
    """
    if not shapes:
        raise InputError("shapes: empty; expected one apparent shape per viewer direction")
    labels = np.array([s.label for s in shapes])
    areas = np.array([s.sectional_area for s in shapes])
    best = areas.max()
    holes = concave_cylinders(part)
    keys, inverse = np.unique(labels, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    groups = []
    for g, key in enumerate(keys):
        members = np.flatnonzero(inverse == g)
        top = int(members[np.argmax(areas[members])])
        faces = set(np.flatnonzero(key).tolist())
        reason = ""
        if not faces:
            reason = "nothing detectable"
        elif faces <= holes:
            reason = "only the inside of a hole is detectable"
        elif areas[top] < min_area_fraction * best:
            reason = (f"too little detectable area: {areas[top] * 1e6:.0f} mm^2, under {min_area_fraction:.0%} "
                      f"of the largest ({best * 1e6:.0f} mm^2)")
        R = None if reason else representative_rotation(viewer, shapes[top].direction, max_elongation=max_elongation)
        groups.append((key, members, None if reason else top, R, reason, float(areas[top])))
    order = sorted(range(len(groups)), key=lambda k: (-groups[k][5], tuple(groups[k][1])))
    return tuple(ShapeGroup(i, *groups[k]) for i, k in enumerate(order))


def representative_rotation(viewer, direction, *, max_elongation=0.9, iterations=4, tolerance_deg=0.5):
    """``(3, 3) float64`` R_cam_obj looking from ``direction`` with the detectable region's
    major axis on the image's +x axis (module docstring).

    The lights turn with the viewer, so the detectable region changes with the rotation about
    the view; the rotation is refined until the region seen at it has its axis on x (within
    ``tolerance_deg``, at most ``iterations`` renders). A turn that would lose more than half
    the detectable pixels of the first view is not taken: the last rotation that kept them is.
    """
    R = previous = viewer.view(direction).R_cam_obj
    start = None
    for _ in range(iterations):
        view = viewer.view(direction, R_cam_obj=R)
        area = int(view.detectable.sum())
        start = area if start is None else start
        if area < max(3, start / 2):
            return previous
        m = mask_moments(view.detectable)
        if m.elongation > max_elongation:
            return R
        angle = m.major_axis
        if axis_skew(view.detectable, IMAGE_PLANE, angle) < 0:  # the half turn: pixels skewed towards +x
            angle += np.pi
        if abs(np.degrees(angle)) < tolerance_deg:
            return R
        previous, R = R, roll(angle) @ R  # the camera turned about its z: the axis then along the new x
    last = int(viewer.view(direction, R_cam_obj=R).detectable.sum())
    return R if last >= max(3, start / 2) else previous


def symmetric_twins(groups, dome, symmetry):
    """``dict`` group index -> index of its class: shape groups that the part's symmetries map
    onto each other show the same images, so no rule could or need separate them.

    A symmetry ``S`` (object frame) maps a viewer direction ``d`` to ``S d``, from which the
    part looks the same; group ``g`` is a twin of the group holding most of its members' images
    ``S m`` (nearest dome direction). A class is named by its member of largest sectional area.
    Only groups with a representative attitude are joined.
    """
    index_of = {}
    for g in groups:
        for m in g.members:
            index_of[int(m)] = g.index
    parent = {g.index: g.index for g in groups}

    def find(a):
        while parent[a] != a:
            a = parent[a]
        return a

    usable = {g.index for g in groups if g.representative is not None}
    rotations = symmetry.rotations()[1:]
    for S in rotations:
        for g in groups:
            if g.index not in usable:
                continue
            images = dome.nearest(dome.centres[g.members] @ np.asarray(S).T)
            targets, counts = np.unique([index_of[int(k)] for k in images], return_counts=True)
            other = int(targets[np.argmax(counts)])
            if other != g.index and other in usable and counts.max() * 2 > len(g.members):
                a, b = find(g.index), find(other)
                parent[max(a, b)] = min(a, b)  # groups are numbered by decreasing area
    return {g.index: find(g.index) for g in groups}

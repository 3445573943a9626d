"""Pictures of a compilation, like the paper's Fig. 1: apparent shapes (1c), shape groups on the
dome (1d) and representative attitudes (1f). All return (H, W, 3) uint8 RGB images."""

import numpy as np

from sim.contact_sheet import label, normal_colours

GROUP_PALETTE_SEED = 5


def group_colours(count):
    """``(count, 3) uint8``: a fixed colour per shape group."""
    rng = np.random.default_rng(GROUP_PALETTE_SEED)
    return rng.integers(70, 256, size=(max(count, 1), 3)).astype(np.uint8)


def shape_tile(view, *, size=96):
    """One apparent shape: faces in grey by orientation, detectable pixels in the normal colours,
    and the outline of every face with a detectable pixel drawn bold (Fig. 1c)."""
    import cv2

    seen = view.face >= 0
    shade = np.clip(-view.normals[..., 2], 0, 1)
    img = np.where(seen[..., None], (60 + 90 * shade)[..., None], 255).astype(np.uint8).repeat(3, axis=2)
    colours = normal_colours(view.normals)
    img[view.detectable] = colours[view.detectable]
    for f in np.unique(view.face[view.detectable]):
        mask = (view.face == f).astype(np.uint8)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(img, contours, -1, (0, 0, 0), 2)
    return cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)


def apparent_shapes_sheet(views, groups, *, columns=10, size=96):
    """All apparent shapes in a grid, each titled with its direction index and shape group."""
    group_of = {int(m): g.index for g in groups for m in g.members}
    tiles = [label(shape_tile(v, size=size), f"{i} S{group_of.get(i, -1) + 1}") for i, v in enumerate(views)]
    blank = np.full_like(tiles[0], 255)
    rows = [np.concatenate((tiles[r:r + columns] + [blank] * columns)[:columns], axis=1)
            for r in range(0, len(tiles), columns)]
    return np.concatenate(rows, axis=0)


def dome_sheet(dome, groups, *, size=360):
    """The viewer directions coloured by shape group on the dome (Fig. 1d): the upper and the
    lower hemisphere (object z up and down) in Lambert equal-area projection, side by side,
    each face numbered with its group (groups without a representative attitude hatched)."""
    import cv2

    colours = group_colours(len(groups))
    group_of = np.full(len(dome.centres), -1)
    for g in groups:
        group_of[g.members] = g.index
    has_rep = {g.index: g.representative is not None for g in groups}
    halves = []
    for sign, name in ((1, "upper hemisphere (+z)"), (-1, "lower hemisphere (-z)")):
        img = np.full((size, size, 3), 255, np.uint8)

        def project(p):
            p = p * np.array([1.0, 1.0, sign])
            k = np.sqrt(2.0 / np.maximum(1.0 + p[..., 2], 1e-9))
            return np.stack([p[..., 0] * k, -p[..., 1] * k], axis=-1) / np.sqrt(2) * (size / 2 - 8) + size / 2

        for f, tri in enumerate(dome.triangles):
            if sign * dome.centres[f, 2] < -1e-9:
                continue
            # subdivide the face edges so the curved triangle projects smoothly
            corners = dome.vertices[tri]
            pts = []
            for a in range(3):
                for t in np.linspace(0, 1, 8, endpoint=False):
                    p = (1 - t) * corners[a] + t * corners[(a + 1) % 3]
                    pts.append(p / np.linalg.norm(p))
            poly = np.round(project(np.array(pts))).astype(np.int32)
            g = group_of[f]
            colour = (200, 200, 200) if g < 0 else tuple(int(c) for c in colours[g])
            cv2.fillPoly(img, [poly], colour)
            if g >= 0 and not has_rep[g]:
                x0, y0 = poly.min(axis=0)
                x1, y1 = poly.max(axis=0)
                mask = np.zeros(img.shape[:2], np.uint8)
                cv2.fillPoly(mask, [poly], 1)
                for x in range(int(x0) - int(y1 - y0), int(x1), 6):
                    line = np.zeros_like(mask)
                    cv2.line(line, (x, int(y1)), (x + int(y1 - y0), int(y0)), 1, 1)
                    img[(line & mask) > 0] = (90, 90, 90)
            cv2.polylines(img, [poly], True, (40, 40, 40), 1, cv2.LINE_AA)
            c = np.round(project(dome.centres[f])).astype(int)
            cv2.putText(img, str(g + 1), (int(c[0]) - 5, int(c[1]) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1,
                        cv2.LINE_AA)
        halves.append(label(img, name))
    return np.concatenate(halves, axis=1)


def representatives_sheet(viewer, groups, *, size=160):
    """The representative attitudes (Fig. 1f): each seen at its attitude, detectable faces
    outlined, titled with its group and sectional area."""
    tiles = []
    for g in groups:
        if g.representative is None:
            continue
        view = viewer.view(-g.R_cam_obj[2], R_cam_obj=g.R_cam_obj)
        tiles.append(label(shape_tile(view, size=size), f"S{g.index + 1}: {g.sectional_area * 1e6:.0f} mm^2"))
    if not tiles:
        return label(np.full((size, size, 3), 255, np.uint8), "no representative attitude")
    return np.concatenate(tiles, axis=1)

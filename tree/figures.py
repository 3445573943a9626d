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
    """All apparent shapes in a grid, each titled with its direction index and shape group
    (the views at the default rotation about the view; the group's label is the majority over
    three rotations, :func:`tree.apparent.apparent_shapes`)."""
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


def _node_text(node, determinations):
    if node.kind == "leaf":
        a = node.attitudes[0]
        d = determinations.get(a)
        if d is None:
            return [f"S{a + 1}"]
        err = d.get("error_deg_median")
        return [f"S{a + 1}", " ".join(d["rules"]), f"error {err:.1f} deg" if err is not None else "no observation"]
    if node.kind == "compare":
        what = {"L5": "L5 edge distribution", "L7": "L7 edges by surface class"}.get(node.rule, node.rule)
        return [what, "best-supported side", f"margin {node.margin:.2f}"]
    if node.kind == "ambiguous":
        return [" ".join(f"S{a + 1}" for a in node.attitudes), "not separable"]
    k, t = node.component, node.threshold
    if node.rule == "L1":
        what, value = ("sqrt area", f"{t * 1e3:.1f} mm") if k == 0 else ("elongation", f"{t:.3f}")
    elif node.rule == "L2":
        what, value = f"d(theta={k * 10} deg)", f"{t * 1e3:.1f} mm"
    elif node.rule == "L3":
        what, value = f"EGI cell {k}", f"{t:.3f}"
    elif node.rule == "L4":
        from vision.features import SURFACE_CLASSES

        what, value = f"{SURFACE_CLASSES[k]} part", f"{t:.3f}"
    elif node.rule == "L6":
        what, value = (("brother regions", f"{t:.1f}") if k == 0 else
                       (("nearest" if k == 1 else "2nd") + " brother", f"{t * 1e3:.1f} mm"))
    else:
        what, value = f"[{k}]", f"{t:.4g}"
    return [f"{node.rule} {what}", f"< {value}", f"margin {node.margin:.2f}"]


def tree_sheet(root, *, attitudes=(), box=(150, 54), gap=(14, 36)):
    """The classification part of the tree as a diagram (Fig. 2): each split with its rule,
    threshold and margin; leaves are representative attitudes, with the direction and rotation
    rules adopted for each and their measured median error when ``attitudes``
    (:class:`tree.tree_file.Attitude`) are given; grey leaves are attitudes no rule separates."""
    determinations = {a.group: a.determination for a in attitudes}
    import cv2

    leaves = []

    def place(node, depth):
        if not node.children:
            leaves.append(node)
            x = len(leaves) - 1
        else:
            xs = [place(c, depth + 1) for c in node.children]
            x = sum(xs) / len(xs)
        pos[id(node)] = (x, depth)
        return x

    pos = {}
    place(root, 0)
    depth = root.depth()
    bw, bh = box
    W = len(leaves) * (bw + gap[0]) + gap[0]
    H = depth * (bh + gap[1]) + gap[1]
    img = np.full((H, W, 3), 255, np.uint8)

    def centre(node):
        x, d = pos[id(node)]
        return int(gap[0] + x * (bw + gap[0]) + bw / 2), int(gap[1] + d * (bh + gap[1]))

    for node in root.nodes():
        cx, top = centre(node)
        for c in node.children:
            ccx, ctop = centre(c)
            cv2.line(img, (cx, top + bh), (ccx, ctop), (90, 90, 90), 1, cv2.LINE_AA)
    for node in root.nodes():
        cx, top = centre(node)
        colour = {"split": (225, 235, 250), "compare": (250, 230, 210), "leaf": (210, 245, 210),
                  "ambiguous": (215, 215, 215)}[node.kind]
        cv2.rectangle(img, (cx - bw // 2, top), (cx + bw // 2, top + bh), colour, -1)
        cv2.rectangle(img, (cx - bw // 2, top), (cx + bw // 2, top + bh), (60, 60, 60), 1)
        for k, line in enumerate(_node_text(node, determinations)):
            cv2.putText(img, line, (cx - bw // 2 + 5, top + 15 + 15 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1,
                        cv2.LINE_AA)
    return label(img, "interpretation tree: classification (thresholds: below -> left; "
                      "L5, L7: the side whose edges are found best)")

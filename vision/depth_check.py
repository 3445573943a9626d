"""The check of a pose against the measured maps (step 4 of :mod:`vision.recognize`, not in
the paper): :class:`DepthCheck`, the part's predicted depth map for a pose compared with the
stereo depth map and the needle map (:meth:`DepthCheck.score`), the fit of a pose to them
(:meth:`DepthCheck.fit`, a projective point-to-plane ICP pulled onto the measured normals),
its predicted edges (:meth:`DepthCheck.predicted_edges`) and the image shift that lays them on
the edge map (:meth:`DepthCheck.edge_shift`: the position along a face, which the depth cannot
give); the first stage's shift and check from one prediction (:meth:`DepthCheck.placed`, and
:meth:`DepthCheck.placed_many` for many poses at once: the same answers), and a fit followed
by the edges (:meth:`DepthCheck.fit_and_check`). :mod:`vision.verify` chooses among a region's
hypotheses with it.

The first stage is most of a scene's recognition time (hundreds of hypotheses a region), and
its cost is the traffic through memory of the samples' projections, not numpy's cost per call:
so :meth:`DepthCheck.placed_many` projects :data:`BATCH` poses in one product, z-buffers them
side by side and predicts their edges as tiles of one image (2.3x faster per pose than one
pose at a time on one core, measured in DEVELOPERS).
"""

import numpy as np

from scenes.transforms import axis_angle_matrix, make_transform, rotation_angle

ICP_DAMPING = 1e-3  # Levenberg damping of the ICP's normal equations, relative to their trace
VERIFY_POINTS = 40000  # CAD surface samples for the predicted depth map
VERIFY_DEPTH_M = 0.006  # predicted and measured depth agree within this (stereo is off by 2-5 mm on some parts)
VERIFY_BEHIND_M = 0.012  # the measured surface this far behind the predicted one contradicts it
VERIFY_NORMAL_DEG = 25.0  # ... and, where the needle map has a normal, the normals within this
VERIFY_CONTRADICTION = 2.0  # a contradicting pixel weighs this many agreeing ones
COARSE = 1.5  # the coarse check's tolerances, times the fine ones
FIT_ITERATIONS = 6  # the fit of a hypothesis to the depth map
FIT_GATE_M = 0.008  # ... pairs a predicted and a measured point this close in depth
FIT_GATE_DEG = 30.0  # ... whose normals are this close
FIT_NORMAL_WEIGHT = 0.05  # metres per radian: the fit weighs a needle's 1 deg like 0.9 mm of depth
FIT_MAX_SHIFT_M = 0.015  # a fit that moves the part farther than this ...
FIT_MAX_TURN_DEG = 20.0  # ... or turns it more is refused (it slid onto a neighbour)
EDGE_NEAR_PX = 2.0  # a predicted edge pixel this close to an observed edge pixel is on it
EDGE_CREASE_DEG = 30.0  # predicted neighbours whose normals differ by more make a predicted crease
EDGE_STEP_M = 0.004  # ... or whose depths differ by more
EDGE_REACH_PX = 32  # the edge shift's reach each way, pixels
FIT_EDGE_REACH_PX = 8  # ... after a fit
BATCH = 32  # poses the first stage predicts together (~20 MB a batch at the halved 320 x 240)
EDGE_CANVAS_PX = 400_000  # a batch's edges are worked out in parts whose image of tiles stays under this (~40 MB)


def _damped_step(A, b, T):
    """``T`` moved by the small turn and shift that minimise ``|A x - b|^2`` (``x = [w, dt]``,
    ``dR = I + [w]x``), Levenberg-damped by :data:`ICP_DAMPING` so that what the rows do not
    constrain stays put; and the size of the step ``(angle, shift)``."""
    H = A.T @ A
    x = np.linalg.solve(H + ICP_DAMPING * np.trace(H) / 6 * np.eye(6), A.T @ b)
    angle = float(np.linalg.norm(x[:3]))
    dR = axis_angle_matrix(x[:3] / angle, angle) if angle > 1e-12 else np.eye(3)
    return make_transform(dR, x[3:]) @ T, angle, float(np.linalg.norm(x[3:]))


def _turn_deg(T_a, T_b):
    """Degrees between the rotations of two poses."""
    return float(np.degrees(rotation_angle(T_a[:3, :3] @ T_b[:3, :3].T)))


class DepthCheck:
    """Verification of a pose against the measured maps: the part's predicted depth map (its
    CAD surface samples facing the camera, nearest per pixel) compared with the stereo depth
    map, and its normals with the needle map.

    Per predicted pixel with a measured depth: it *agrees* when the depths are within
    :data:`VERIFY_DEPTH_M` and the normals within :data:`VERIFY_NORMAL_DEG` where the needle
    map has one; it *contradicts* when the measured surface lies :data:`VERIFY_BEHIND_M`
    farther (the sensor sees through where the part would be) or the normals disagree; a
    nearer measured surface occludes it and says nothing. The coarse check (for hypotheses not
    yet fitted) uses a quarter of the samples and :data:`COARSE` times the tolerances.
    """

    def __init__(self, model, maps, camera):
        self.K = np.asarray(camera.K, dtype=np.float64)
        self.shape = maps.depth.shape
        self.depth = np.asarray(maps.depth, dtype=np.float64).ravel()
        n = maps.needles[0]
        self.normals = np.asarray(n.normals, dtype=np.float64).reshape(-1, 3)
        self.solved = np.asarray(n.solved, dtype=bool).ravel()
        # the halved image (2 x 2 pixel blocks) on which the edges are predicted and matched
        self.shape_half = (self.shape[0] // 2, self.shape[1] // 2)
        self.K_half = self.K.copy()
        self.K_half[:2, :] *= 0.5
        self.K_half[:2, 2] -= 0.25  # pixel centres: u' = (u + 0.5) / 2 - 0.5
        h2, w2 = self.shape_half
        blocks = np.asarray(maps.depth, dtype=np.float64)[:2 * h2, :2 * w2].reshape(h2, 2, w2, 2)
        have = np.isfinite(blocks).sum(axis=(1, 3))
        total = np.where(np.isfinite(blocks), blocks, 0.0).sum(axis=(1, 3))
        self.depth_half = np.where(have > 0, total / np.maximum(have, 1), np.nan)  # each block's mean depth
        nb = np.where(self.solved[:, None], self.normals, 0.0).reshape(self.shape + (3,))[:2 * h2, :2 * w2]
        nb = nb.reshape(h2, 2, w2, 2, 3).sum(axis=(1, 3)).reshape(-1, 3)
        length = np.linalg.norm(nb, axis=1)
        self.solved_half = length > 1e-9  # a block with a solved needle: its mean direction
        self.normals_half = nb / np.maximum(length, 1e-9)[:, None]
        self.points, self.point_normals = model.dense_points, model.dense_normals
        self.offsets = np.einsum("ij,ij->i", self.points, self.point_normals)  # n . p, object frame
        # per sampling step (1: every sample, 4: the coarse quarter): the samples with a column of ones
        # (p, 1: one product projects them), their normals and n . p, contiguous
        ones = np.ones((len(self.points), 1))
        self._samples = {step: (np.ascontiguousarray(np.hstack([self.points, ones])[::step]),
                                np.ascontiguousarray(self.point_normals[::step]), self.offsets[::step].copy())
                         for step in (1, 4)}
        self.near_edge = None
        edges = getattr(getattr(maps, "edges", None), "edges", None)
        if edges is not None:  # 1 where an observed edge is within EDGE_NEAR_PX
            import cv2

            far = cv2.distanceTransform((~np.asarray(edges, dtype=bool)).astype(np.uint8), cv2.DIST_L2, 3)
            near = far <= EDGE_NEAR_PX
            h2, w2 = self.shape_half
            self.near_edge = near[:2 * h2, :2 * w2].reshape(h2, 2, w2, 2).any(axis=(1, 3)).astype(np.float32)

    def predicted_edges(self, T, *, prediction=None):
        """``(top, left, image, depth)``: the predicted edges at pose ``T`` on the halved image
        (:attr:`shape_half`), a (h, w) float32 image of 0 and 1 placed at row ``top``, column
        ``left``: the predicted silhouette's outline and the creases inside it (neighbouring
        pixels whose predicted normals differ by more than :data:`EDGE_CREASE_DEG` or depths by
        more than :data:`EDGE_STEP_M`), less those a nearer measured surface hides; and the
        median predicted z of those edges, metres. None when the part is out of sight.
        ``prediction``: ``self.predict(T, coarse=True, half=True)`` when already made."""
        return self._edges_of([self.predict(T, coarse=True, half=True) if prediction is None else prediction])[0]

    def _edges_of(self, predictions):
        """:meth:`predicted_edges` of each of ``predictions`` (halved, coarse), worked out together:
        each prediction's window (its pixels' bounding box and a pixel round it) is a tile of one
        image, a row of nothing between two, so that every operation, neighbours included, sees
        in a tile what it would see in the window alone."""
        import cv2

        out = [None] * len(predictions)
        live = [k for k, p in enumerate(predictions) if len(p[0]) >= 20]
        if not live:
            return out
        h, w = self.shape_half
        sizes = np.array([len(predictions[k][0]) for k in live])
        tile = np.repeat(np.arange(len(live)), sizes)
        pix = np.concatenate([predictions[k][0] for k in live])
        z = np.concatenate([predictions[k][1] for k in live])
        n = np.concatenate([predictions[k][2] for k in live])
        v, u = np.divmod(pix, w)
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        top, left = np.minimum.reduceat(v, starts) - 1, np.minimum.reduceat(u, starts) - 1
        hh, ww = np.maximum.reduceat(v, starts) - top + 2, np.maximum.reduceat(u, starts) - left + 2
        row0 = np.concatenate([[0], np.cumsum(hh + 1)[:-1]])  # each tile's first row; a row of nothing after it
        height, width = int(row0[-1] + hh[-1]), int(ww.max())
        if len(live) > 1 and height * width > EDGE_CANVAS_PX:  # near or large poses: in two parts
            for part in (live[:len(live) // 2], live[len(live) // 2:]):
                for k, e in zip(part, self._edges_of([predictions[k] for k in part])):
                    out[k] = e
            return out
        rows, cols = row0[tile] + v - top[tile], u - left[tile]
        mask = np.zeros((height, width), dtype=np.uint8)
        mask[rows, cols] = 1
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                                borderValue=0)  # the samples' gaps
        edge = (mask > 0) & (cv2.erode(mask, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                                       borderValue=0) == 0)
        Z = np.full((height, width), np.nan)
        N = np.zeros((3, height, width))  # the normals' components as planes: contiguous products below
        Z[rows, cols] = z
        N[:, rows, cols] = n.T
        # a pixel no front sample fell in shows a face behind: most of its neighbours are nearer
        pad = np.full((height + 2, width + 2), np.inf)
        pad[1:-1, 1:-1][rows, cols] = z
        limit = pad[1:-1, 1:-1] - EDGE_STEP_M
        nearer = np.zeros((height, width), dtype=np.int8)
        for a in (0, 1, 2):
            for b in (0, 1, 2):
                if a != 1 or b != 1:
                    nearer += pad[a:a + height, b:b + width] < limit
        Z[nearer >= 5] = np.nan
        cos = np.cos(np.radians(EDGE_CREASE_DEG))
        for dv, du in ((0, 1), (1, 0)):
            a, b = (slice(0, height - dv), slice(0, width - du)), (slice(dv, height), slice(du, width))
            dot = N[0][a] * N[0][b] + N[1][a] * N[1][b] + N[2][a] * N[2][b]
            with np.errstate(invalid="ignore"):
                crease = (dot < cos) | (np.abs(Z[a] - Z[b]) > EDGE_STEP_M)
            crease &= np.isfinite(Z[a]) & np.isfinite(Z[b])
            edge[a] |= crease
        # what the scene hides (a nearer measured surface) predicts no edge
        owner = np.repeat(np.arange(len(live)), hh + 1)[:height]  # the tile of each row
        rows, cols = np.nonzero(edge)
        t = owner[rows]
        zm = self.depth_half.ravel()[np.clip(rows - row0[t] + top[t], 0, h - 1) * w
                                     + np.clip(cols + left[t], 0, w - 1)]
        zp = Z[rows, cols]
        gap = ~np.isfinite(zp)  # an outline pixel the closing added: the nearest depth around it
        zp[gap] = cv2.erode(np.where(np.isfinite(Z), Z, np.inf).astype(np.float32), np.ones((3, 3), np.uint8),
                            borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)[rows[gap], cols[gap]]
        with np.errstate(invalid="ignore"):
            hidden = zm < zp - VERIFY_DEPTH_M
        edge[rows[hidden], cols[hidden]] = False
        kept = ~hidden & np.isfinite(zp)
        bounds = np.searchsorted(t, np.arange(len(live) + 1))
        for j, k in enumerate(live):
            near = zp[bounds[j]:bounds[j + 1]][kept[bounds[j]:bounds[j + 1]]]
            depth = _median(near) if len(near) else float(np.nanmedian(predictions[k][1]))
            out[k] = (int(top[j]), int(left[j]), edge[row0[j]:row0[j] + hh[j], :ww[j]].astype(np.float32), depth)
        return out

    def edge_shift(self, T, *, reach_px=EDGE_REACH_PX):
        """``(T, support)``: ``T`` moved parallel to the image plane by the pixel shift, within
        ``reach_px`` (full pixels, searched in halved ones), that lays the most of its predicted
        edges (:meth:`predicted_edges`) on observed ones (the edge map, within
        :data:`EDGE_NEAR_PX`), and that share (the *edge support*: 1 without an edge map, 0 for
        a part out of sight): the position within the face that the depth cannot give (a face
        slides along itself). Of shifts that tie, the smallest is taken."""
        moved, support, _ = self._shift(T, reach_px, None)
        return moved, support

    def _shift(self, T, reach_px, prediction):
        """``(T, support, (dv, du))``: :meth:`edge_shift`, and the shift in halved pixels."""
        pred = None if self.near_edge is None else self.predicted_edges(T, prediction=prediction)
        return self._shift_by(T, reach_px, pred)

    def _shift_by(self, T, reach_px, pred):
        """:meth:`_shift` from the predicted edges ``pred`` (:meth:`predicted_edges`'s; not used
        without an edge map)."""
        import cv2

        if self.near_edge is None:  # no edge map: the depth check decides alone
            return T, 1.0, (0, 0)
        if pred is None:
            return T, 0.0, (0, 0)
        top, left, tmpl, depth = pred
        total = float(tmpl.sum())
        if total < 10:
            return T, 0.0, (0, 0)
        h, w = self.shape_half
        reach_px = int(reach_px) // 2  # halved pixels
        th, tw = tmpl.shape
        r0, c0 = top - reach_px, left - reach_px
        window = np.zeros((th + 2 * reach_px, tw + 2 * reach_px), dtype=np.float32)
        a0, b0 = max(r0, 0), max(c0, 0)
        a1, b1 = min(r0 + window.shape[0], h), min(c0 + window.shape[1], w)
        if a1 <= a0 or b1 <= b0:
            return T, 0.0, (0, 0)
        window[a0 - r0:a1 - r0, b0 - c0:b1 - c0] = self.near_edge[a0:a1, b0:b1]
        hits = cv2.matchTemplate(window, tmpl, cv2.TM_CCORR)  # (2 reach + 1)^2: edges landing near edges
        # of the shifts within half an edge pixel of the best, the smallest (the tolerance and the
        # halving make flat tops; a featureless stretch leaves the pose where it was)
        rows, cols = np.nonzero(hits >= hits.max() - 0.5)
        k = int(np.argmin((rows - reach_px) ** 2 + (cols - reach_px) ** 2))
        dv, du = int(rows[k]) - reach_px, int(cols[k]) - reach_px
        moved = np.array(T, dtype=np.float64)
        moved[0, 3] += du * depth / self.K_half[0, 0]  # the edges lie at their own depth, not the origin's
        moved[1, 3] += dv * depth / self.K_half[1, 1]
        return moved, float(hits[rows[k], cols[k]]) / total, (dv, du)

    def half_pixels(self, region):
        """The halved image's pixels (flat, sorted) that the full image's ``region`` (flat pixel
        indices) falls in."""
        v, u = np.divmod(np.asarray(region, dtype=np.int64), self.shape[1])
        h2, w2 = self.shape_half
        inside = (v < 2 * h2) & (u < 2 * w2)
        return np.unique((v[inside] // 2) * w2 + u[inside] // 2)

    def placed(self, T, region_half):
        """``(T, support, score)``: the first stage of :func:`vision.verify.verify` from one prediction on the
        halved image: ``T`` moved by its edge shift, the edge support (:meth:`edge_shift`), and
        the coarse depth score of the moved pose (:meth:`score`'s, on the halved depth and
        needle maps, against the target region's halved pixels ``region_half``,
        :meth:`half_pixels`). Moving the part parallel to the image plane leaves its predicted
        depths and normals as they were and moves its pixels by the shift (exactly at the edges'
        median depth, by the ratio of the depths elsewhere: nearly so for a part a few
        centimetres deep at most of a metre)."""
        return self.placed_many([T], region_half)[0]

    def placed_many(self, poses, region_half):
        """``[placed(T, region_half) for T in poses]``, worked out :data:`BATCH` poses at a time
        (the same answers, in a fraction of the time); ``region_half`` as :meth:`half_pixels`
        gives it (sorted, no repeats)."""
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
        out = []
        for k in range(0, len(poses), BATCH):
            out += self._placed_block(poses[k:k + BATCH], region_half)
        return out

    def _placed_block(self, poses, region_half):
        h, w = self.shape_half
        predictions = self._predict_block(poses, coarse=True, half=True)
        edges = self._edges_of(predictions) if self.near_edge is not None else [None] * len(poses)
        out, moved_pixels = [], []  # per pose: [T, support, score]; its prediction's pixels moved by the shift
        for T, (pix, z, n), pred in zip(poses, predictions, edges):
            moved, support, (dv, du) = self._shift_by(T, EDGE_REACH_PX, pred)
            out.append([moved, support, 0.0])
            if support <= 0.0:
                moved_pixels.append((pix[:0], z[:0], n[:0]))
                continue
            v, u = np.divmod(pix, w)
            v, u = v + dv, u + du
            inside = (v >= 0) & (v < h) & (u >= 0) & (u < w)  # as a prediction at the moved pose: in the image
            moved_pixels.append((v[inside] * w + u[inside], z[inside], n[inside]))
        sizes = np.array([len(m[0]) for m in moved_pixels])
        if not sizes.sum():
            return [tuple(o) for o in out]
        which = np.repeat(np.arange(len(poses)), sizes)
        pix, z, n = (np.concatenate([m[j] for m in moved_pixels]) for j in range(3))
        agree, contra = self._compare(pix, z, n, coarse=True, half=True)
        in_region = np.zeros(h * w, dtype=bool)
        in_region[region_half] = True
        agreeing, contradicting, covering = (np.bincount(which[m], minlength=len(poses))
                                             for m in (agree, contra, agree & in_region[pix]))
        for k in np.flatnonzero(sizes):
            base = (int(agreeing[k]) - VERIFY_CONTRADICTION * int(contradicting[k])) / int(sizes[k])
            covered = float(covering[k] / len(region_half)) if len(region_half) else 0.0
            out[k][2] = float(max(base, 0.0) * covered)
        return [tuple(o) for o in out]

    def predict(self, T, *, coarse=False, half=False):
        """``(pixels, z, normals)``: the predicted depth map at pose ``T`` (flat pixel indices);
        ``half``: on the image halved in each direction (:attr:`K_half`, :attr:`shape_half`)."""
        return self._predict_block(np.asarray(T, dtype=np.float64)[None], coarse=coarse, half=half)[0]

    def _predict_block(self, poses, *, coarse, half):
        """:meth:`predict` at each of ``poses`` ((B, 4, 4)), in one pass: the z-buffer of each
        pose's pixels, laid side by side."""
        points, normals, offsets = self._samples[4 if coarse else 1]
        R, t = poses[:, :3, :3], poses[:, :3, 3]
        K, (h, w) = (self.K_half, self.shape_half) if half else (self.K, self.shape)
        # a sample faces the camera (at the origin) when (R n) . (R p + t) = n . p + n . R^T t < 0: only those
        # (under half of them) are projected, each pose's in one product
        facing = np.einsum("bji,bj->bi", R, t) @ normals.T + offsets < 0
        pose, sample = np.divmod(np.flatnonzero(facing), len(points))
        M = np.empty((len(poses), 4, 3))
        M[:, :3], M[:, 3] = (K @ R).transpose(0, 2, 1), t @ K.T
        uvz = np.empty((len(sample), 3))  # K (R p + t) of each facing sample (p, 1)
        ends = np.cumsum(facing.sum(axis=1))
        for b, (a, e) in enumerate(zip(np.r_[0, ends[:-1]], ends)):
            if e > a:
                np.matmul(points[sample[a:e]], M[b], out=uvz[a:e])
        z = uvz[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.rint(uvz[:, 0] / z)
            v = np.rint(uvz[:, 1] / z)
        keep = np.flatnonzero((z > 1e-3) & (u >= 0) & (u < w) & (v >= 0) & (v < h))
        pose, sample, z = pose[keep], sample[keep], z[keep]
        pix = v[keep].astype(np.int64) * w + u[keep].astype(np.int64)
        if len(pix):
            # the z-buffer: each pose's pixels from its least to its greatest, the poses one after another
            starts = np.flatnonzero(np.r_[True, pose[1:] != pose[:-1]])
            lo, hi = np.minimum.reduceat(pix, starts), np.maximum.reduceat(pix, starts)
            base = np.concatenate([[0], np.cumsum(hi - lo + 1)[:-1]])
            span = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, len(pix)]))
            key = base[span] + pix - lo[span]
            nearest = np.full(int(base[-1] + hi[-1] - lo[-1] + 1), np.inf)
            np.minimum.at(nearest, key, z)
            won = np.flatnonzero(z == nearest[key])
            which = np.full(len(nearest), -1)
            which[key[won]] = won  # one sample per pixel (the last of exact ties), in pixel order
            which = which[which >= 0]
            pose, sample, pix, z = pose[which], sample[which], pix[which], z[which]
        bounds = np.searchsorted(pose, np.arange(len(poses) + 1))
        return [(pix[a:b], z[a:b], normals[sample[a:b]] @ Rk.T) for a, b, Rk in zip(bounds[:-1], bounds[1:], R)]

    def score(self, T, region, *, coarse=False):
        """``dict``: the verification of pose ``T`` for the target ``region`` (flat pixel indices,
        sorted): ``score`` = (agreeing less :data:`VERIFY_CONTRADICTION` times contradicting
        pixels) over the predicted pixels, times the share of the region's pixels it covers
        with agreement; 0 at worst."""
        pix, z, n = self.predict(T, coarse=coarse)
        base, agree, contra, covered = self._tally(pix, z, n, region, coarse=coarse, half=False)
        if coarse:  # a quarter of the samples leave gaps: count a region pixel next to an agreeing one
            covered = min(1.0, covered * 4 / (1 + 3 * covered)) if covered < 1 else 1.0
        return {"score": float(max(base, 0.0) * covered), "agree": len(agree), "contradict": contra,
                "predicted": len(pix), "region_covered": covered, "agreeing_pixels": agree}

    def _tally(self, pix, z, n, region, *, coarse, half):
        """``(base, agreeing, contradicting, covered)`` of a prediction (:meth:`predict`'s, on the
        full or the halved image): (agreeing less :data:`VERIFY_CONTRADICTION` times
        contradicting pixels) over the predicted ones, the agreeing pixels (flat indices), the
        number contradicting, and the share of ``region``'s pixels agreeing (:meth:`_compare`)."""
        agree, contra = self._compare(pix, z, n, coarse=coarse, half=half)
        contra = int(contra.sum())
        hit = np.zeros(self.shape_half[0] * self.shape_half[1] if half else len(self.depth), dtype=bool)
        hit[pix[agree]] = True
        covered = float(hit[region].mean()) if len(region) else 0.0
        return (int(agree.sum()) - VERIFY_CONTRADICTION * contra) / max(len(pix), 1), pix[agree], contra, covered

    def _compare(self, pix, z, n, *, coarse, half):
        """``(agree, contradict)``, per predicted pixel (flat ``pix``, depth ``z``, normal ``n``, on
        the full or the halved image): the measured depth within :data:`VERIFY_DEPTH_M` and the
        normal within :data:`VERIFY_NORMAL_DEG` where the needle map has one; the measured
        surface :data:`VERIFY_BEHIND_M` farther, or as near with another normal (module
        tolerances, times :data:`COARSE` when ``coarse``). No measured depth: neither."""
        depth, normals, solved = ((self.depth_half.ravel(), self.normals_half, self.solved_half) if half else
                                  (self.depth, self.normals, self.solved))
        zm = depth[pix]
        k = COARSE if coarse else 1.0
        with np.errstate(invalid="ignore"):
            close = np.abs(zm - z) <= k * VERIFY_DEPTH_M
            behind = zm > z + k * VERIFY_BEHIND_M
        normal_ok = ~solved[pix] | (np.einsum("ij,ij->i", normals[pix], n) >= np.cos(np.radians(k * VERIFY_NORMAL_DEG)))
        return close & normal_ok, behind | (close & ~normal_ok)

    def checked(self, T, region, *, coarse=False):
        """:meth:`score`'s ``dict`` with the edge support where ``T`` lies
        (:meth:`edge_shift` with no reach) as ``edge_support``, :meth:`score`'s own as
        ``depth_score``, and their product as ``score``."""
        support = self.edge_shift(T, reach_px=0)[1]
        v = self.score(T, region, coarse=coarse)
        v["edge_support"], v["depth_score"] = support, v["score"]
        v["score"] = v["score"] * support
        return v

    def fit_and_check(self, T, region, *, coarse=True, anchor=None, also=()):
        """``(T, check)``: ``T`` fitted (:meth:`fit`), then moved by its edge shift within
        :data:`FIT_EDGE_REACH_PX` (:meth:`edge_shift`: a stereo depth biased on one face slides
        the fit across the image by millimetres, and the edges put it back), and
        :meth:`checked` there; or, when one of the poses ``also`` checks better, that one (a fit
        can pull a right pose off by the stereo's bias)."""
        fitted = self.fit(T, coarse=coarse, anchor=anchor)
        fitted = self.edge_shift(fitted, reach_px=FIT_EDGE_REACH_PX)[0]
        v = self.checked(fitted, region, coarse=coarse)
        for other in also:
            w = self.checked(other, region, coarse=coarse)
            if w["score"] > v["score"]:
                fitted, v = np.asarray(other, dtype=np.float64), w
        return fitted, v

    def fit(self, T, *, iterations=FIT_ITERATIONS, coarse=True, anchor=None):
        """``T`` moved onto the measured depth map: a point-to-plane ICP whose pairs are the
        predicted pixels and the measured points in the same pixels (projective association),
        gated at :data:`FIT_GATE_M` and the normals' :data:`FIT_GATE_DEG`, damped as
        :func:`vision.verify.refine`; all the part's visible faces take part, not the target region's only.
        Where the needle map has a normal, the predicted normal is also pulled onto it
        (:data:`FIT_NORMAL_WEIGHT`): photometric stereo gives orientation better than stereo
        depth, which is off by millimetres on some faces.
        A fit that moves the part more than :data:`FIT_MAX_SHIFT_M` or :data:`FIT_MAX_TURN_DEG`
        from ``anchor`` (default: ``T``) is refused (``T`` comes back unchanged)."""
        Kinv = np.linalg.inv(self.K)
        h, w = self.shape
        T0 = np.asarray(T, dtype=np.float64)
        T = T0.copy()
        for _ in range(iterations):
            pix, z, n = self.predict(T, coarse=coarse)
            zm = self.depth[pix]
            ok = np.isfinite(zm) & (np.abs(zm - z) <= FIT_GATE_M)
            ok &= ~self.solved[pix] | ((self.normals[pix] * n).sum(axis=1) >= np.cos(np.radians(FIT_GATE_DEG)))
            if ok.sum() < 20:
                break
            pix, z, n, zm = pix[ok], z[ok], n[ok], zm[ok]
            uv1 = np.stack([pix % w, pix // w, np.ones(len(pix))], axis=1).astype(np.float64)
            rays = uv1 @ Kinv.T
            p, q = rays * zm[:, None], rays * z[:, None]
            A = np.hstack([np.cross(q, n), n])
            b = (n * (p - q)).sum(axis=1)
            # the needle map's normals where it has them: n_obs - n = w x n (a turn only)
            s = self.solved[pix]
            if s.any():
                ns, no = n[s], self.normals[pix[s]]
                An = np.zeros((3 * len(ns), 6))
                An[:, :3] = -FIT_NORMAL_WEIGHT * _skew(ns).reshape(-1, 3)
                A = np.vstack([A, An])
                b = np.concatenate([b, FIT_NORMAL_WEIGHT * (no - ns).ravel()])
            T, angle, shift = _damped_step(A, b, T)
            if angle < 1e-4 and shift < 1e-5:
                break
        A = T0 if anchor is None else np.asarray(anchor, dtype=np.float64)
        moved = np.linalg.norm(T[:3, 3] - A[:3, 3])
        return T if moved <= FIT_MAX_SHIFT_M and _turn_deg(T, A) <= FIT_MAX_TURN_DEG else T0


def _median(x):
    """``float``: the median of the 1-D array ``x`` (not empty), as ``np.median`` gives it, by
    a partition (``np.median``'s overhead is most of its time on a few hundred values)."""
    k = len(x) // 2
    if len(x) % 2:
        return float(np.partition(x, k)[k])
    part = np.partition(x, (k - 1, k))
    return float((part[k - 1] + part[k]) / 2)


def _skew(v):
    """``(N, 3, 3)``: the cross-product matrices of the rows of ``v`` ((N, 3); ``_skew(v)[k] @ u
    == v[k] x u``)."""
    S = np.zeros((len(v), 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return S

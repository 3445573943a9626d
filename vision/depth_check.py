"""The check of a pose against the measured maps (step 4 of :mod:`vision.recognize`, not in
the paper): :class:`DepthCheck`, the part's predicted depth map for a pose compared with the
stereo depth map and the needle map (:meth:`DepthCheck.score`), the fit of a pose to them
(:meth:`DepthCheck.fit`, a projective point-to-plane ICP pulled onto the measured normals),
its predicted edges (:meth:`DepthCheck.predicted_edges`) and the image shift that lays them on
the edge map (:meth:`DepthCheck.edge_shift`: the position along a face, which the depth cannot
give); the first stage's shift and check from one prediction (:meth:`DepthCheck.placed`), and
a fit followed by the edges (:meth:`DepthCheck.fit_and_check`). :mod:`vision.verify` chooses
among a region's hypotheses with it.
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
        # per sampling step (1: every sample, 4: the coarse quarter): samples and normals side by side,
        # their normals and n . p, contiguous
        self._samples = {step: (np.ascontiguousarray(np.hstack([self.points, self.point_normals])[::step]),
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
        import cv2

        pix, z, n = self.predict(T, coarse=True, half=True) if prediction is None else prediction
        if len(pix) < 20:
            return None
        h, w = self.shape_half
        v, u = np.divmod(pix, w)
        top, left = int(v.min()) - 1, int(u.min()) - 1
        hh, ww = int(v.max()) - top + 2, int(u.max()) - left + 2
        mask = np.zeros((hh, ww), dtype=np.uint8)
        mask[v - top, u - left] = 1
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                                borderValue=0)  # the samples' gaps
        edge = (mask > 0) & (cv2.erode(mask, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                                       borderValue=0) == 0)
        Z = np.full((hh, ww), np.nan)
        N = np.zeros((hh, ww, 3))
        Z[v - top, u - left], N[v - top, u - left] = z, n
        # a pixel no front sample fell in shows a face behind: most of its neighbours are nearer
        Zf = np.where(np.isfinite(Z), Z, np.inf)
        pad = np.pad(Zf, 1, constant_values=np.inf)
        nearer = sum((pad[1 + a:1 + a + hh, 1 + b:1 + b + ww] < Zf - EDGE_STEP_M).astype(np.int8)
                     for a in (-1, 0, 1) for b in (-1, 0, 1) if a or b)
        Z[nearer >= 5] = np.nan
        cos = np.cos(np.radians(EDGE_CREASE_DEG))
        for dv, du in ((0, 1), (1, 0)):
            a, b = (slice(0, hh - dv), slice(0, ww - du)), (slice(dv, hh), slice(du, ww))
            with np.errstate(invalid="ignore"):
                crease = ((N[a] * N[b]).sum(axis=-1) < cos) | (np.abs(Z[a] - Z[b]) > EDGE_STEP_M)
            crease &= np.isfinite(Z[a]) & np.isfinite(Z[b])
            edge[a] |= crease
        # what the scene hides (a nearer measured surface) predicts no edge
        rows, cols = np.nonzero(edge)
        zm = self.depth_half[np.clip(rows + top, 0, h - 1), np.clip(cols + left, 0, w - 1)]
        zp = Z[rows, cols]
        gap = ~np.isfinite(zp)  # an outline pixel the closing added: the nearest depth around it
        zp[gap] = cv2.erode(np.where(np.isfinite(Z), Z, np.inf).astype(np.float32), np.ones((3, 3), np.uint8),
                            borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)[rows[gap], cols[gap]]
        with np.errstate(invalid="ignore"):
            hidden = zm < zp - VERIFY_DEPTH_M
        edge[rows[hidden], cols[hidden]] = False
        kept = edge[rows, cols] & np.isfinite(zp)
        depth = float(np.median(zp[kept])) if kept.any() else float(np.nanmedian(z))
        return top, left, edge.astype(np.float32), depth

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
        import cv2

        if self.near_edge is None:  # no edge map: the depth check decides alone
            return T, 1.0, (0, 0)
        pred = self.predicted_edges(T, prediction=prediction)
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
        prediction = self.predict(T, coarse=True, half=True)
        moved, support, (dv, du) = self._shift(T, EDGE_REACH_PX, prediction)
        if support <= 0.0:
            return moved, support, 0.0
        pix, z, n = prediction
        h, w = self.shape_half
        v, u = np.divmod(pix, w)
        v, u = v + dv, u + du
        inside = (v >= 0) & (v < h) & (u >= 0) & (u < w)  # as a prediction at the moved pose: in the image
        base, _, _, covered = self._tally(v[inside] * w + u[inside], z[inside], n[inside], region_half, coarse=True,
                                          half=True)
        return moved, support, float(max(base, 0.0) * covered)

    def predict(self, T, *, coarse=False, half=False):
        """``(pixels, z, normals)``: the predicted depth map at pose ``T`` (flat pixel indices);
        ``half``: on the image halved in each direction (:attr:`K_half`, :attr:`shape_half`)."""
        pn, normals, offsets = self._samples[4 if coarse else 1]
        R, t = T[:3, :3], T[:3, 3]
        K, (h, w) = (self.K_half, self.shape_half) if half else (self.K, self.shape)
        # a sample faces the camera (at the origin) when (R n) . (R p + t) = n . p + n . R^T t < 0
        facing = pn[offsets + normals @ (R.T @ t) < 0]
        M = np.zeros((6, 6))
        M[:3, :3], M[3:, 3:] = (K @ R).T, R.T
        out = facing @ M  # K R p and R n in one product, then K (R p + t): its third column is z
        out[:, :3] += K @ t
        z = out[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.rint(out[:, 0] / z)
            v = np.rint(out[:, 1] / z)
        inside = (z > 1e-3) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        out = out[inside]
        pix, z = v[inside].astype(np.int64) * w + u[inside].astype(np.int64), out[:, 2]
        if not len(pix):
            return pix, z, out[:, 3:]
        lo = int(pix.min())
        nearest = np.full(int(pix.max()) - lo + 1, np.inf)
        np.minimum.at(nearest, pix - lo, z)  # the z-buffer
        won = np.flatnonzero(z == nearest[pix - lo])
        which = np.full(len(nearest), -1)
        which[pix[won] - lo] = won  # one sample per pixel (the last of exact ties), in pixel order
        which = which[which >= 0]
        out = out[which]
        return pix[which], out[:, 2], out[:, 3:]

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
        number contradicting, and the share of ``region``'s pixels agreeing (module tolerances,
        times :data:`COARSE` when ``coarse``)."""
        depth, normals, solved = ((self.depth_half.ravel(), self.normals_half, self.solved_half) if half else
                                  (self.depth, self.normals, self.solved))
        predicted = len(pix)
        zm = depth[pix]
        have = np.isfinite(zm)
        pix, z, n, zm = pix[have], z[have], n[have], zm[have]
        k = COARSE if coarse else 1.0
        close = np.abs(zm - z) <= k * VERIFY_DEPTH_M
        normal_ok = ~solved[pix] | ((normals[pix] * n).sum(axis=1) >= np.cos(np.radians(k * VERIFY_NORMAL_DEG)))
        agree = close & normal_ok
        contra = int(((zm > z + k * VERIFY_BEHIND_M) | (close & ~normal_ok)).sum())
        hit = np.zeros(len(depth), dtype=bool)
        hit[pix[agree]] = True
        covered = float(hit[region].mean()) if len(region) else 0.0
        return (int(agree.sum()) - VERIFY_CONTRADICTION * contra) / max(predicted, 1), pix[agree], contra, covered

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


def _skew(v):
    """``(N, 3, 3)``: the cross-product matrices of the rows of ``v`` ((N, 3); ``_skew(v)[k] @ u
    == v[k] x u``)."""
    S = np.zeros((len(v), 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return S

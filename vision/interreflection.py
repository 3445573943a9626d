"""Interreflection: the light a surface receives from the other surfaces the camera sees.

In a bin, a face is lit by the light source and by every lit face around it. The paper
names mutual illumination as what breaks photometric stereo; on our renders it is the whole
of the needle map's error (a render without interreflection, path depth 2, solves to within
0.02 deg), and it is not small: 5-9% more light than the direct term on a median part pixel
(``benchmarks/results/maps.md``).

This module estimates that light in one bounce from the camera's own view, as in shape from
interreflections (Nayar, Ikeuchi and Kanade 1991), with the observed images as the sources.
A Lambertian surface element ``q`` sends the radiance the camera measured there, ``I_k(q)``,
to every direction, so the irradiance it gives an element ``p`` of normal ``n_p`` is::

    dE_k(p) = I_k(q) * max(0, n_p . d) * max(0, -n_q . d) / r^2 * A_q,   d = (X_q - X_p) / r

where ``A_q`` is the area of the surface seen by ``q``. Dropping the clamp on ``n_p`` over
the sources in ``p``'s half-space, the sum is ``n_p . V_k(p)`` with the *irradiance vector*
``V_k(p) = sum_q I_k(q) max(0, -n_q . d) A_q d / r^2``, and the image model becomes linear
in ``g = rho n`` again: ``pi I_k(p) = g . (E_k s_k + V_k(p))`` (:func:`vision.needle.photometric_stereo`
takes ``V``). Because the sources are measured radiance, it carries all later bounces among
visible surfaces too.

What it leaves out: surfaces the camera does not see (hidden faces, undersides), occlusion
between ``p`` and ``q`` (no visibility test), and detail finer than a block (8x8 pixels by
default, about 4.5 mm on a part at the default rig; ``V`` is interpolated between block
centres). The geometry comes from the maps themselves: the stereo depth (a block's median, holes
filled from the nearest block that has one) and the needle map's normals, or where it has
none the depth map's gradient, moved onto the cone that the one light lighting the block
allows.
"""

import numpy as np

from scenes.errors import InputError


def _block_mean(a, valid, b):
    """Mean of ``a`` over the valid pixels of each ``b x b`` block, and their count."""
    H, W = valid.shape
    Hb, Wb = H // b, W // b
    v = valid[:Hb * b, :Wb * b]
    a = a[:Hb * b, :Wb * b]
    count = v.reshape(Hb, b, Wb, b).sum(axis=(1, 3))
    if a.ndim == 3:
        total = np.where(v[..., None], a, 0.0).reshape(Hb, b, Wb, b, a.shape[2]).sum(axis=(1, 3))
        with np.errstate(invalid="ignore", divide="ignore"):
            return total / count[..., None], count
    total = np.where(v, a, 0.0).reshape(Hb, b, Wb, b).sum(axis=(1, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        return total / count, count


def _fill_nearest(a, valid):
    from scipy import ndimage

    if not valid.any():
        raise InputError("depth: no finite value in the whole map; expected a depth map with some coverage")
    index = ndimage.distance_transform_edt(~valid, return_distances=False, return_indices=True)
    return a[tuple(index)]


def irradiance_vectors(images, depth, normals, solved, K, *, block=8, light_dirs=None, irradiance=None, albedo=None,
                       min_radiance=0.08):
    """The irradiance vector ``V_k`` of every pixel from the visible surfaces, per light.

    Parameters
    ----------
    images : (L, H, W) float
        Linear radiance of one camera, W/(m^2 sr), one image per light.
    depth : (H, W) float
        z-depth in that camera's frame, metres; NaN where unknown (filled from the nearest
        block that has a value).
    normals : (H, W, 3) float
        Unit normals, camera frame, where ``solved``; elsewhere the depth map's gradient is
        used.
    solved : (H, W) bool
    K : (3, 3) float
        The camera's intrinsics (OpenCV pinhole).
    block : int
        Pixels per block side: sources and receivers are blocks.
    light_dirs, irradiance, albedo : optional
        ``(L, 3)`` directions towards the lights (camera frame), ``(L,)`` W/m^2, and the
        ``(H, W)`` albedo where ``solved``. Given, a block lit by one light only (a face turned
        to one light, which shines on its neighbours under that light) gets the normal on the
        cone ``n . s_k = pi I_k / (E_k rho)`` (with the nearest solved block's albedo) closest
        to its depth-gradient normal, instead of the gradient normal itself.
    min_radiance : float
        Albedo times cosine counted as lit, for that test (as in photometric stereo).

    Returns
    -------
    (L, H, W, 3) float32
        ``V_k``, camera frame, W/m^2 (irradiance on a unit area facing along it); pixels
        beyond the last whole block row or column get the nearest block's value.
    """
    I = np.asarray(images, dtype=np.float64)
    z = np.asarray(depth, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    solved = np.asarray(solved)
    K = np.asarray(K, dtype=np.float64)
    if I.ndim != 3:
        raise InputError(f"images: shape {I.shape}; expected (L, H, W)")
    L, H, W = I.shape
    if z.shape != (H, W) or n.shape != (H, W, 3) or solved.shape != (H, W) or solved.dtype != bool:
        raise InputError(f"depth {z.shape}, normals {n.shape}, solved {solved.shape} {solved.dtype}: expected "
                         f"({H}, {W}), ({H}, {W}, 3) and ({H}, {W}) bool, matching the images")
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0:
        raise InputError(f"K: {K.tolist()!r}; expected a 3x3 pinhole matrix with a positive focal length")
    if not isinstance(block, int) or not 1 <= block <= min(H, W) // 2:
        raise InputError(f"block: {block!r}; expected an integer from 1 to {min(H, W) // 2} (two blocks a side)")
    if not np.isfinite(n[solved]).all():
        raise InputError("normals: non-finite values where solved; expected unit normals")
    b = block
    Hb, Wb = H // b, W // b
    known = np.isfinite(z) & (z > 0)
    count = known[:Hb * b, :Wb * b].reshape(Hb, b, Wb, b).sum(axis=(1, 3))
    cells = np.where(known, z, np.nan)[:Hb * b, :Wb * b].reshape(Hb, b, Wb, b).transpose(0, 2, 1, 3)
    cells = np.sort(cells.reshape(Hb, Wb, b * b), axis=-1)  # NaN last
    pick = np.maximum(count - 1, 0) // 2  # the (lower) median of the known values: an edge block keeps one surface
    zb = _fill_nearest(np.take_along_axis(cells, pick[..., None], axis=-1)[..., 0], count > 0)
    vb, ub = np.mgrid[0:Hb, 0:Wb].astype(np.float64)
    pix = np.stack([ub * b + (b - 1) / 2, vb * b + (b - 1) / 2, np.ones_like(ub)], axis=-1)
    ray = pix @ np.linalg.inv(K).T  # z = 1
    X = ray * zb[..., None]
    # Normals: the needle map's where most of the block is solved, else the depth gradient.
    grad = np.cross(np.gradient(X, axis=1), np.gradient(X, axis=0))
    grad /= np.maximum(np.linalg.norm(grad, axis=-1, keepdims=True), 1e-12)
    grad *= np.where(grad[..., 2:] > 0, -1.0, 1.0)  # towards the camera
    needle, ncount = _block_mean(np.where(solved[..., None], n, 0.0), solved, b)
    unsolved = ncount <= b * b // 4
    nb = np.where(unsolved[..., None], grad, needle)
    nb /= np.maximum(np.linalg.norm(nb, axis=-1, keepdims=True), 1e-12)
    Iblocks = I[:, :Hb * b, :Wb * b].reshape(L, Hb, b, Wb, b).mean(axis=(2, 4))
    if light_dirs is not None:
        nb = _one_light_normals(nb, unsolved, Iblocks, solved, albedo, light_dirs, irradiance, b, min_radiance)
    view = ray / np.linalg.norm(ray, axis=-1, keepdims=True)
    facing = np.maximum(np.abs(np.einsum("hwc,hwc->hw", nb, view)), 0.1)
    area = (zb / K[0, 0]) ** 2 * b * b / facing  # m^2 of surface per block
    Ib = Iblocks.reshape(L, -1)

    # Receivers: blocks with a solved pixel (the others take their nearest receiver's value,
    # for the interpolation); sources: blocks that are lit under some light.
    from scipy import ndimage

    recv = (ncount > 0).ravel()
    src = Ib.max(axis=0) > 1e-3 * max(float(Ib.max()), 1e-12)
    X = X.reshape(-1, 3)
    X = (X - X.mean(axis=0)).astype(np.float32)  # only differences matter; centred, float32 loses less
    nb = nb.reshape(-1, 3).astype(np.float32)
    area = area.ravel().astype(np.float32)
    Xr, nr, Xs, ns, As = X[recv], nb[recv], X[src], nb[src], area[src]
    r2 = (np.einsum("ic,ic->i", Xr, Xr)[:, None] + np.einsum("jc,jc->j", Xs, Xs)[None, :]
          - 2.0 * (Xr @ Xs.T))  # receiver i, source j
    np.maximum(r2, As[None, :], out=r2)  # no closer than a block's size (nor itself)
    Xn = Xr @ ns.T  # X_i . n_j
    # -(n_j . d_ij) r = X_i . n_j - X_j . n_j ;  (n_i . d_ij) r = X_j . n_i - X_i . n_i
    w = np.maximum(Xn - np.einsum("jc,jc->j", Xs, ns)[None, :], 0.0)
    w *= (Xs @ nr.T).T > np.einsum("ic,ic->i", Xr, nr)[:, None]
    w /= r2 * r2  # cos_q / r^2 and d = (X_j - X_i) / r, over the r in cos_q
    both = recv & src  # a block is not its own source
    w[np.cumsum(recv)[both] - 1, np.cumsum(src)[both] - 1] = 0.0
    la = (Ib[:, src] * As).astype(np.float32)  # (L, sources)
    sums = w @ np.concatenate([la.T, (la[:, :, None] * Xs[None]).transpose(1, 0, 2).reshape(-1, 3 * L)], axis=1)
    V = np.zeros((L, Hb * Wb, 3), dtype=np.float32)
    V[:, recv] = sums[:, L:].reshape(-1, L, 3).transpose(1, 0, 2) - sums[:, :L].T[..., None] * Xr[None]
    if recv.any() and not recv.all():  # blocks without a solved pixel: their nearest receiver's (interpolation only)
        index = ndimage.distance_transform_edt(~recv.reshape(Hb, Wb), return_distances=False, return_indices=True)
        V = V.reshape(L, Hb, Wb, 3)[:, index[0], index[1]].reshape(L, Hb * Wb, 3)
    return _upsample(V.reshape(L, Hb, Wb, 3), H, W, b)


def _one_light_normals(nb, unsolved, Iblocks, solved, albedo, light_dirs, irradiance, b, min_radiance):
    """Normals of the unsolved blocks lit by exactly one light, moved onto that light's cone."""
    L = Iblocks.shape[0]
    S = np.asarray(light_dirs, dtype=np.float64)
    E = np.asarray(irradiance, dtype=np.float64).reshape(-1)
    rho = np.asarray(albedo, dtype=np.float64) if albedo is not None else None
    if S.shape != (L, 3) or E.shape != (L,) or rho is None or rho.shape != solved.shape:
        raise InputError(f"light_dirs {S.shape}, irradiance {E.shape}, albedo "
                         f"{None if rho is None else rho.shape}: expected ({L}, 3), ({L},) and {solved.shape}, "
                         "all three together")
    ok = solved & np.isfinite(rho)
    if not ok.any():
        return nb
    rb, rc = _block_mean(np.where(ok, rho, 0.0), ok, b)
    rb = _fill_nearest(rb, rc > 0)
    shaded = np.pi * Iblocks / E[:, None, None]  # albedo times cosine, where lit
    lit = shaded >= min_radiance
    one = unsolved & (lit.sum(axis=0) == 1)
    k = np.argmax(lit, axis=0)
    s_k = S[k]
    c = np.clip(np.take_along_axis(shaded, k[None], axis=0)[0] / np.maximum(rb, 1e-3), 0.0, 1.0)
    g = nb - np.einsum("hwc,hwc->hw", nb, s_k)[..., None] * s_k
    g /= np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-12)
    cone = c[..., None] * s_k + np.sqrt(1.0 - c**2)[..., None] * g
    return np.where(one[..., None], cone, nb)


def _upsample(V, H, W, b):
    import cv2

    L, Hb, Wb, _ = V.shape
    out = np.empty((L, H, W, 3), dtype=np.float32)
    for k in range(L):
        up = cv2.resize(V[k], (Wb * b, Hb * b), interpolation=cv2.INTER_LINEAR)
        out[k] = np.pad(up, ((0, H - Hb * b), (0, W - Wb * b), (0, 0)), mode="edge")
    return out

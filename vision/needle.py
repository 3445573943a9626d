"""The needle map: surface orientation and albedo from three images by photometric stereo.

Woodham's three-light photometric stereo. Under a distant light ``k`` of irradiance ``E_k``
from the unit direction ``s_k`` (towards the light), a Lambertian surface of albedo ``rho``
and unit normal ``n`` has radiance ``I_k = rho E_k / pi * (n . s_k)`` where the light reaches
it. With three lights in independent directions, ``g = rho n`` solves the 3x3 system
``S g = pi I / E`` (rows of ``S`` are the ``s_k``), so ``rho = |g|`` and ``n = g / rho``.

A pixel is solved only where the equations hold: every image is bright enough to be lit
(``min_radiance``: a shadow gets interreflected light only, far dimmer than direct light),
the normal found faces the camera and every light (``max_incidence_deg``), and the albedo
is plausible. The binary map of the paper is the mask of solved pixels.

Shadows are not black: light bounced off lit faces reaches them, and ``min_radiance`` trades
solved lit pixels against solved shadow. On one 28-part mixed scene at ``default`` quality
(camera 0, part pixels), 0.02 solved 99.8% of the pixels truly lit by all three lights but
35% of what it solved lay in shadow; 0.08 (the default) 96.8% and 17%; 0.12 88% and 4%
(plain photometric stereo, before the correction below). The same interreflected light
biases the normals of lit pixels, where a sphere over a black floor comes out within 1 deg
(``tests/vision/test_needle.py``): given ``indirect``, the irradiance vectors of that light
(:mod:`vision.interreflection`), each pixel solves with it taken out, and the lit test sees
the direct light only (``benchmarks/results/maps.md`` has both over 10 scenes). The
camera-facing test uses the optical axis, not each pixel's ray (up to 12 deg apart at the
image corners).
"""

from dataclasses import dataclass

import numpy as np

from scenes.errors import InputError


@dataclass(frozen=True, eq=False)
class NeedleMap:
    """Orientation and albedo per pixel, in the camera frame (OpenCV: x right, y down, z forward).

    Attributes
    ----------
    normals : (H, W, 3) float32
        Unit normals pointing out of the surface (towards the camera: negative z); 0 where
        not solved.
    albedo : (H, W) float32
        Lambertian reflectance; NaN where not solved.
    solved : (H, W) bool
        The binary map: where the orientation was determined.
    """

    normals: np.ndarray
    albedo: np.ndarray
    solved: np.ndarray


def photometric_stereo(images, light_dirs, irradiance, *, indirect=None, min_radiance=0.08,
                       max_incidence_deg=85.0, albedo_range=(0.02, 1.2)):
    """Woodham's photometric stereo with three distant lights.

    Parameters
    ----------
    images : (3, H, W) float
        Linear radiance, W/(m^2 sr), one image per light (``sim`` images of one camera).
    light_dirs : (3, 3) float
        Row ``k``: unit vector towards light ``k``, in the camera frame.
    irradiance : (3,) float
        W/m^2 of each light on a surface square to it.
    indirect : (3, H, W, 3) float, optional
        Irradiance vectors ``V_k`` of the light reflected onto each pixel by other surfaces
        (:func:`vision.interreflection.irradiance_vectors`), camera frame, W/m^2. Given, each
        pixel solves ``pi I_k = g . (E_k s_k + V_k)``, and the lit test applies to the direct
        term ``g . s_k`` alone, so a shadow lit only by its neighbours is not solved.
    min_radiance : float
        The least albedo times cosine, ``pi I_k / E_k`` (the direct part of it when
        ``indirect`` is given), counted as lit; a darker pixel under any light is not solved.
    max_incidence_deg : float
        Largest angle between the normal found and a light, or the viewing direction.
    albedo_range : (2,) float
        Albedo outside it means the pixel broke the model (an interreflection hot spot, a
        shadow edge); it is not solved.

    Returns
    -------
    NeedleMap
    """
    I = _as_images(images)
    S = _as_lights(light_dirs, I.shape[0])
    E = np.asarray(irradiance, dtype=np.float64).reshape(-1)
    if E.shape != (I.shape[0],) or not np.isfinite(E).all() or (E <= 0).any():
        raise InputError(f"irradiance: {np.asarray(irradiance).tolist()!r}; expected {I.shape[0]} positive W/m^2")
    det = np.linalg.det(S)
    if abs(det) < 1e-3:
        raise InputError(f"light_dirs: determinant {det:.3g}; expected three independent directions")
    L, H, W = I.shape
    shaded = np.pi * I.reshape(L, -1) / E[:, None]  # rho * cos per light, (3, H*W)
    if indirect is None:
        g = np.linalg.solve(S, shaded).T  # (H*W, 3): rho * n
        direct = shaded
    else:
        V = np.asarray(indirect, dtype=np.float64)
        if V.shape != (L, H, W, 3) or not np.isfinite(V).all():
            raise InputError(f"indirect: shape {V.shape}; expected finite ({L}, {H}, {W}, 3), one irradiance "
                             "vector per light and pixel")
        rows = S[:, None, :] + V.reshape(L, -1, 3) / E[:, None, None]  # (3, H*W, 3)
        A = np.moveaxis(rows, 0, 1)  # (H*W, 3 lights, 3)
        singular = np.abs(np.linalg.det(A)) < 1e-6
        A[singular] = S
        g = np.linalg.solve(A, shaded.T[..., None])[..., 0]
        direct = (g @ S.T).T
    rho = np.linalg.norm(g, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = g / rho[:, None]
    cos_min = np.cos(np.radians(max_incidence_deg))
    ok = (direct >= min_radiance).all(axis=0)
    ok &= (n @ S.T >= cos_min).all(axis=1)  # faces every light it is lit by
    ok &= -n[:, 2] >= cos_min  # faces the camera (its z points away from the camera)
    ok &= (rho >= albedo_range[0]) & (rho <= albedo_range[1])
    normals = np.where(ok[:, None], n, 0.0).astype(np.float32).reshape(H, W, 3)
    albedo = np.where(ok, rho, np.nan).astype(np.float32).reshape(H, W)
    return NeedleMap(normals, albedo, ok.reshape(H, W))


def _as_images(images):
    I = np.asarray(images)
    if I.ndim != 3 or I.shape[0] != 3:
        raise InputError(f"images: shape {I.shape}; expected (3, H, W), one linear image per light")
    if not np.issubdtype(I.dtype, np.floating):
        raise InputError(f"images: dtype {I.dtype}; expected linear float radiance (not 8-bit display images)")
    I = I.astype(np.float64)
    if not np.isfinite(I).all():
        raise InputError(f"images: {int((~np.isfinite(I)).sum())} non-finite values; expected finite radiance")
    if (I < 0).any():
        raise InputError(f"images: {int((I < 0).sum())} negative values; expected radiance >= 0")
    return I


def _as_lights(light_dirs, count):
    S = np.asarray(light_dirs, dtype=np.float64)
    if S.shape != (count, 3):
        raise InputError(f"light_dirs: shape {S.shape}; expected ({count}, 3), one direction per image")
    if not np.isfinite(S).all() or not np.allclose(np.linalg.norm(S, axis=1), 1.0, atol=1e-6):
        raise InputError(f"light_dirs: {S.tolist()!r}; expected finite unit vectors")
    return S


def angular_error_deg(normals, truth):
    """``(N,) float64`` angle between corresponding unit normals ((N, 3) each), degrees."""
    a, b = np.asarray(normals, dtype=np.float64), np.asarray(truth, dtype=np.float64)
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))

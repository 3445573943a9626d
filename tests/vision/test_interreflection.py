"""Interreflection from the visible surfaces, against a view factor known in closed form."""

import math

import numpy as np
import pytest

from scenes.errors import InputError
from vision.interreflection import irradiance_vectors
from vision.needle import photometric_stereo

L_HALF, Y_HALF, Z0 = 0.2, 0.05, 0.5  # groove length / 2, half opening, depth of its bottom line


def perpendicular_plates_view_factor(h, w, l):
    """View factor from a plate of width w to a plate of width h sharing an edge of length l at
    90 deg (Howell's catalogue, C-14)."""
    H, W = h / l, w / l
    a = W * math.atan(1 / W) + H * math.atan(1 / H) - math.hypot(H, W) * math.atan(1 / math.hypot(H, W))
    b = ((1 + W**2) * (1 + H**2) / (1 + W**2 + H**2)
         * (W**2 * (1 + W**2 + H**2) / ((1 + W**2) * (W**2 + H**2))) ** (W**2)
         * (H**2 * (1 + H**2 + W**2) / ((1 + H**2) * (H**2 + W**2))) ** (H**2))
    return (a + math.log(b) / 4) / (math.pi * W)


def groove(H=240, W=320, f=330.0):
    """A 90 deg V-groove along x opening towards a camera at the origin looking along +z: face A
    (y < 0) and face B (y > 0), each 45 deg from the view, in front of a far black background."""
    K = np.array([[f, 0, (W - 1) / 2], [0, f, (H - 1) / 2], [0, 0, 1]])
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    ray = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T
    z = np.full((H, W), 5.0)
    normals = np.tile([0.0, 0.0, -1.0], (H, W, 1))
    face = np.full((H, W), -1)
    for k, (n, sign) in enumerate((((0, 1, -1), -1), ((0, -1, -1), 1))):
        n = np.array(n) / math.sqrt(2)
        zk = (n @ [0, 0, Z0]) / (ray @ n)
        X = ray * zk[..., None]
        hit = (np.abs(X[..., 0]) <= L_HALF) & (sign * X[..., 1] >= 0) & (np.abs(X[..., 1]) <= Y_HALF) & (zk < z)
        z[hit], normals[hit], face[hit] = zk[hit], n, k
    return K, z, normals, face


def test_irradiance_from_a_lit_face_of_a_groove_matches_the_view_factor():
    K, z, normals, face = groove()
    images = np.zeros((1,) + z.shape)
    images[0][face == 1] = 1.0  # face B glows with radiance 1 under the one light; face A is dark
    V = irradiance_vectors(images, z, normals, face >= 0, K, block=4)
    received = np.einsum("hwc,hwc->hw", V[0], normals)[face == 0].mean()
    width = Y_HALF * math.sqrt(2)
    expected = math.pi * perpendicular_plates_view_factor(width, width, 2 * L_HALF)
    assert received == pytest.approx(expected, rel=0.1)
    # the lit face receives nothing from the dark one (but for the blocks that straddle the
    # fold, whose light is interpolated, the blocks at the face's outer border, which take the
    # median depth of face and background, and float32 rounding between coplanar blocks)
    from scipy import ndimage

    far = (face == 1) & ~ndimage.binary_dilation(face == 0, iterations=12)
    back = np.abs(np.einsum("hwc,hwc->hw", V[0], normals)[far])
    assert back.mean() < 1e-3 * received and back.max() < 0.05 * received
    # linear in the sources' radiance (to float32 rounding, which the sums amplify where sources are near)
    V2 = irradiance_vectors(2.5 * images, z, normals, face >= 0, K, block=4)
    assert np.allclose(V2, 2.5 * V, rtol=1e-2, atol=1e-3 * np.abs(V2).max())


def test_photometric_stereo_with_the_interreflection_taken_out_recovers_the_faces():
    # Render the groove under three lights with one bounce of interreflection, using the same
    # model, and check that taking V out recovers the normals and albedo that plain
    # photometric stereo gets wrong.
    K, z, normals, face = groove()
    zen = math.radians(30)
    S = np.array([[math.sin(zen) * math.cos(a), math.sin(zen) * math.sin(a), -math.cos(zen)]
                  for a in np.radians([90, 210, 330])])  # towards the lights, camera frame
    E = np.full(3, math.pi)
    rho = 0.6
    direct = rho / math.pi * E[:, None, None] * np.clip(np.einsum("hwc,kc->khw", normals, S), 0, None)
    direct[:, face < 0] = 0.0
    V = irradiance_vectors(direct, z, normals, face >= 0, K, block=4)
    images = direct + rho / math.pi * np.einsum("khwc,hwc->khw", V, normals) * (face >= 0)
    A = face == 0
    plain = photometric_stereo(images, S, E)
    fixed = photometric_stereo(images, S, E, indirect=V)
    err = lambda nm: np.degrees(np.arccos(np.clip(np.einsum("ic,ic->i", nm.normals[A & nm.solved], normals[A & nm.solved]), -1, 1)))
    assert np.median(err(plain)) > 2.0
    assert np.median(err(fixed)) < 0.05 and fixed.solved[A].mean() > 0.95
    assert np.nanmedian(fixed.albedo[A]) == pytest.approx(rho, rel=1e-4)


def test_bad_inputs_are_refused():
    K, z, normals, face = groove(60, 80, 80.0)
    images = np.zeros((3,) + z.shape)
    with pytest.raises(InputError, match="expected \\(L, H, W\\)"):
        irradiance_vectors(images[0], z, normals, face >= 0, K)
    with pytest.raises(InputError, match="matching the images"):
        irradiance_vectors(images, z[:10], normals, face >= 0, K)
    with pytest.raises(InputError, match="K:"):
        irradiance_vectors(images, z, normals, face >= 0, np.eye(2))
    with pytest.raises(InputError, match="block"):
        irradiance_vectors(images, z, normals, face >= 0, K, block=0)
    with pytest.raises(InputError, match="no finite value"):
        irradiance_vectors(images, np.full_like(z, np.nan), normals, face >= 0, K)
    with pytest.raises(InputError, match="indirect: shape"):
        photometric_stereo(images + 0.1, np.eye(3), np.ones(3), indirect=np.zeros((3, 2, 2, 3)))


def test_a_block_lit_by_one_light_gets_a_normal_on_that_lights_cone():
    from vision.interreflection import _one_light_normals

    b, Hb, Wb = 4, 2, 3
    S = np.array([[0.0, 0.6, -0.8], [0.52, -0.3, -0.8], [-0.52, -0.3, -0.8]])
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    E = np.full(3, math.pi)
    unit = np.array([0.0, 0.0, -1.0])
    gradient = np.tile(unit, (Hb, Wb, 1))  # the depth map says: facing the camera
    solved = np.zeros((Hb * b, Wb * b), bool)
    solved[:b, :b] = True  # one solved block gives the albedo
    albedo = np.where(solved, 0.5, np.nan)
    cos = 0.3
    I = np.zeros((3, Hb, Wb))
    I[0] = 0.5 * cos  # lit by light 0 only: rho cos E / pi
    unsolved = ~solved[::b, ::b]
    n = _one_light_normals(gradient, unsolved, I, solved, albedo, S, E, b, 0.08)
    assert np.allclose(n[unsolved] @ S[0], cos)
    assert np.allclose(np.linalg.norm(n, axis=-1), 1.0)
    # on the cone, the normal nearest the gradient's: in the plane of s_0 and the gradient
    assert np.allclose(np.cross(S[0], unit) @ n[unsolved].T, 0.0, atol=1e-12)
    assert np.allclose(n[~unsolved], unit)  # solved blocks keep theirs
    I[1] = 0.5 * 0.4  # lit by two lights: left alone
    assert np.allclose(_one_light_normals(gradient, unsolved, I, solved, albedo, S, E, b, 0.08), gradient)

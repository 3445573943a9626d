#!/usr/bin/env python3
"""Independent 'known answer' mass properties for five CAD test parts.

No mesh library is used: every part is written as a signed sum of primitives
(boxes, cylinders, a spherical cap and, for the T-pipe, the intersection of
two perpendicular cylinders), each with closed-form (or, for the cylinder
intersection, exact-cross-section 1-D quadrature) moments:

    V = integral dV,   m1 = integral r dV,   S = integral r r^T dV  (about origin)

Moments are additive, so union/difference is plain addition/subtraction once
overlaps are handled by inclusion-exclusion. At the end
    com = m1 / V,   C = S - V com com^T,   I = trace(C) Id - C
which is I = integral (|r|^2 Id - r r^T) dV about the COM (unit density).

Checks: every part is re-integrated by a deterministic 0.25 mm midpoint voxel
grid over its implicit (point-membership) description; the T-pipe is also
re-integrated by an independent z/y-slice quadrature (t_pipe_zslices).

Units: geometry is worked in mm; the output is in SI (m^3, m, m^5).
Run:  python3 tests/data/derive_parts_reference.py   (numpy only)
"""
import functools
import json
import os

import numpy as np

PI = np.pi


class M:
    """Moments (V, m1, S) about the design-frame origin, in mm units."""

    def __init__(self, V=0.0, m1=None, S=None):
        self.V = float(V)
        self.m1 = np.zeros(3) if m1 is None else np.asarray(m1, float)
        self.S = np.zeros((3, 3)) if S is None else np.asarray(S, float)

    def __add__(self, o):
        return M(self.V + o.V, self.m1 + o.m1, self.S + o.S)

    def __sub__(self, o):
        return M(self.V - o.V, self.m1 - o.m1, self.S - o.S)


def shifted(V, c, S_local):
    """Parallel-axis theorem for the second moment r r^T: S_origin = S_c + V c c^T."""
    c = np.asarray(c, float)
    return M(V, V * c, S_local + V * np.outer(c, c))


# ---------------------------------------------------------------- primitives
def box(lo, hi):
    """Solid box [lo, hi]. About its centre: integral x'^2 dV = V Lx^2 / 12 etc."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    L = hi - lo
    V = L.prod()
    return shifted(V, (lo + hi) / 2, np.diag(V * L ** 2 / 12.0))


def cyl(axis, centre, R, t0, t1):
    """Solid circular cylinder, radius R, axis parallel to 'x'/'y'/'z',
    axis passing through `centre` (a 3-vector; its axial component is ignored),
    axial extent [t0, t1]. About its centroid: each transverse coordinate has
    integral u^2 dV = V R^2 / 4, the axial one V L^2 / 12."""
    k, L = "xyz".index(axis), t1 - t0
    V = PI * R * R * L
    d, c = np.full(3, V * R * R / 4.0), np.array(centre, float)
    d[k], c[k] = V * L * L / 12.0, (t0 + t1) / 2.0
    return shifted(V, c, np.diag(d))


def cap_z(R, zc, t0):
    """Part of the ball |r - (0,0,zc)| <= R with z - zc >= t0 (a spherical cap).
    Slice at t = z - zc is a disc of radius^2 = R^2 - t^2, so every moment is a
    polynomial integral in t (done exactly with numpy.polynomial):
      V = int pi (R^2 - t^2) dt,   int z dV = int (zc + t) pi (R^2 - t^2) dt,
      int z^2 dV = int (zc + t)^2 pi (R^2 - t^2) dt,
      int x^2 dV = int y^2 dV = int pi (R^2 - t^2)^2 / 4 dt  (disc: pi r^4 / 4)."""
    P = np.polynomial.Polynomial
    area = P([R * R, 0.0, -1.0]) * PI          # pi (R^2 - t^2)
    z = P([zc, 1.0])

    def I(p):                                   # exact integral over [t0, R]
        return p.integ()(R) - p.integ()(t0)

    V = I(area)
    Sxx = I(area * P([R * R, 0.0, -1.0]) / 4.0)
    return M(V, [0, 0, I(area * z)], np.diag([Sxx, Sxx, I(area * z * z)]))


leggauss = functools.lru_cache(None)(np.polynomial.legendre.leggauss)


def sine_gl(a, b, n):
    """n-point Gauss-Legendre on [a,b] after y = mid + half*sin(pi u/2): clusters
    nodes at the ends so sqrt-type end behaviour (circle edges) becomes smooth."""
    u, w = leggauss(n)
    return ((a + b) / 2 + (b - a) / 2 * np.sin(PI * u / 2),
            w * (b - a) / 2 * PI / 2 * np.cos(PI * u / 2))


def half_bicylinder(R1, R2, n=96):
    """{y^2 + z^2 <= R1^2} & {x^2 + y^2 <= R2^2} & {z >= 0}, with R2 <= R1
    (an x-axis cylinder R1 meeting a z-axis cylinder R2, upper half only).
    For fixed y (|y| <= R2) the cross-section is EXACTLY the rectangle
        |x| <= a(y) = sqrt(R2^2 - y^2),   0 <= z <= b(y) = sqrt(R1^2 - y^2),
    so the x/z moments of each slice are analytic:
        V = int 2ab dy,  int z = int a b^2 dy,  int x^2 = int (2/3) a^3 b dy,
        int y^2 = int 2 a b y^2 dy,  int z^2 = int (2/3) a b^3 dy,
    and all other first/product moments vanish by symmetry (x -> -x, y -> -y).
    These are elliptic-type integrals (no elementary closed form). The sine-mapped
    rule (y = R2 sin th, so a = R2 cos th) removes the sqrt end singularity and
    Gauss-Legendre converges exponentially (main() checks n vs 4n: ~1e-15).
    """
    y, w = sine_gl(-R2, R2, n)
    a, b = np.sqrt(np.clip(R2 * R2 - y * y, 0, None)), np.sqrt(R1 * R1 - y * y)
    S = np.diag([np.sum(w * 2 / 3 * a ** 3 * b), np.sum(w * 2 * a * b * y * y),
                 np.sum(w * 2 / 3 * a * b ** 3)])
    return M(np.sum(w * 2 * a * b), [0, 0, np.sum(w * a * b * b)], S)


# ---------------------------------------------------------------- the parts
def part_holed_block():
    return (box([-30, -20, 0], [30, 20, 24])
            - box([5, -20, 12], [30, 20, 24])            # step: right side 12 tall
            - cyl("z", [-12.5, 0, 0], 7, 0, 24))          # lies wholly in x<5


def part_l_bracket():
    return (box([0, 0, 0], [60, 30, 8])                  # horizontal leg
            + box([0, 0, 0], [8, 30, 45])                # vertical leg
            - box([0, 0, 0], [8, 30, 8])                 # overlap counted once
            - cyl("z", [38, 15, 0], 4, 0, 8)             # x in [34,42]: only in h-leg
            - cyl("x", [0, 15, 30], 4, 0, 8))            # z in [26,34]: only in v-leg


def part_t_pipe(n=96):
    # Solid = (MO u BO) \ (MB u BB) and MB u BB lies inside MO u BO, so
    # m(solid) = m(MO) + m(BO) - m(MO n BO) - [m(MB) + m(BB) - m(MB n BB)].
    # MO n BO and MB n BB are upper half bicylinders (BO, BB start at z=0, and
    # the branch's |x| <= 12 is inside the main pipe's x-range [-45,45]).
    MO = cyl("x", [0, 0, 0], 15, -45, 45)
    MB = cyl("x", [0, 0, 0], 11, -45, 45)
    BO = cyl("z", [0, 0, 0], 12, 0, 45)
    BB = cyl("z", [0, 0, 0], 8, 0, 45)
    return (MO + BO - half_bicylinder(15, 12, n)) - (MB + BB - half_bicylinder(11, 8, n))


def part_flanged_cylinder():
    return (cyl("z", [0, 0, 0], 30, 0, 8)                # flange
            + cyl("z", [0, 0, 0], 15, 8, 50)             # shaft above the flange
            - cyl("z", [0, 0, 0], 6, 0, 50))             # through bore


CAP_R = 16.0
CAP_H0 = np.sqrt(16.0 ** 2 - 12.0 ** 2)                  # sqrt(112): base radius 12
CAP_ZC = 26.0 - CAP_H0


def part_knob_plate():
    m = box([-25, -25, 0], [25, 25, 8])
    for sx, sy in [(1, 1), (1, -1), (-1, 1), (-1, -1)]:      # four R3 through holes
        m = m - cyl("z", [17 * sx, 17 * sy, 0], 3, 0, 8)
    return (m + cyl("z", [0, 0, 0], 12, 8, 26)            # boss, sits on plate top
            + cap_z(CAP_R, CAP_ZC, CAP_H0))               # cap above z = 26


# ----------------------------------- implicit descriptions for the voxel check
def inside_holed_block(x, y, z):
    body = (np.abs(x) <= 30) & (np.abs(y) <= 20) & (z >= 0) & (z <= 24)
    step = (x >= 5) & (z >= 12)
    hole = (x + 12.5) ** 2 + y ** 2 <= 49
    return body & ~step & ~hole


def inside_l_bracket(x, y, z):
    yy = (y >= 0) & (y <= 30)
    h = (x >= 0) & (x <= 60) & (z >= 0) & (z <= 8)
    v = (x >= 0) & (x <= 8) & (z >= 0) & (z <= 45)
    h1 = ((x - 38) ** 2 + (y - 15) ** 2 <= 16) & (z <= 8)
    h2 = ((y - 15) ** 2 + (z - 30) ** 2 <= 16) & (x <= 8)
    return yy & (h | v) & ~h1 & ~h2


def inside_t_pipe(x, y, z):
    rm, rb = y * y + z * z, x * x + y * y
    inx, inz = np.abs(x) <= 45, (z >= 0) & (z <= 45)
    outer = (inx & (rm <= 225)) | (inz & (rb <= 144))
    bore = (inx & (rm <= 121)) | (inz & (rb <= 64))
    return outer & ~bore


def inside_flanged_cylinder(x, y, z):
    r2 = x * x + y * y
    return (((z <= 8) & (r2 <= 900)) | (r2 <= 225)) & (z >= 0) & (z <= 50) & (r2 > 36)


def inside_knob_plate(x, y, z):
    plate = (np.abs(x) <= 25) & (np.abs(y) <= 25) & (z >= 0) & (z <= 8)
    holes = (np.abs(x) - 17) ** 2 + (np.abs(y) - 17) ** 2 <= 9
    boss = (x * x + y * y <= 144) & (z >= 8) & (z <= 26)
    cap = (z >= 26) & (x * x + y * y + (z - CAP_ZC) ** 2 <= CAP_R ** 2)
    return (plate & ~holes) | boss | cap


def t_pipe_zslices(n):
    """Second, independent T-pipe integration (no inclusion-exclusion, no
    bicylinder formula): at each (y,z) the solid's x-set is exactly
    Li < |x| <= Lo, with Lo/Li the half-lengths of the outer/bore unions
    (45 inside the main circle, sqrt(R^2-y^2) inside the branch, else 0), so the
    x-moments are analytic; y and z are integrated by sine-mapped Gauss-Legendre,
    split at every kink (y: +-8, +-12, circle edges; z: 0, +-8, +-11, +-12, +-15)."""
    m = M()
    zk = [-15, -12, -11, -8, 0, 8, 11, 12, 15, 45]
    for z0, z1 in zip(zk[:-1], zk[1:]):
        for z, wz in zip(*sine_gl(z0, z1, n)):
            yk = {-15.0, -12.0, -8.0, 8.0, 12.0, 15.0}
            yk |= {s * np.sqrt(R * R - z * z) for R in (11, 15) if abs(z) < R for s in (-1, 1)}
            yk = sorted(yk)
            y, wy = map(np.concatenate, zip(*[sine_gl(a, b, n) for a, b in zip(yk[:-1], yk[1:])]))
            rm, br = y * y + z * z, z >= 0
            Lo = np.where(rm <= 225, 45.0, np.where(br, np.sqrt(np.clip(144 - y * y, 0, None)), 0))
            Li = np.where(rm <= 121, 45.0, np.where(br, np.sqrt(np.clip(64 - y * y, 0, None)), 0))
            L1, L3 = 2 * (Lo - Li), 2 * (Lo ** 3 - Li ** 3) / 3      # int dx, int x^2 dx
            w = wz * wy
            Syz = z * np.sum(w * y * L1)
            m = m + M(np.sum(w * L1), [0, np.sum(w * y * L1), z * np.sum(w * L1)],
                      [[np.sum(w * L3), 0, 0], [0, np.sum(w * y * y * L1), Syz],
                       [0, Syz, z * z * np.sum(w * L1)]])
    return m


def voxel_moments(inside, lo, hi, h=0.25):
    """Midpoint-rule voxel integration of V, m1, S over the bounding box."""
    axes = [np.arange(l + h / 2, u, h) for l, u in zip(lo, hi)]
    X, Y = np.meshgrid(axes[0], axes[1], indexing="ij")
    m, dv = M(), h ** 3
    for z in axes[2]:
        k = inside(X, Y, np.full_like(X, z))
        P = np.stack([X[k], Y[k], np.full(k.sum(), z)])
        m = m + M(k.sum() * dv, P.sum(1) * dv, (P @ P.T) * dv)
    return m


# ---------------------------------------------------------------- driver
def finish(m):
    """Volume, COM and the inertia tensor about the COM (unit density), mm units."""
    com = m.m1 / m.V
    C = m.S - m.V * np.outer(com, com)
    return m.V, com, np.trace(C) * np.eye(3) - C


PARTS = {
    # name: (moment builder, implicit solid, bbox lo mm, bbox hi mm, note)
    "holed_block": (part_holed_block, inside_holed_block, [-30, -20, 0], [30, 20, 24],
                    "60x40x24 box, 25x40x12 step removed at x>5,z>12, R7 through-hole "
                    "along z at (x=-12.5,y=0)"),
    "l_bracket": (part_l_bracket, inside_l_bracket, [0, 0, 0], [60, 30, 45],
                  "L of 60x30x8 leg and 8x30x45 leg (overlap once), R4 z-hole at "
                  "(38,15), R4 x-hole at (y=15,z=30)"),
    "t_pipe": (part_t_pipe, inside_t_pipe, [-45, -15, -15], [45, 15, 45],
               "x-pipe R15/R11 over x in [-45,45] with z-branch R12/R8 over z in "
               "[0,45]; cylinder intersections by exact-slice Gauss-Legendre quadrature"),
    "flanged_cylinder": (part_flanged_cylinder, inside_flanged_cylinder,
                         [-30, -30, 0], [30, 30, 50],
                         "R30x8 flange + R15 shaft to z=50, R6 through bore"),
    "knob_plate": (part_knob_plate, inside_knob_plate, [-25, -25, 0],
                   [25, 25, 26 + CAP_R - CAP_H0],
                   "50x50x8 plate, four R3 holes at (+-17,+-17), R12 boss z 8..26, "
                   "R16 spherical cap (base R12) on top"),
}


def main():
    # the only numerical-quadrature pieces (T-pipe): self-convergence, then an
    # independent slice integration of the whole T-pipe
    a, b = part_t_pipe(96), part_t_pipe(384)
    conv = max(abs(a.V - b.V) / b.V, np.max(np.abs(a.S - b.S)) / np.max(np.abs(b.S)))
    print(f"t_pipe quadrature convergence (96 vs 384 GL nodes): {conv:.2e} relative")
    assert conv < 1e-9
    (Vs, _, _), (Vs2, cs2, Is2) = finish(t_pipe_zslices(96)), finish(t_pipe_zslices(192))
    Vb, cb, Ib = finish(b)
    zs = max(abs(Vs2 - Vb) / Vb, np.max(np.abs(Is2 - Ib)) / np.max(np.abs(Ib)))
    print(f"t_pipe z-slice quadrature vs bicylinder decomposition: {zs:.2e} relative, "
          f"com_z diff {abs(cs2[2] - cb[2]):.1e} mm (z-slice 96 vs 192 nodes: "
          f"{abs(Vs - Vs2) / Vs2:.1e})")
    assert zs < 1e-8

    out = {"_about": (
        "Independent closed-form mass properties (no mesh library). Each part is a "
        "signed sum of primitives (boxes, cylinders, spherical cap, and for t_pipe "
        "cylinder-cylinder intersections integrated by exact rectangular y-slices with "
        "Gauss-Legendre quadrature, converged to ~1e-15, and cross-checked to ~1e-10 "
        "by an independent z/y-slice quadrature). Moments combined by "
        "inclusion-exclusion and the parallel-axis theorem; all parts checked against "
        "a 0.25 mm midpoint voxel integration (agreement better than 0.4%). Units: volume_m3 in m^3; com_m in m in the design "
        "frame; inertia_per_density_m5 = integral (|r|^2 I - r r^T) dV about the COM, "
        "design-frame axes, unit density (kg m^2 per kg/m^3 = m^5); bbox_mm in mm. "
        "Generated by tests/data/derive_parts_reference.py.")}
    worst = 0.0
    for name, (build, inside, lo, hi, note) in PARTS.items():
        V, com, I = finish(build())
        Vv, comv, Iv = finish(voxel_moments(inside, lo, hi))
        # voxel error is lattice noise, largest (~0.3%) for t_pipe, whose x-axis
        # circles are extruded along grid lines (error ~0.02% at h = 0.1 mm)
        dV, dc = abs(Vv - V) / V, np.max(np.abs(comv - com))          # -, mm
        dI = np.max(np.abs(Iv - I)) / np.max(np.abs(I))
        worst = max(worst, dV, dI)
        print(f"\n{name}: V = {V:.6f} mm^3 (voxel {Vv:.6f}, rel diff {dV:.2e})")
        print(f"  com  = {np.round(com, 6)} mm (voxel {np.round(comv, 4)}, "
              f"max diff {dc:.4f} mm)")
        print(f"  Idiag= {np.round(np.diag(I), 3)} mm^5 (voxel {np.round(np.diag(Iv), 3)},"
              f" max rel diff {dI:.2e})")
        assert dV < 5e-3 and dI < 5e-3 and dc < 0.05, name
        I[np.abs(I) < 1e-9 * np.max(np.abs(I))] = 0.0     # symmetry zeros exactly 0
        com[np.abs(com) < 1e-12] = 0.0
        out[name] = {
            "volume_m3": V * 1e-9,
            "com_m": (com * 1e-3).tolist(),
            "inertia_per_density_m5": (I * 1e-15).tolist(),
            "bbox_mm": (np.asarray(hi, float) - np.asarray(lo, float)).tolist(),
            "note": note,
        }
    print(f"\nworst closed-form vs voxel relative difference: {worst:.2e}")
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "parts_reference.json")
    with open(path, "w") as f:
        f.write(json.dumps(out, indent=2) + "\n")
    print("wrote", path)


if __name__ == "__main__":
    main()

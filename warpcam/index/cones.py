"""Conservative bounds of what a camera can see, in float64: field pyramids and cones, frusta, horizons.

Pure NumPy (no Warp). Every test here may keep a cell or a tile that holds nothing visible, never the other way
round: the sensor is widened by :data:`PAD_PX` pixels (plus the caller's margin) before its corner rays are
taken, and every angular or distance comparison gets a slack far above the engine's float32 rounding (whose
error in u is ~1e-4 px at the 1e3 px scale). The engine then decides visibility itself, so the culled call
returns the brute-force visible set bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.cameras import CameraSpec

#: pixels added around the sensor (beyond ``margin_px``) before corner rays are taken
PAD_PX = 2.0
#: angular slack, radians, added to every cap test
PAD_RAD = 1e-6


@dataclass(frozen=True)
class FieldBounds:
    """Conservative bounds of M cameras' fields of view (world frame, float64).

    Attributes
    ----------
    perspective : (M,) bool
        False for affine (orthographic) cameras, which see no direction.
    center : (M, 3) float64
        Camera centers C.
    axis : (M, 3) float64
        Unit axis of the field cone (the normalised mean of the padded corner rays).
    radius_rad : (M,) float64
        Half-angle of the cone around ``axis`` that holds the padded field (π where it would pass 89°).
    planes : (M, 4, 3) float64
        Unit inward normals of the padded field's side planes (through C for perspective cameras): a visible
        point X has ``planes[m] @ (X − C) ≥ 0`` (perspective) or ``planes[m] @ (X − C) ≥ offsets[m]`` (affine).
    offsets : (M, 4) float64
        Plane offsets (0 for perspective cameras).
    forward : (M, 3) float64
        ``R[2]``: the camera's +z in world coordinates (depth ``z = forward · (X − C)``).
    """

    perspective: np.ndarray
    center: np.ndarray
    axis: np.ndarray
    radius_rad: np.ndarray
    planes: np.ndarray
    offsets: np.ndarray
    forward: np.ndarray


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@dataclass(frozen=True)
class CameraStacks:
    """The engine cameras of one call as arrays (stacked once per call)."""

    K: np.ndarray  # (M, 3, 3) float64
    R: np.ndarray  # (M, 3, 3) float64, world → camera
    C: np.ndarray  # (M, 3) float64, world units
    size: np.ndarray  # (M, 2) float64, (width, height) pixels
    perspective: np.ndarray  # (M,) bool


def stacks_from_specs(specs: list[CameraSpec]) -> CameraStacks:
    """:class:`CameraStacks` of engine cameras (:func:`warpcam.engine.cameras.camera_specs`)."""
    m = len(specs)
    if m == 0:
        return CameraStacks(np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((0, 2)),
                            np.zeros(0, bool))
    return CameraStacks(np.array([s.K for s in specs]), np.array([s.R for s in specs]), np.array([s.C for s in specs]),
                        np.array([[s.width, s.height] for s in specs], dtype=np.float64),
                        np.array([not s.affine for s in specs]))


def field_bounds_from_specs(specs: list[CameraSpec], margin_px, stacks: CameraStacks | None = None) -> FieldBounds:
    """Field pyramids and cones of engine cameras, widened by ``margin_px + PAD_PX`` pixels.

    Parameters
    ----------
    specs : list of CameraSpec
        The engine's cameras (:func:`warpcam.engine.cameras.camera_specs`).
    margin_px : (M,) array_like
        The ``margin_px`` of the call, one per camera.
    stacks : CameraStacks, optional
        The same cameras as arrays, when the caller has them already.

    Returns
    -------
    FieldBounds
    """
    m = len(specs)
    margin = np.asarray(margin_px, dtype=np.float64).reshape(m)
    if m == 0:
        z3 = np.zeros((0, 3))
        return FieldBounds(np.zeros(0, bool), z3, z3, np.zeros(0), np.zeros((0, 4, 3)), np.zeros((0, 4)), z3)
    st = stacks if stacks is not None else stacks_from_specs(specs)
    K, R, C, size, persp = st.K, st.R, st.C, st.size, st.perspective
    # the engine's own rounding scales with the pixel coordinates: pad by a relative amount of them as well
    scale = np.abs(K[:, :2, :]).sum(axis=(1, 2)) + size.sum(axis=1)
    pad = margin + PAD_PX + 1e-5 * scale
    lo, hi_u, hi_v = -pad, size[:, 0] + pad, size[:, 1] + pad
    corners = np.stack([np.stack([lo, lo], -1), np.stack([hi_u, lo], -1), np.stack([hi_u, hi_v], -1),
                        np.stack([lo, hi_v], -1)], axis=1)  # (M, 4, 2), clockwise on the image
    fx, fy, s, cx, cy = K[:, 0, 0], K[:, 1, 1], K[:, 0, 1], K[:, 0, 2], K[:, 1, 2]
    yn = (corners[..., 1] - cy[:, None]) / fy[:, None]
    xn = (corners[..., 0] - cx[:, None] - s[:, None] * yn) / fx[:, None]
    forward = R[:, 2]
    # perspective: corner rays R^T (xn, yn, 1); affine: corner points C + R^T (xn, yn, 0)
    cam_vec = np.stack([xn, yn, persp[:, None] * np.ones_like(xn)], axis=-1)  # (M, 4, 3)
    world = np.einsum("mji,mkj->mki", R, cam_vec)  # R^T v per corner
    planes = np.zeros((m, 4, 3))
    offsets = np.zeros((m, 4))
    axis = np.zeros((m, 3))
    radius = np.full(m, np.pi)
    if persp.any():
        rays = _unit(world[persp])
        nxt = np.roll(rays, -1, axis=1)
        n = _unit(np.cross(rays, nxt))
        inner = _unit(rays.sum(axis=1))
        n *= np.sign(np.einsum("mkj,mj->mk", n, inner))[..., None]  # inward: the field's center ray is inside
        planes[persp] = n
        axis[persp] = inner
        ang = np.arccos(np.clip(np.einsum("mkj,mj->mk", rays, inner), -1.0, 1.0)).max(axis=1)
        radius[persp] = np.where(ang < np.radians(89.0), ang + PAD_RAD, np.pi)
    if (~persp).any():
        # affine: a box in the camera's (x, y), any z: planes ±x_cam, ±y_cam at the padded corner extents
        Ra = R[~persp]
        pts = world[~persp]  # offsets from C of the corners (z = 0)
        ex, ey = Ra[:, 0], Ra[:, 1]
        px, py = np.einsum("mkj,mj->mk", pts, ex), np.einsum("mkj,mj->mk", pts, ey)
        planes[~persp] = np.stack([ex, -ex, ey, -ey], axis=1)
        offsets[~persp] = np.stack([px.min(1), -px.max(1), py.min(1), -py.max(1)], axis=1)
        axis[~persp] = forward[~persp]
    return FieldBounds(persp, C, axis, radius, planes, offsets, forward)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle, radians, between unit vectors (..., 3) ``a`` and ``b`` (broadcast), accurate near 0 and π."""
    return 2.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def caps_meet_pyramids(cap_center: np.ndarray, cap_radius_rad: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Which sky caps may meet which direction pyramids (conservative).

    A cap (unit center c, radius ρ ≤ 90°) misses the half-space ``n · x ≥ 0`` exactly when ``n · c < −sin ρ``;
    a cap that meets all four half-spaces is kept.

    Parameters
    ----------
    cap_center : (K, 3) float64
    cap_radius_rad : (K,) float64
    planes : (G, 4, 3) float64
        Inward unit normals of G pyramids through the origin.

    Returns
    -------
    (K, G) bool
    """
    g = planes.shape[0]
    d = cap_center @ planes.reshape(g * 4, 3).T  # (K, 4G)
    lim = -np.sin(np.minimum(cap_radius_rad + PAD_RAD, np.pi / 2))[:, None]
    return (d >= lim).reshape(len(cap_center), g, 4).all(axis=2)


def boxes_meet_frusta(lo: np.ndarray, hi: np.ndarray, bounds: FieldBounds, near, far, body=None,
                      body_tol=None) -> np.ndarray:
    """Which axis-aligned boxes may hold a point that M cameras see (conservative).

    A box is dropped for a camera when it lies wholly outside one padded side plane, wholly behind the camera
    or outside [near, far] in depth, or wholly inside the shadow of the body's inscribed sphere (every line of
    sight to it enters the sphere before reaching it by more than ``body_tol``).

    Parameters
    ----------
    lo, hi : (T, 3) float64
        Box corners (min, max).
    bounds : FieldBounds
        M cameras (:func:`field_bounds_from_specs`).
    near, far : (M,) float64
        Depth range per camera (−inf/inf: none).
    body : Ellipsoid, optional
    body_tol : float, optional
        World-unit slack of the engine's body test (default as the engine's: 1e-7 × the largest radius).

    Returns
    -------
    (T, M) bool
    """
    t, m = len(lo), len(bounds.center)
    corners = np.stack([np.where(np.array([(k >> a) & 1 for a in range(3)], bool), hi, lo) for k in range(8)],
                       axis=1)  # (T, 8, 3)
    keep = np.ones((t, m), bool)
    for j in range(m):
        rel = corners - bounds.center[j]  # (T, 8, 3)
        dist = np.linalg.norm(rel, axis=2)  # (T, 8)
        slack = 1e-6 * dist.max(axis=1) + 1e-12
        s = rel @ bounds.planes[j].T - bounds.offsets[j]  # (T, 8, 4)
        if bounds.perspective[j]:
            s += np.sin(PAD_RAD) * dist[..., None]
        inside = (s.max(axis=1) >= -slack[:, None]).all(axis=1)
        z = rel @ bounds.forward[j]  # (T, 8)
        zmin, zmax = z.min(axis=1), z.max(axis=1)
        inside &= zmax >= float(near[j]) - slack
        inside &= zmin <= float(far[j]) + slack
        inside &= zmax > -slack  # depth ≤ 0 is "behind" for every camera kind
        if body is not None and bounds.perspective[j]:
            inside &= ~_boxes_in_shadow(lo, hi, corners, bounds.center[j], body, body_tol)
        keep[:, j] = inside
    return keep


def _boxes_in_shadow(lo, hi, corners, C, body, body_tol) -> np.ndarray:
    """(T,) bool: every point of the box is hidden from C by the body's inscribed sphere (see
    :func:`boxes_meet_frusta`). Entry distance along any ray into the sphere is at most the tangent length
    √(D² − r²), so a box inside the sphere's cone of rays and farther than that (plus ``body_tol``) is hidden."""
    r = float(body.radii.min()) * (1.0 - 1e-9)
    c = np.asarray(body.center, dtype=np.float64)
    to_c = c - C
    D = float(np.linalg.norm(to_c))
    tol = 1e-7 * float(body.radii.max()) if body_tol is None else float(body_tol)
    if not D > r * (1.0 + 1e-9):
        return np.zeros(len(lo), bool)  # the camera inside (or on) the sphere: leave it to the engine
    axis = to_c / D
    half = np.arcsin(r / D) - 1e-9
    rel = corners - C
    cosang = (rel @ axis) / np.maximum(np.linalg.norm(rel, axis=2), 1e-300)
    in_cone = (cosang > np.cos(half)).all(axis=1)
    nearest = np.clip(C, lo, hi)  # the box's nearest point to C
    dmin = np.linalg.norm(nearest - C, axis=1)
    beyond = dmin > np.sqrt(D * D - r * r) * (1.0 + 1e-9) + tol + 1e-9 * D
    return in_cone & beyond

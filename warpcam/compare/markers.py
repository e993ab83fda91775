"""Marker check: bright blobs in a render (emissive spheres: stars, landmarks) against their analytic images.

Blobs are the 8-connected components of ``intensity > threshold``, grown by ``grow_px`` pixels so the
anti-aliased rim (partly covered pixels, dimmer than the threshold) is weighed too; each blob's centroid is
intensity-weighted, in warpcam pixels (pixel (i, j) has its center at (i + 0.5, j + 0.5)):

.. math:: \\bar u = \\frac{\\sum I_{ij} (i + \\tfrac12)}{\\sum I_{ij}}, \\quad
          \\bar v = \\frac{\\sum I_{ij} (j + \\tfrac12)}{\\sum I_{ij}}

A uniformly emitting sphere images as a uniformly bright ellipse, so the centroid estimates the ellipse's
center. Under perspective that center is *not* the image of the sphere's center: it lies slightly further
from the principal point. It is the pole of the line at infinity of the sphere's image conic,
``x = C* (0, 0, 1)ᵀ`` with the dual conic ``C* = P Q* Pᵀ`` and the sphere's dual quadric
``Q* = [[c cᵀ − r² I, c], [cᵀ, 1]]`` (Hartley & Zisserman §8.3). :func:`sphere_image_center` computes it, so
the report separates that (known, geometric) offset from the centroid's own error.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry.anatomy import project_points
from ..geometry.camera import Camera, OrthographicCamera
from ..geometry.checks import as_float_array

_NEIGHBOURS = [(dj, di) for dj in (-1, 0, 1) for di in (-1, 0, 1) if (dj, di) != (0, 0)]


def _shifted(a: np.ndarray, dj: int, di: int, fill) -> np.ndarray:
    """``a`` moved by (dj rows, di columns), the vacated border filled with ``fill``."""
    out = np.full_like(a, fill)
    H, W = a.shape
    out[max(dj, 0):H + min(dj, 0), max(di, 0):W + min(di, 0)] = a[max(-dj, 0):H - max(dj, 0),
                                                                  max(-di, 0):W - max(di, 0)]
    return out


def label_components(mask) -> tuple[np.ndarray, int]:
    """8-connected components of a boolean image.

    Parameters
    ----------
    mask : (H, W) array_like of bool

    Returns
    -------
    labels : (H, W) int64 ndarray
        0 outside ``mask``; components numbered 1..n in raster order of their first pixel.
    n : int
    """
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != bool:
        raise ValueError(f"mask must be a 2-D bool array, got {mask.dtype} of shape {mask.shape}")
    big = np.iinfo(np.int64).max
    labels = np.where(mask, np.arange(mask.size, dtype=np.int64).reshape(mask.shape), big)
    while True:  # each pass carries the smallest index one pixel further: as many passes as a blob is long
        low = labels
        for dj, di in _NEIGHBOURS:
            low = np.minimum(low, _shifted(labels, dj, di, big))
        low = np.where(mask, low, big)
        if np.array_equal(low, labels):
            break
        labels = low
    roots, inverse = np.unique(labels[mask], return_inverse=True)
    out = np.zeros(mask.shape, dtype=np.int64)
    out[mask] = inverse + 1
    return out, len(roots)


@dataclass(frozen=True, eq=False)
class Blobs:
    """Blobs of an image, in raster order of their first pixel above the threshold.

    Attributes
    ----------
    centroids : (K, 2) float64 ndarray
        Intensity-weighted ``(u, v)`` in pixels.
    flux : (K,) float64 ndarray
        Summed intensity.
    n_pixels : (K,) int64 ndarray
        Pixels weighed (after growing).
    """

    centroids: np.ndarray
    flux: np.ndarray
    n_pixels: np.ndarray


def intensity_from_rgba(image) -> np.ndarray:
    """(H, W) float64 mean of R, G, B of an (H, W, 3|4) image (an (H, W) image is returned as float64)."""
    a = np.asarray(image, dtype=np.float64)
    if a.ndim == 2:
        return a
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"image must have shape (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    return a[:, :, :3].mean(axis=2)


def detect_blobs(intensity, threshold: float, grow_px: int = 1) -> Blobs:
    """Intensity-weighted centroids of the connected bright regions of an image.

    Parameters
    ----------
    intensity : (H, W) array_like
        Linear intensity, background ≈ 0.
    threshold : float
        Pixels above it seed blobs (> 0).
    grow_px : int
        Each blob is grown this many pixels (8-neighbourhood) into pixels not above the threshold, so its
        partly covered rim is weighed. Pixels reached by two blobs go to the lower label.

    Returns
    -------
    Blobs
    """
    img = as_float_array("intensity", intensity)
    if img.ndim != 2:
        raise ValueError(f"intensity must be 2-D (H, W), got shape {img.shape}")
    if not threshold > 0:
        raise ValueError(f"threshold must be positive, got {threshold}")
    if isinstance(grow_px, bool) or not isinstance(grow_px, int) or grow_px < 0:
        raise ValueError(f"grow_px must be a non-negative int, got {grow_px!r}")
    labels, n = label_components(img > threshold)
    big = np.iinfo(np.int64).max
    for _ in range(grow_px):
        seed = np.where(labels > 0, labels, big)
        low = seed
        for dj, di in _NEIGHBOURS:
            low = np.minimum(low, _shifted(seed, dj, di, big))
        labels = np.where((labels == 0) & (low < big), low, labels)
    H, W = img.shape
    j, i = np.mgrid[0:H, 0:W]
    keep = labels > 0
    w = np.clip(img[keep], 0.0, None)
    lab = labels[keep] - 1
    flux = np.bincount(lab, weights=w, minlength=n)
    u = np.bincount(lab, weights=w * (i[keep] + 0.5), minlength=n)
    v = np.bincount(lab, weights=w * (j[keep] + 0.5), minlength=n)
    counts = np.bincount(lab, minlength=n).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        centroids = np.column_stack([u / flux, v / flux])
    return Blobs(centroids, flux, counts)


def sphere_image_center(camera: Camera | OrthographicCamera, centers, radii) -> np.ndarray:
    """(K, 2) centers of the ellipses that spheres image to (see the module docstring).

    Parameters
    ----------
    camera : Camera or OrthographicCamera
    centers : (K, 3) array_like
        Sphere centers, world units.
    radii : (K,) array_like
        Sphere radii, world units, > 0. For an orthographic camera the result is the center's projection.

    Returns
    -------
    (K, 2) float64 ndarray, pixels.
    """
    c = as_float_array("centers", centers, (None, 3))
    r = as_float_array("radii", radii, (c.shape[0],))
    if np.any(r <= 0):
        raise ValueError(f"radii must be positive, got {r[r <= 0]}")
    P = camera.P
    out = np.empty((c.shape[0], 2))
    for k in range(c.shape[0]):
        Qd = np.empty((4, 4))
        Qd[:3, :3] = np.outer(c[k], c[k]) - r[k] ** 2 * np.eye(3)
        Qd[:3, 3] = Qd[3, :3] = c[k]
        Qd[3, 3] = 1.0
        x = P @ Qd @ P[2]          # C* (0, 0, 1)ᵀ with C* = P Q* Pᵀ
        out[k] = x[:2] / x[2]
    return out


@dataclass(frozen=True, eq=False)
class MarkerReport:
    """Result of :func:`marker_check`, one row per marker in view.

    Attributes
    ----------
    index : (K,) int64 ndarray
        Indices into the markers given that image inside the frame (in front of the camera).
    expected_px : (K, 2) float64 ndarray
        Analytic images of the marker centers ``P (X, 1)``.
    detected_px : (K, 2) float64 ndarray
        Matched blob centroids, NaN where no blob lay within ``max_match_px``.
    error_px : (K,) float64 ndarray
        ``|detected − expected|``, NaN where unmatched.
    ellipse_offset_px : (K,) float64 ndarray or None
        ``|ellipse center − expected|``: the perspective offset of a sphere's image (needs radii).
    error_ellipse_px : (K,) float64 ndarray or None
        ``|detected − ellipse center|``: the centroid's own error.
    n_blobs : int
        Blobs detected.
    hidden : (J,) int64 ndarray
        Markers imaged inside the frame that the render does not show at their center (the Depth pass there is
        something else: hidden behind geometry, not rendered, beyond the clip range); not checked.
    """

    index: np.ndarray
    expected_px: np.ndarray
    detected_px: np.ndarray
    error_px: np.ndarray
    ellipse_offset_px: np.ndarray | None
    error_ellipse_px: np.ndarray | None
    n_blobs: int
    hidden: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def n_matched(self) -> int:
        return int(np.isfinite(self.error_px).sum())

    def to_dict(self) -> dict:
        """JSON-ready summary; NaN (unmatched) becomes None."""

        def rows(a):
            return None if a is None else [None if not np.all(np.isfinite(x)) else np.asarray(x).tolist()
                                           for x in a]

        def stats(a):
            if a is None or not np.isfinite(a).any():
                return None
            a = a[np.isfinite(a)]
            return {"mean": float(a.mean()), "max": float(a.max())}

        return {"n_markers_in_view": len(self.index), "n_hidden": len(self.hidden), "hidden": self.hidden.tolist(),
                "n_blobs": self.n_blobs, "n_matched": self.n_matched,
                "n_unmatched": len(self.index) - self.n_matched, "n_spurious": self.n_blobs - self.n_matched,
                "error_px": stats(self.error_px), "error_ellipse_px": stats(self.error_ellipse_px),
                "ellipse_offset_px": stats(self.ellipse_offset_px),
                "markers": [{"index": int(k), "expected_px": e, "detected_px": d, "error_px": x,
                             "error_ellipse_px": y}
                            for k, e, d, x, y in zip(self.index.tolist(), rows(self.expected_px),
                                                     rows(self.detected_px), rows(self.error_px),
                                                     rows(self.error_ellipse_px) or [None] * len(self.index),
                                                     strict=True)]}


def marker_check(image, camera: Camera | OrthographicCamera, centers, radii=None, *, threshold: float = 0.5,
                 grow_px: int = 1, max_match_px: float = 3.0, depth=None) -> MarkerReport:
    """Match blob centroids of a render to the analytic images of marker centers.

    Parameters
    ----------
    image : (H, W), (H, W, 3) or (H, W, 4) array_like
        The render (Combined pass, linear); RGB is averaged.
    camera : Camera or OrthographicCamera
        Its size must be the image's.
    centers : (K, 3) array_like
        Marker (sphere) centers, world units.
    radii : (K,) array_like, optional
        Sphere radii: adds the ellipse-center comparison.
    threshold, grow_px
        See :func:`detect_blobs`.
    max_match_px : float
        Largest centroid-to-expected distance accepted as a match (one blob per marker, nearest first).
    depth : (H, W) array_like, optional
        The render's planar depth (Depth pass). A marker is checked only where the pixel of its center shows the
        sphere: depth within ``1.5 r`` (else ``1e-3`` of the depth) of the center's; the others are ``hidden``.

    Returns
    -------
    MarkerReport
    """
    intensity = intensity_from_rgba(image)
    H, W = intensity.shape
    if (camera.width, camera.height) != (W, H):
        raise ValueError(f"camera is {camera.width}×{camera.height} px but the image is {W}×{H} px")
    c = as_float_array("centers", centers, (None, 3))
    expected = project_points(camera.P, c)
    in_front = (c - camera.C) @ camera.R[2] > 0
    inside = in_front & np.all(np.isfinite(expected), axis=1) & np.all((expected >= 0) & (expected <= [W, H]), axis=1)
    hidden = np.zeros(0, np.int64)
    if depth is not None:
        d_img = as_float_array("depth", depth, (H, W))
        k = np.flatnonzero(inside)
        px = np.minimum(np.floor(expected[k]).astype(np.int64), [W - 1, H - 1])
        seen_z = d_img[px[:, 1], px[:, 0]]
        z = (c[k] - camera.C) @ camera.R[2]
        tol = 1.5 * np.asarray(radii, float)[k] if radii is not None else 1e-3 * np.abs(z)
        shown = np.isfinite(seen_z) & (np.abs(seen_z - z) <= tol + 1e-6 * np.abs(z))
        hidden = k[~shown]
        inside[hidden] = False
    index = np.flatnonzero(inside)
    expected = expected[index]
    ellipse = None if radii is None else sphere_image_center(camera, c[index], np.asarray(radii, float)[index])
    blobs = detect_blobs(intensity, threshold, grow_px)
    detected = np.full((len(index), 2), np.nan)
    if len(index) and len(blobs.centroids):
        dist = np.linalg.norm(expected[:, None, :] - blobs.centroids[None, :, :], axis=2)
        pairs = sorted(zip(*np.nonzero(dist <= max_match_px), strict=True), key=lambda p: dist[p])
        used_m, used_b = set(), set()
        for m, b in pairs:
            if m not in used_m and b not in used_b:
                detected[m] = blobs.centroids[b]
                used_m.add(m)
                used_b.add(b)
    error = np.linalg.norm(detected - expected, axis=1)
    return MarkerReport(index, expected, detected, error,
                        None if ellipse is None else np.linalg.norm(ellipse - expected, axis=1),
                        None if ellipse is None else np.linalg.norm(detected - ellipse, axis=1),
                        len(blobs.centroids), hidden)

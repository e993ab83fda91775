"""Synthetic star-field images: project a catalog through a camera, splat Gaussian PSFs, apply a sensor model.

Pipeline (:func:`render_starfield`): catalog directions at the epoch → :func:`warpcam.project` (``compact=True``,
culling with a margin of the PSF radius so stars just off the edge still light it) → float64 pixel positions
of the survivors through the geometry core (``u = M d`` dehomogenised) → photo-electrons
``F = zero_mag_flux_e_s · 10^(−0.4 m) · exposure_s`` → :func:`splat_gaussians` → :func:`apply_sensor`.

Units: images in electrons (float32) and, with a bit depth, ADU (uint8 up to 8 bits, else uint16). Pixel
coordinates follow warpcam's convention (top-left corner origin, pixel centers at +0.5).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from ..data.catalogs import StarCatalog
from ..engine.pool import cpu_threads, run_tasks
from ..geometry.camera import Camera
from ..geometry.checks import as_float_array, as_size
from . import splat_kernels as _k

#: Electrons per second from a magnitude-0 star: ~8.8e9 photons s⁻¹ m⁻² in V through a 25 mm aperture
#: (4.9e-4 m²) at ~50 % throughput × QE. Pass your own for a real instrument.
ZERO_MAG_FLUX_E_S = 2.0e6
BANDS_PER_THREAD = 4

def _device(device: str | None) -> str:
    from ..engine import resolve_device

    return resolve_device(device)


def _positive(name: str, value, allow_zero: bool = False, allow_inf: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None
    ok = (v >= 0 if allow_zero else v > 0) and (math.isfinite(v) or (allow_inf and v == math.inf))
    if not ok:
        raise ValueError(f"{name} must be {'non-negative' if allow_zero else 'positive'}"
                         f"{'' if allow_inf else ' and finite'}, got {value!r}")
    return v


# ---------------------------------------------------------------------------------------------------
# splatting


#: The PSF's truncation radius in σ by default (the wings beyond, 6.3e-5 of the light per axis, are put back).
RADIUS_SIGMA = 4.0


def check_psf(sigma_px, radius_sigma=RADIUS_SIGMA) -> tuple[float, float]:
    """``(σ, truncation radius)`` in pixels of a PSF :func:`splat_gaussians` can draw; ValueError otherwise."""
    sigma = _positive("sigma_px", sigma_px)
    half = _positive("radius_sigma", radius_sigma) * sigma
    if 2 * half + 2 > _k.MAX_WINDOW:
        raise ValueError(f"radius_sigma · sigma_px = {half:g} px exceeds the kernel window "
                         f"({(_k.MAX_WINDOW - 2) // 2} px); lower radius_sigma or sigma_px")
    return sigma, half


def splat_gaussians(uv, flux_e, width: int, height: int, *, sigma_px: float = 1.0, radius_sigma: float = RADIUS_SIGMA,
                    device: str | None = None, threads: int | None = None) -> np.ndarray:
    """Sum of pixel-integrated Gaussian PSFs, one per star, as an (H, W) float32 image.

    Pixel (i, j) of a star at (u, v) with flux F receives

    .. math:: F\\,w_x(i)\\,w_y(j),\\quad w_x(i) = \\Phi\\left(\\frac{i + 1 - u}{\\sigma}\\right)
              - \\Phi\\left(\\frac{i - u}{\\sigma}\\right)

    over the pixels within h = ``radius_sigma · σ`` of (u, v), the Gaussian truncated at u ± h and v ± h (the
    outer pixels integrate up to the truncation only: the window is symmetric about the star), with w
    renormalised to sum to 1 (the truncated wings, 6.3e-5 of the light at 4σ per axis, are put back), so each
    star deposits exactly F less what falls off the image. The intensity centroid of an isolated star away
    from the edges is (u, v) up to the pixel-phase effect of a sampled profile (below 1e-4 px for σ ≥ 1 px
    at 4σ, 2e-3 px at 2σ; 2e-3 px at σ = 0.5 px).

    Parameters
    ----------
    uv : (N, 2) array_like
        Star positions in pixels (top-left corner origin); float64 is kept to the kernel.
    flux_e : (N,) array_like
        Electrons per star, non-negative.
    width, height : int
    sigma_px : float
        PSF standard deviation, pixels.
    radius_sigma : float
        Truncation radius in σ; ``radius_sigma · sigma_px`` ≤ 15 px.
    device : {"cpu", "cuda", "cuda:N", None}
        None: CUDA when present, else CPU (the rule of :func:`warpcam.project` for host arrays).
    threads : int, optional
        CPU threads (default all cores).

    Notes
    -----
    CPU: deterministic, bitwise independent of ``threads`` (stars sorted stably by row, image rows split in
    bands, each band summed sequentially). CUDA: atomic adds, order-dependent at float32 rounding.
    """
    width, height = as_size("width", width), as_size("height", height)
    uv = as_float_array("uv", uv, (None, 2))
    flux = as_float_array("flux_e", flux_e, (len(uv),))
    if np.any(flux < 0):
        raise ValueError(f"flux_e must be non-negative, got min {flux.min()}")
    sigma, half = check_psf(sigma_px, radius_sigma)
    dev = _device(device)
    threads = cpu_threads(threads)
    image = np.zeros((height, width), np.float32)
    # stars whose window misses the image contribute nothing
    keep = (uv[:, 0] + half >= 0) & (uv[:, 0] - half < width) & (uv[:, 1] + half >= 0) & (uv[:, 1] - half < height)
    if not keep.all():
        uv, flux = uv[keep], flux[keep]
    if len(uv) == 0:
        return image
    if dev != "cpu":
        out = wp.zeros((height, width), dtype=wp.float32, device=dev)
        wp.launch(_k.splat_atomic_kernel, dim=len(uv),
                  inputs=[wp.array(uv, dtype=wp.vec2d, device=dev), wp.array(flux.astype(np.float32), device=dev),
                          sigma, half], outputs=[out], device=dev)
        return out.numpy()
    # sort by the row of the center (radix sort on uint16 keys when they fit): a band's stars are contiguous,
    # and consecutive stars touch the same few rows, which stay in cache
    pad = math.ceil(half) + 1
    key = np.floor(uv[:, 1]).astype(np.int64) + pad
    key = key.astype(np.uint16) if height + 2 * pad < 65536 else key
    order = np.argsort(key, kind="stable")
    key = key[order]
    uv = np.ascontiguousarray(uv[order])
    flux = np.ascontiguousarray(flux[order], dtype=np.float32)
    nb = max(1, min(height, BANDS_PER_THREAD * threads))
    rows = np.linspace(0, height, nb + 1).astype(np.int64)
    # stars whose window may reach rows [r0, r1): center row in [r0 − pad, r1 + pad), key in [r0, r1 + 2 pad)
    first = np.searchsorted(key, rows[:-1], side="left")
    last = np.searchsorted(key, rows[1:] + 2 * pad, side="left")
    bands = np.stack([first, last, rows[:-1], rows[1:]], axis=1).astype(np.int32)
    uv_w = wp.array(uv, dtype=wp.vec2d, device="cpu", copy=False)
    flux_w = wp.array(flux, dtype=wp.float32, device="cpu", copy=False)
    bands_w = wp.array(bands, dtype=wp.int32, device="cpu", copy=False)
    img_w = wp.array(image, dtype=wp.float32, device="cpu", copy=False)

    def task(b: int):
        return lambda: wp.launch(_k.splat_rows_kernel, dim=1, inputs=[uv_w, flux_w, bands_w, b, sigma, half],
                                 outputs=[img_w], device="cpu")

    run_tasks(_k.splat_rows_kernel, [task(b) for b in range(nb) if bands[b, 1] > bands[b, 0]], threads)
    return image


# ---------------------------------------------------------------------------------------------------
# sensor


@dataclass(frozen=True)
class Sensor:
    """Detector model applied to the ideal electron image.

    Order: add dark signal ``dark_current_e_s · exposure`` → Poisson shot noise on signal + dark (if
    ``shot_noise``) → Gaussian read noise → clip to [0, ``full_well_e``] → with ``bit_depth``, quantise to
    ``floor(e / gain_e_per_adu + 0.5)`` (round half up) clipped to [0, 2^bit_depth − 1].

    Attributes
    ----------
    shot_noise : bool
    read_noise_e : float
        Read noise standard deviation, electrons.
    dark_current_e_s : float
        Electrons per pixel per second.
    full_well_e : float
        Saturation, electrons (inf: none).
    bit_depth : int, optional
        1..16: also return ADU (uint8 for ≤ 8 bits, else uint16).
    gain_e_per_adu : float, optional
        Default: full well / (2^bit_depth − 1) (full well maps to the top code), or 1 without a full well.
    """

    shot_noise: bool = True
    read_noise_e: float = 0.0
    dark_current_e_s: float = 0.0
    full_well_e: float = math.inf
    bit_depth: int | None = None
    gain_e_per_adu: float | None = None

    def __post_init__(self):
        if not isinstance(self.shot_noise, bool):
            raise TypeError(f"shot_noise must be bool, got {self.shot_noise!r}")
        _positive("read_noise_e", self.read_noise_e, allow_zero=True)
        _positive("dark_current_e_s", self.dark_current_e_s, allow_zero=True)
        _positive("full_well_e", self.full_well_e, allow_inf=True)
        if self.bit_depth is not None and (isinstance(self.bit_depth, bool) or not isinstance(self.bit_depth, int)
                                           or not 1 <= self.bit_depth <= 16):
            raise ValueError(f"bit_depth must be an integer in 1..16 or None, got {self.bit_depth!r}")
        if self.gain_e_per_adu is not None:
            _positive("gain_e_per_adu", self.gain_e_per_adu)
        if self.bit_depth is not None:  # quantisation multiplies by 1 / gain in float32
            gain = self.gain
            if not (gain > 0 and 1.0 / gain <= float(np.finfo(np.float32).max)):
                raise ValueError(f"the gain in use, {gain!r} e/ADU (gain_e_per_adu={self.gain_e_per_adu!r}, "
                                 f"full_well_e={self.full_well_e!r}, bit_depth={self.bit_depth}), is too small to "
                                 "quantise: 1 / gain must be a finite float32")

    @property
    def gain(self) -> float:
        """Electrons per ADU in use."""
        if self.gain_e_per_adu is not None:
            return float(self.gain_e_per_adu)
        if self.bit_depth is not None and math.isfinite(self.full_well_e):
            return self.full_well_e / (2**self.bit_depth - 1)
        return 1.0


def apply_sensor(electrons, sensor: Sensor, *, exposure_s: float, seed: int = 0, device: str | None = None,
                 threads: int | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Apply :class:`Sensor` to an ideal (H, W) electron image.

    Random numbers come from Warp's per-pixel generator seeded with ``(seed, pixel index)``, so the noise
    depends on the seed and the pixel only (not on threads or device). ``device`` None: CUDA when present,
    else CPU (as :func:`warpcam.project` for host arrays).

    Returns
    -------
    electrons : (H, W) float32
        After dark signal, noise and full-well clipping.
    adu : (H, W) uint8 or uint16, or None
        Quantised counts when ``sensor.bit_depth`` is set.
    """
    if not isinstance(sensor, Sensor):
        raise TypeError(f"sensor must be a warpcam Sensor, got {type(sensor).__name__}")
    img = np.asarray(electrons)
    if img.ndim != 2 or img.dtype != np.float32:
        raise ValueError(f"electrons must be a (H, W) float32 array, got shape {img.shape} dtype {img.dtype}")
    exposure = _positive("exposure_s", exposure_s, allow_zero=True)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**31:
        raise ValueError(f"seed must be an integer in [0, 2³¹), got {seed!r}")
    dev = _device(device)
    threads = cpu_threads(threads)
    H, W = img.shape
    if H * W >= 2**31:
        raise ValueError(f"images of {H}×{W} ≥ 2³¹ pixels are not supported (per-pixel seeds are int32)")
    fw = float(np.float32(min(sensor.full_well_e, float(np.finfo(np.float32).max))))
    max_adu = float(2**sensor.bit_depth - 1) if sensor.bit_depth is not None else -1.0
    args = [sensor.dark_current_e_s * exposure, int(sensor.shot_noise), sensor.read_noise_e, fw,
            1.0 / sensor.gain, max_adu, int(seed)]
    out_e = np.empty((H, W), np.float32)
    out_adu = np.empty((H, W) if sensor.bit_depth is not None else (1, 1), np.uint16)
    if dev != "cpu":
        e_w, a_w = wp.empty((H, W), dtype=wp.float32, device=dev), wp.empty(out_adu.shape, dtype=wp.uint16, device=dev)
        wp.launch(_k.sensor_kernel, dim=H, inputs=[wp.array(np.ascontiguousarray(img), device=dev), 0, *args],
                  outputs=[e_w, a_w], device=dev)
        out_e, out_adu = e_w.numpy(), a_w.numpy()
    else:
        src = wp.array(np.ascontiguousarray(img), dtype=wp.float32, device="cpu", copy=False)
        e_w = wp.array(out_e, dtype=wp.float32, device="cpu", copy=False)
        a_w = wp.array(out_adu, dtype=wp.uint16, device="cpu", copy=False)
        rows = np.linspace(0, H, min(H, BANDS_PER_THREAD * threads) + 1).astype(int)

        def task(r0: int, r1: int):
            return lambda: wp.launch(_k.sensor_kernel, dim=r1 - r0, inputs=[src, r0, *args], outputs=[e_w, a_w],
                                     device="cpu")

        run_tasks(_k.sensor_kernel, [task(a, b) for a, b in itertools.pairwise(rows) if b > a], threads)
    if sensor.bit_depth is None:
        return out_e, None
    return out_e, out_adu.astype(np.uint8) if sensor.bit_depth <= 8 else out_adu


# ---------------------------------------------------------------------------------------------------
# star fields


@dataclass(frozen=True, eq=False)
class StarField:
    """A rendered star field and the truth behind it.

    Attributes
    ----------
    electrons : (H, W) float32
        The image in electrons, after the sensor model (the ideal signal when there is none).
    adu : (H, W) uint8 or uint16, or None
        Quantised counts (with ``Sensor.bit_depth``).
    signal_e : (H, W) float32
        The noiseless splatted signal (before dark, noise and saturation).
    x_px, y_px : (K,) float64
        True centroids of the stars whose center lies on the image (0 ≤ x < W, 0 ≤ y < H): their projected
        positions, computed in float64 (the PSF is centered there).
    mag, flux_e : (K,) float64
        Magnitude and total electrons of each.
    ids, catalog_index : (K,) int64
        Catalog ids and row numbers in the catalog given.
    """

    electrons: np.ndarray
    adu: np.ndarray | None
    signal_e: np.ndarray = field(repr=False)
    x_px: np.ndarray = field(repr=False)
    y_px: np.ndarray = field(repr=False)
    mag: np.ndarray = field(repr=False)
    flux_e: np.ndarray = field(repr=False)
    ids: np.ndarray = field(repr=False)
    catalog_index: np.ndarray = field(repr=False)

    @property
    def centroids(self) -> np.ndarray:
        """(K, 2) float64 true centroids (x, y) in pixels."""
        return np.stack([self.x_px, self.y_px], axis=1)


def render_starfield(
    catalog: StarCatalog,
    camera: Camera,
    *,
    epoch_jyear: float | None = None,
    exposure_s: float = 0.1,
    psf_sigma_px: float = 1.0,
    radius_sigma: float = RADIUS_SIGMA,
    zero_mag_flux_e_s: float = ZERO_MAG_FLUX_E_S,
    mag_limit: float | None = None,
    sensor: Sensor | None = None,
    seed: int = 0,
    device: str | None = None,
    threads: int | None = None,
    observer_velocity_m_s=None,
    observer_position_au=None,
) -> StarField:
    """Render ``catalog`` as seen by ``camera``: Gaussian PSFs of ``psf_sigma_px`` and a sensor model.

    Parameters
    ----------
    catalog : StarCatalog
    camera : Camera
        A finite pinhole camera; only its rotation matters for stars (directions, w = 0).
    epoch_jyear : float, optional
        Epoch for proper motion (default the catalog's).
    exposure_s : float
        Seconds; star flux is ``zero_mag_flux_e_s · 10^(−0.4 m) · exposure_s`` electrons.
    psf_sigma_px, radius_sigma : float
        PSF σ (pixels) and truncation radius (in σ), see :func:`splat_gaussians`.
    mag_limit : float, optional
        Drop stars fainter than this first.
    sensor : Sensor, optional
        Noise, saturation and quantisation; None: the ideal float32 electron image.
    seed : int
        Noise seed.
    device, threads
        As in :func:`warpcam.project` (None: CUDA when present, else CPU).
    observer_velocity_m_s, observer_position_au : (3,) array_like, optional
        Apparent places: aberration for the observer's barycentric velocity (m/s) and parallax for its
        barycentric position (au), through :func:`warpcam.nav.aberration.apparent_directions`; default none.
    """
    from ..engine import project

    if not isinstance(catalog, StarCatalog):
        raise TypeError(f"catalog must be a StarCatalog, got {type(catalog).__name__}")
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a warpcam Camera (a finite pinhole camera), got {type(camera).__name__}")
    exposure = _positive("exposure_s", exposure_s, allow_zero=True)
    zm = _positive("zero_mag_flux_e_s", zero_mag_flux_e_s, allow_zero=True)
    sigma = _positive("psf_sigma_px", psf_sigma_px)
    half = _positive("radius_sigma", radius_sigma) * sigma
    index = np.arange(len(catalog))
    if mag_limit is not None:
        index = np.flatnonzero(catalog.mag <= float(mag_limit))
        catalog = catalog.select(index)
    if observer_velocity_m_s is None and observer_position_au is None:
        d = catalog.directions(epoch_jyear)
    else:
        from ..nav.aberration import apparent_directions

        d = apparent_directions(catalog, epoch_jyear=epoch_jyear, velocity_m_s=observer_velocity_m_s,
                                position_au=observer_position_au)
    res = project(d, camera, device=device, compact=True, margin_px=half + 1.0, threads=threads)
    pi = np.asarray(res.point_index, dtype=np.int64)
    x = d[pi, :3] @ camera.M.T  # float64 positions of the survivors
    uv = x[:, :2] / x[:, 2:3]
    mag = catalog.mag[pi]
    flux = zm * exposure * 10.0 ** (-0.4 * mag)
    signal = splat_gaussians(uv, flux, camera.width, camera.height, sigma_px=sigma, radius_sigma=radius_sigma,
                             device=device, threads=threads)
    electrons, adu = signal, None
    if sensor is not None:
        electrons, adu = apply_sensor(signal, sensor, exposure_s=exposure, seed=seed, device=device, threads=threads)
    on = (uv[:, 0] >= 0) & (uv[:, 0] < camera.width) & (uv[:, 1] >= 0) & (uv[:, 1] < camera.height)
    return StarField(electrons=electrons, adu=adu, signal_e=signal, x_px=uv[on, 0], y_px=uv[on, 1], mag=mag[on],
                     flux_e=flux[on], ids=catalog.ids[pi[on]], catalog_index=index[pi[on]])

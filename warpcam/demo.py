"""The demo scenes of ``warpcam demo``, ``warpcam stars`` and ``warpcam terrain``.

- :func:`render_stars`: a star catalog (Hipparcos-2, synthetic, CSV or tetra3) through a star-tracker camera
  (:func:`~warpcam.geometry.attitude.star_tracker_camera`), rendered by :func:`warpcam.render.render_starfield`;
  writes the image and the true centroids.
- :func:`moon_scene` and :func:`render_moon`: a lunar patch (procedural or a height-map image) on the Moon's
  sphere seen from orbit, rendered by :func:`warpcam.terrain.render_terrain`; writes ``moon.png`` and
  ``moon_depth.exr``.

``opt`` is the command's parsed options (``warpcam.cli.build_parser().parse_args(["stars", ...])``), or
any object with the same attributes. Files are written through :mod:`warpcam.io`.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import geometry as g


def timed(fn, *args, **kwargs):
    """``(fn(*args, **kwargs), seconds)``."""
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t


def catalog_from_options(opt):
    """The star catalog ``--catalog`` names (hipparcos, synthetic, a .csv or a tetra3 .npz)."""
    from .data import synthetic_catalog
    from .io.catalogs import catalog_from_csv, catalog_from_tetra3, load_hipparcos

    if opt.catalog == "hipparcos":
        return load_hipparcos()
    if opt.catalog == "synthetic":
        return synthetic_catalog(opt.synthetic_n, seed=opt.seed, center_radec_deg=(opt.ra, opt.dec),
                                 radius_deg=opt.synthetic_radius_deg)
    if opt.catalog.endswith(".csv"):
        return catalog_from_csv(opt.catalog)
    if opt.catalog.endswith(".npz"):
        return catalog_from_tetra3(opt.catalog)
    raise ValueError(f"--catalog must be hipparcos, synthetic, a .csv or a tetra3 .npz, got {opt.catalog!r}")


def render_stars(opt, out_path: Path, truth_path: Path | None = None) -> dict:
    """Render a star field as the ``stars`` command describes; returns counts and timings.

    The outputs are checked before the work (extensions, directories, no clash with the catalog file or each
    other) and written as one set (:class:`~warpcam.io.atomic.AtomicFileSet`): both files are new, or neither.
    """
    from .io.atomic import AtomicFileSet
    from .io.images import check_image_path, write_image
    from .io.tables import write_star_truth_csv
    from .render import Sensor, render_starfield

    out_path = check_image_path(out_path)
    if truth_path is not None and Path(truth_path).suffix.lower() != ".csv":
        raise ValueError(f"--truth must be a .csv file, got {Path(truth_path).name!r}")
    files = AtomicFileSet([out_path, *([truth_path] if truth_path is not None else [])],
                          inputs=[opt.catalog if opt.catalog not in ("hipparcos", "synthetic") else None])
    catalog, t_cat = timed(catalog_from_options, opt)
    cam = g.star_tracker_camera(opt.fov, opt.width, opt.height, opt.pixel_pitch_um, opt.ra, opt.dec, opt.roll)
    sensor = Sensor(shot_noise=not opt.no_shot_noise, read_noise_e=opt.read_noise_e,
                    dark_current_e_s=opt.dark_current_e_s, full_well_e=opt.full_well_e, bit_depth=opt.bit_depth)
    sf, t_render = timed(render_starfield, catalog, cam, epoch_jyear=opt.epoch, exposure_s=opt.exposure_s,
                         psf_sigma_px=opt.psf_sigma_px, mag_limit=opt.mag_limit, sensor=sensor, seed=opt.seed,
                         device=opt.device)
    image = sf.adu if out_path.suffix.lower() == ".png" else sf.electrons
    with files:
        description = f"stars RA {opt.ra} Dec {opt.dec} roll {opt.roll} FOV {opt.fov}"
        write_image(files.path(out_path), image, attributes={"Software": "warpcam", "ImageDescription": description})
        if truth_path is not None:
            write_star_truth_csv(files.path(truth_path), sf.x_px, sf.y_px, sf.mag, sf.ids, sf.flux_e)
    return {"catalog stars": len(catalog), "stars on the image": len(sf.x_px), "catalog load s": t_cat,
            "render s": t_render, "image": str(out_path)}


def moon_scene(size: int, seed: int, altitude_m: float, width: int, height: int, fov_deg: float,
               progress: bool = False, heightmap: str | None = None, height_scale_m: float | None = None):
    """A lunar patch north of (0°, 0°) — procedural, or ``heightmap`` (any image OIIO reads, heights × scale)
    — and a camera at ``altitude_m`` looking north at the limb."""
    from .io.heightmaps import heightmap_from_image
    from .terrain import lunar_heightmap, terrain_on_sphere

    R = float(g.MOON.radii[0])
    lat_span = 22.0
    if heightmap is not None:
        h = heightmap_from_image(heightmap)
        scale = 5000.0 if height_scale_m is None else height_scale_m  # metres for the image's full range
    else:
        h = lunar_heightmap(size, seed=seed, craters=int(3000 * (size / 2048) ** 2) + 50, min_radius_px=1.5,
                            max_radius_px=size / 17, progress=progress)
        scale = np.radians(lat_span) * R / size if height_scale_m is None else height_scale_m  # pixel units
    terrain = terrain_on_sphere(h, R, lat_deg=(0.5, 0.5 + lat_span), lon_deg=(-11.0, 11.0), height_scale_m=scale)
    C = np.array([R + altitude_m, 0.0, 0.0])
    up = C / np.linalg.norm(C)
    pitch = np.radians(22.0)  # below the local horizontal; the horizon dips 19° from 100 km
    look = np.cos(pitch) * np.array([0.0, 0.0, 1.0]) - np.sin(pitch) * up
    cam = g.Camera.look_at(C, C + look, up, g.K_from_fov(fov_deg, width, height), width, height, name="orbiter")
    return terrain, cam, g.Ellipsoid.sphere([0.0, 0.0, 0.0], R - 15e3, name="Moon occluder")


#: Samples per side of the procedural lunar height map by default.
TERRAIN_SIZE = 2048


def render_moon(opt, out_dir: Path) -> dict:
    """Render the lunar terrain scene; writes ``moon.png`` (shaded, 8-bit) and ``moon_depth.exr``.

    Both files are checked before the work and written as one set (:class:`~warpcam.io.atomic.AtomicFileSet`;
    ``out_dir`` is created only then). With ``opt.progress`` one bar follows the stages (height map, surface,
    render, files) and a second one the craters.
    """
    from tqdm.auto import tqdm

    from .io.atomic import AtomicFileSet
    from .io.images import write_image
    from .terrain import render_terrain

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise NotADirectoryError(f"--out {out_dir} is a file; it must be a directory for moon.png and moon_depth.exr")
    files = AtomicFileSet([out_dir / "moon.png", out_dir / "moon_depth.exr"], inputs=[opt.heightmap],
                          make_parents=True)
    stages = tqdm(total=3, desc="terrain", unit="stage", position=0, disable=not opt.progress)
    size = TERRAIN_SIZE if opt.size is None else opt.size
    (terrain, cam, body), t_make = timed(moon_scene, size, opt.seed, opt.altitude_km * 1e3, opt.width,
                                         opt.height, opt.fov, opt.progress, opt.heightmap, opt.height_scale_m)
    stages.set_description("render")
    stages.update()
    sun = np.array([0.25, -1.0, 0.1])  # low sun from the west: long shading across the craters
    img, t_render = timed(render_terrain, terrain, cam, sun, body=body, device=opt.device, fill_holes=3)
    stages.set_description("write images")
    stages.update()
    lit = img.shaded[img.point_index >= 0]
    scale = 2.5 * float(np.median(lit)) if lit.size else 1.0
    png = (255 * np.clip(img.shaded / scale, 0, 1) ** (1 / 2.2) + 0.5).astype(np.uint8)
    with files:
        write_image(files.path(out_dir / "moon.png"), png, attributes={"Software": "warpcam"})
        write_image(files.path(out_dir / "moon_depth.exr"), img.depth.astype(np.float32),
                    attributes={"Software": "warpcam"})
    stages.set_description("done")
    stages.update()
    stages.close()
    return {"terrain points": len(terrain.points), "visible points (z-buffer winners)": img.visible_points,
            "coverage": float(np.isfinite(img.depth).mean()), "terrain build s": t_make, "render s": t_render,
            "images": f"{out_dir / 'moon.png'}, {out_dir / 'moon_depth.exr'}"}

"""``warpcam solve-attitude`` and ``warpcam solve-position``: the navigation solvers on the files the other
commands write (``warpcam stars`` images, camera files, landmark tables). Registered by
:func:`add_parsers` in :func:`warpcam.cli.build_parser`; bad input raises ValueError (exit 2 there).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import re
import time
from pathlib import Path

import numpy as np

from ..argtypes import count, finite_float, positive_float, positive_int
from ..io.jsonfile import write_json

#: Exit status when the image was read but no attitude was found.
EXIT_NO_SOLUTION = 3
ARCSEC = math.pi / 180 / 3600


def read_star_image(path) -> tuple[np.ndarray, dict]:
    """(H, W) float32 pixel values as stored (ADU for PNG, electrons for TIFF/EXR) and header attributes
    (``ImageDescription``, ``dtype``, ``max_code`` for integer images), through OpenImageIO."""
    from ..io.images import read_image_channel

    arr, header = read_image_channel(path, 0, what="image")
    info = {"ImageDescription": header["ImageDescription"], "dtype": str(arr.dtype)}
    if header["max_code"] is not None:
        info["max_code"] = header["max_code"]
    img = arr.astype(np.float32)
    if not np.all(np.isfinite(img)):
        raise ValueError(f"image {path} holds NaN or inf pixels")
    return img, info


def _fov_from_description(desc: str, source) -> float | None:
    """The horizontal FOV (degrees) that `warpcam stars` writes into the image description, None without one."""
    m = re.search(r"FOV\s+([-+0-9.eE]+)", desc)
    if m is None:
        return None
    try:
        fov = float(m.group(1))
    except ValueError:
        raise ValueError(f"{source}: the image description's FOV {m.group(1)!r} is not a number; pass --fov DEG") \
            from None
    if not 0.5 <= fov <= 90:
        raise ValueError(f"{source}: the image description's FOV is {fov}°, outside [0.5, 90]; pass --fov DEG")
    return fov


def _catalog(name: str):
    from .. import data

    if name == "hipparcos":
        return data.load_hipparcos()
    if name.endswith(".csv"):
        return data.catalog_from_csv(name)
    if name.endswith(".npz"):
        return data.catalog_from_tetra3(name)
    raise ValueError(f"--catalog must be hipparcos, a .csv or a tetra3 .npz, got {name!r}")


def _database(args, fov: float):
    from .starid import PatternDatabase, build_pattern_database

    if args.database and Path(args.database).is_file():
        db = PatternDatabase.load(args.database)
        vlim = args.mag_limit if args.verification_mag_limit is None else args.verification_mag_limit
        if (abs(db.fov_deg - fov) > 1e-6 * fov or db.mag_limit != args.mag_limit
                or db.verification_mag_limit != vlim):
            raise ValueError(f"{args.database}: pattern database for FOV {db.fov_deg}°, mag {db.mag_limit} "
                             f"(verification {db.verification_mag_limit}), but the image needs FOV {fov}°, "
                             f"--mag-limit {args.mag_limit} and --verification-mag-limit {vlim}")
        try:
            db.check_built_from(_catalog(args.catalog), args.epoch)
        except ValueError as exc:
            raise ValueError(f"{args.database}: {exc} (--catalog {args.catalog}, --epoch {args.epoch}); build "
                             "another with another --database path") from exc
        return db
    db = build_pattern_database(_catalog(args.catalog), fov, args.mag_limit, epoch_jyear=args.epoch,
                                verification_mag_limit=args.verification_mag_limit)
    if args.database:
        db.save(args.database)
    return db


def _check_database_path(path: str | None) -> None:
    """``--database``: an existing file is read; else it is where the database built is saved (an .npz, in a
    writable folder) — checked before the work starts."""
    from ..io.atomic import check_outputs

    if path is None or Path(path).is_file():
        return
    if Path(path).suffix.lower() != ".npz":
        raise ValueError(f"--database must be an .npz file (read if it exists, else written), got {path!r}")
    check_outputs([Path(path)], inputs=[])


def _check_out(path: str, inputs: list) -> Path:
    from ..io.atomic import check_outputs

    out = Path(path)
    if out.suffix.lower() != ".json":
        raise ValueError(f"--out must be a .json file, got {out.name!r}")
    check_outputs([out], inputs=inputs)
    return out


#: Prior σ above which solve-attitude --prior identifies the stars lost in space and keeps the solution only
#: within the prior's 3σ (tracking's vote over every pairing in a prior this loose grows past memory: 47 GB at 90°).
TRACK_MAX_SIGMA_DEG = 10.0


def cmd_solve_attitude(args) -> int:
    """Detect and centroid the stars of an image, identify them (lost in space, or tracking from ``--prior``),
    and write the attitude with its covariance."""
    from ..geometry.attitude import R_from_radec_roll, radec_roll_from_R, star_tracker_camera
    from .centroid import detect_stars
    from .starid import solve_lost_in_space, track, within_prior

    out = _check_out(args.out, [args.image, args.database])
    if args.prior is None and args.prior_sigma_deg is not None:
        raise ValueError("--prior-sigma-deg applies to tracking: give --prior RA DEC ROLL")
    prior_sigma_deg = 1.0 if args.prior_sigma_deg is None else args.prior_sigma_deg
    if prior_sigma_deg > 180:
        raise ValueError(f"--prior-sigma-deg must be at most 180, got {prior_sigma_deg}")
    _check_database_path(args.database)
    t0 = time.perf_counter()
    img, info = read_star_image(args.image)
    H, W = img.shape
    fov = args.fov if args.fov is not None else _fov_from_description(info["ImageDescription"], args.image)
    if fov is None:
        raise ValueError(f"{args.image}: the field of view is not in the image's description; pass --fov DEG")
    if not 0.5 <= fov <= 90:
        raise ValueError(f"--fov must lie in [0.5, 90] degrees, got {fov}")
    K = star_tracker_camera(fov, W, H, 5.5, 0.0, 0.0, 0.0).K  # the pitch does not enter K in pixels
    saturation = args.saturation if args.saturation is not None else info.get("max_code")
    stars = detect_stars(img, k_sigma=args.k_sigma, gain_e_per_adu=args.gain_e_per_adu, saturation=saturation,
                         psf_sigma_px=args.psf_sigma_px, max_stars=args.max_stars, device=args.device)
    if len(stars) < args.min_stars:
        raise ValueError(f"{args.image}: only {len(stars)} star(s) detected above {args.k_sigma} σ; at least "
                         f"{args.min_stars} are needed to solve an attitude")
    db = _database(args, fov)
    sigma = np.nan_to_num(stars.sigma_px, nan=0.5)  # a failed fit: a generous σ
    if args.prior is not None and prior_sigma_deg > TRACK_MAX_SIGMA_DEG:
        # a prior this loose leaves too many pairings for tracking's vote: lost in space, kept within the prior
        R_prior = R_from_radec_roll(*args.prior)
        sol = solve_lost_in_space(stars.xy, K, W, H, db, timeout_s=args.timeout_s, centroid_sigma_px=sigma)
        if sol.R is not None and not within_prior(sol.R, R_prior, prior_sigma_deg):
            sol = dataclasses.replace(sol, R=None, covariance_rad2=None, matched_image=sol.matched_image[:0],
                                      matched_catalog=sol.matched_catalog[:0], status="no match")
        mode = "tracking (lost in space within the prior)"
    elif args.prior is not None:
        ra, dec, roll = args.prior
        sol = track(stars.xy, K, W, H, db.star_vectors[db.star_mag <= db.mag_limit], R_from_radec_roll(ra, dec, roll),
                    prior_sigma_deg=prior_sigma_deg, centroid_sigma_px=sigma)
        mode = "tracking"
    else:
        sol = solve_lost_in_space(stars.xy, K, W, H, db, timeout_s=args.timeout_s, centroid_sigma_px=sigma)
        mode = "lost-in-space"
    doc = {"format": "warpcam.attitude/1", "image": str(args.image), "width": W, "height": H, "fov_deg": fov,
           "mode": mode, "status": sol.status, "stars_detected": len(stars), "time_s": time.perf_counter() - t0,
           "frame": "ICRS → camera (x right, y down, z forward)"}
    if sol.R is not None:
        ra, dec, roll = radec_roll_from_R(sol.R)
        sig = np.sqrt(np.diag(sol.covariance_rad2)) / ARCSEC
        doc.update({"ra_deg": ra, "dec_deg": dec, "roll_deg": roll, "R": sol.R.tolist(),
                    "covariance_rad2": sol.covariance_rad2.tolist(),
                    "sigma_cross_boresight_arcsec": float(math.hypot(sig[0], sig[1])),
                    "sigma_roll_arcsec": float(sig[2]), "residual_rms_arcsec": sol.residual_rms_rad / ARCSEC,
                    "matches": [{"x_px": float(stars.x_px[i]), "y_px": float(stars.y_px[i]),
                                 "catalog_id": int(db.star_ids[j])}
                                for i, j in zip(sol.matched_image, sol.matched_catalog, strict=True)]})
    write_json(out, doc)
    if sol.R is None:
        print(f"warpcam solve-attitude: {args.image}: no attitude found ({sol.status}); wrote {out}")
        return EXIT_NO_SOLUTION
    print(f"RA {doc['ra_deg']:.6f}°  Dec {doc['dec_deg']:.6f}°  roll {doc['roll_deg']:.6f}°  "
          f"(±{doc['sigma_cross_boresight_arcsec']:.2f}″ cross-boresight, ±{doc['sigma_roll_arcsec']:.2f}″ roll; "
          f"{len(doc['matches'])} stars, {mode}) → {out}")
    return 0


def read_landmarks_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) pixels and (N, 3) world points from a CSV with a header ``x_px,y_px,X,Y,Z``."""
    path = Path(path)
    want = ["x_px", "y_px", "X", "Y", "Z"]
    rows = []
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path} is not UTF-8 text: {exc}") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, None)
    if header is None or [h.strip() for h in header] != want:
        raise ValueError(f"{path}: line 1 must be the header {','.join(want)}, got {header}")
    for line, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 5:
            raise ValueError(f"{path}: line {line} has {len(row)} fields, expected 5 ({','.join(want)})")
        try:
            vals = [float(c) for c in row]
        except ValueError:
            raise ValueError(f"{path}: line {line}: not numbers: {row}") from None
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"{path}: line {line}: values must be finite, got {row}")
        rows.append(vals)
    if not rows:
        raise ValueError(f"{path}: no landmarks")
    a = np.array(rows)
    return a[:, :2], a[:, 2:]


#: Largest phase angle (sun–body–camera) at which solve-position takes a position from the limb by default.
MAX_LIMB_PHASE_DEG = 135.0


def cmd_solve_position(args) -> int:
    """Camera position from landmarks or from the limb in an image, the attitude and K from a camera file."""
    from ..geometry import MOON, WGS84
    from ..index.cones import angle_between
    from ..io.camera_formats import read_cameras
    from .landmarks import C_from_landmarks
    from .limb import LIMB_EDGE_BIAS_PX, C_from_limb_robust, limb_points_from_image

    out = _check_out(args.out, [args.camera, args.landmarks, args.limb])
    records = read_cameras(args.camera)
    if not 0 <= args.camera_index < len(records):
        raise ValueError(f"{args.camera}: --camera-index {args.camera_index} out of range (0..{len(records) - 1})")
    cam = records[args.camera_index].camera
    if not hasattr(cam, "K"):
        raise ValueError(f"{args.camera}: camera {args.camera_index} is not a pinhole camera")
    t0 = time.perf_counter()
    if (args.landmarks is None) == (args.limb is None):
        raise ValueError("give exactly one of --landmarks CSV and --limb IMAGE")
    if args.landmarks is not None:
        if args.sun is not None or args.body != "wgs84" or args.max_phase_deg is not None:
            raise ValueError("--sun, --body and --max-phase-deg apply to --limb, not to --landmarks")
        x, X = read_landmarks_csv(args.landmarks)
        if len(x) < 2:
            raise ValueError(f"{args.landmarks}: {len(x)} landmark; position needs 2 or more (one landmark fixes only "
                             "a ray)")
        sol = C_from_landmarks(cam.K, cam.R, x, X, sigma_px=args.sigma_px)
        method, n = "landmarks (linear + Gauss–Newton)", len(x)
    else:
        if args.sun is None:
            raise ValueError("--limb needs --sun X Y Z, the direction to the sun in world coordinates")
        if not any(args.sun):
            raise ValueError("--sun must be a direction, got 0 0 0")
        body = {"wgs84": WGS84, "moon": MOON}[args.body]
        img, _ = read_star_image(args.limb)
        if img.shape != (cam.height, cam.width):
            raise ValueError(f"{args.limb} is {img.shape[1]}×{img.shape[0]}, the camera {cam.width}×{cam.height}")
        pts = limb_points_from_image(img, cam.R @ np.asarray(args.sun, float), cam.K)
        if len(pts) < 10:
            raise ValueError(f"{args.limb}: found only {len(pts)} limb points; is the sunlit limb in view?")
        sol, inliers = C_from_limb_robust(cam.K, cam.R, pts, body, sigma_px=args.sigma_px, bias_px=LIMB_EDGE_BIAS_PX)
        to_cam, sun = sol.C - body.center, np.asarray(args.sun, float)
        phase = math.degrees(angle_between(to_cam / np.linalg.norm(to_cam), sun / np.linalg.norm(sun)))
        max_phase = MAX_LIMB_PHASE_DEG if args.max_phase_deg is None else args.max_phase_deg
        if phase > max_phase:
            raise ValueError(f"the body is seen at a phase angle of {phase:.0f}° (> --max-phase-deg "
                             f"{max_phase:g}): the limb points of so thin a crescent are too few and biased "
                             "for a position (measured: 5 σ off at 140°)")
        method, n = f"limb (Christian–Robinson, {body.name}; {len(pts) - int(inliers.sum())} of {len(pts)} edge "\
            "points off the limb rejected)", int(inliers.sum())
    doc = {"format": "warpcam.position/1", "method": method, "points": n, "C": sol.C.tolist(),
           "covariance": sol.covariance.tolist(), "sigma": np.sqrt(np.diag(sol.covariance)).tolist(),
           "rms_px": sol.rms_px, "time_s": time.perf_counter() - t0}
    write_json(out, doc)
    print(f"C = {np.array2string(sol.C, precision=3)} (±{np.array2string(np.array(doc['sigma']), precision=3)}), "
          f"{n} points, {method} → {out}")
    return 0


def add_parsers(sub) -> None:
    """Add ``solve-attitude`` and ``solve-position`` to an argparse subparsers object."""

    s = sub.add_parser("solve-attitude", help="attitude from a star image (lost in space, or tracking with --prior)")
    s.add_argument("image", help="star image (.png ADU, .tif/.exr electrons), e.g. from `warpcam stars`")
    s.add_argument("--fov", type=finite_float, default=None,
                   help="horizontal FOV, degrees (default: from the image header)")
    s.add_argument("--catalog", default="hipparcos", help="hipparcos, a .csv (ra_deg,dec_deg,mag[,id]), a tetra3 .npz")
    s.add_argument("--mag-limit", type=finite_float, default=6.0, help="faintest catalog star in the pattern database")
    s.add_argument("--verification-mag-limit", type=finite_float, default=None,
                   help="faintest catalog star for verification and the final fit (default: --mag-limit)")
    s.add_argument("--epoch", type=finite_float, default=2026.0, help="Julian year for proper motion")
    s.add_argument("--database", default=None, help="pattern database .npz: loaded if it exists, else built and saved")
    s.add_argument("--prior", type=finite_float, nargs=3, metavar=("RA", "DEC", "ROLL"), default=None,
                   help="prior attitude, degrees: tracking mode")
    s.add_argument("--prior-sigma-deg", type=positive_float, default=None,
                   help="prior uncertainty, degrees each axis (tracking; default 1), at most 180")
    s.add_argument("--gain-e-per-adu", type=positive_float, default=1.0)
    s.add_argument("--saturation", type=positive_float, default=None, help="default: the integer type's top code")
    s.add_argument("--psf-sigma-px", type=positive_float, default=1.1)
    s.add_argument("--k-sigma", type=positive_float, default=5.0, help="detection threshold, background σ")
    s.add_argument("--max-stars", type=positive_int, default=80)
    s.add_argument("--min-stars", type=positive_int, default=4)
    s.add_argument("--timeout-s", type=positive_float, default=10.0)
    s.add_argument("--device", default="cpu", help="star detection's Warp device: cpu (default), cuda, cuda:N")
    s.add_argument("--out", required=True, help="result .json")
    s.set_defaults(func=cmd_solve_attitude)

    s = sub.add_parser("solve-position", help="camera position from landmarks or the limb (attitude known)")
    s.add_argument("--camera", required=True, help="camera file (warpcam.cameras/1 JSON, ...) with K and R")
    s.add_argument("--camera-index", type=count, default=0)
    s.add_argument("--landmarks", default=None, help="CSV x_px,y_px,X,Y,Z (world units of the camera file)")
    s.add_argument("--limb", default=None, help="image of a sunlit body on a dark sky")
    s.add_argument("--max-phase-deg", type=positive_float, default=None,
                   help="with --limb: largest phase angle (sun–body–camera) accepted, degrees (default 135)")
    s.add_argument("--body", choices=("wgs84", "moon"), default="wgs84")
    s.add_argument("--sun", type=finite_float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                   help="direction to the sun, world coordinates (with --limb)")
    s.add_argument("--sigma-px", type=positive_float, default=0.2,
                   help="pixel noise σ of the points, for the covariance")
    s.add_argument("--out", required=True, help="result .json")
    s.set_defaults(func=cmd_solve_position)


__all__ = ["EXIT_NO_SOLUTION", "add_parsers", "cmd_solve_attitude", "cmd_solve_position", "read_landmarks_csv",
           "read_star_image"]

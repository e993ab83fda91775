"""The ``warpcam`` command line (also ``python -m warpcam``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from . import geometry as g
from .demo import render_moon, render_stars
from .demo import timed as _timed

WILIBUS_P = np.array([[3, 2, 4, -2], [3, 4, -1, 3], [-1 / 3, 2 / 3, 2 / 3, 1]])


def _fmt(a) -> str:
    return np.array2string(np.asarray(a), precision=6, suppress_small=True, floatmode="maxprec")


def describe_P(P) -> dict:
    """Everything the geometry core reads off a finite P, as plain JSON-able values."""
    K, R, C = g.KRC_from_P(P)
    return {
        "K": K.tolist(),
        "R": R.tolist(),
        "C": C.tolist(),
        "center_homogeneous": g.center_from_P(P).tolist(),
        "principal_point_px": g.principal_point_from_P(P).tolist(),
        "principal_axis": g.principal_axis_from_P(P).tolist(),
        "principal_plane": g.principal_plane_from_P(P).tolist(),
        "vanishing_points": g.vanishing_points_from_P(P).tolist(),
        "origin_image": g.origin_image_from_P(P).tolist(),
        "euler_xyz_extrinsic_deg": g.euler_from_R(R, "xyz", degrees=True).tolist(),
    }


def _print_description(title: str, d: dict, out=sys.stdout) -> None:
    print(title, file=out)
    for key in ("K", "R", "C", "center_homogeneous", "principal_point_px", "principal_axis",
                "vanishing_points", "origin_image", "euler_xyz_extrinsic_deg"):
        val = _fmt(d[key]).replace("\n", "\n" + " " * 26)
        print(f"  {key:<24}{val}", file=out)


def cmd_demo(args) -> int:
    print_seed_examples()
    if args.quick:
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"\nDemo images -> {out}/  (device: {_device_name(args.device)})")
    stars = build_parser().parse_args(["stars", "--out", str(out / "stars.png"), "--device", args.device or "cpu"])
    info = render_stars(stars, out / "stars.png", out / "stars_truth.csv")
    info["attitude"] = f"RA {stars.ra}°, Dec {stars.dec}°, roll {stars.roll}° (boresight on Orion's belt)"
    info["camera"] = f"{stars.width}x{stars.height}, {stars.fov}° FOV, {stars.pixel_pitch_um} µm pixels"
    _print_table("Hipparcos-2 through a star tracker", info)
    moon = build_parser().parse_args(["terrain", "--out", str(out), "--device", args.device or "cpu",
                                      *(["--progress"] if sys.stderr.isatty() else [])])
    info = render_moon(moon, out)
    info["camera"] = f"{moon.width}x{moon.height}, {moon.fov}° FOV, {moon.altitude_km} km above the Moon, looking north"
    _print_table("Procedural lunar terrain from orbit", info)
    return 0


def print_seed_examples() -> None:
    """The seed paper's Wilibus camera and focal-length example, as the geometry core reads them."""
    d = describe_P(WILIBUS_P)
    _print_description("Wilibus camera (seed eq. 24), P =\n" + _fmt(WILIBUS_P), d)
    print("  note: the seed prints C = (-1/3, -10/3, 5/3) and a z vanishing point (6, -2/3);\n"
          "        the null space of P gives C = (31/30, -17/12, 13/30) and P's third column (6, -3/2).")
    print("\nFocal-length example (seed eq. 13-18): C = (0, 0, -3), m = 400 px/unit, 800x800 sensor")
    W = np.array([[1, 1, 5], [-1, 1, 5], [0, 2.5, 5]])
    for f in (4.0, 2.0):
        K = g.K_from_focal_length(f, 400.0, cx_px=400.0, cy_px=400.0)
        cam = g.Camera(K, np.eye(3), [0, 0, -3], 800, 800)
        uv = g.project_points(cam.P, W)
        for Xi, (u, v) in zip(W, uv, strict=True):
            inside = 0 <= u < 800 and 0 <= v < 800
            print(f"  f = {f:g}  X = {_fmt(Xi):<14} centred ({u - 400:+8.1f}, {v - 400:+8.1f})"
                  f"  top-left ({u:7.1f}, {v:7.1f})  {'inside' if inside else 'OUTSIDE the sensor'}")


def _read_P(text: str) -> np.ndarray:
    try:
        obj = json.loads(text)
        if isinstance(obj, dict):
            obj = obj.get("P", obj)
        P = np.asarray(obj, dtype=float)
    except (json.JSONDecodeError, TypeError, ValueError):
        try:
            P = np.array([float(v) for v in text.replace(",", " ").replace(";", " ").split()])
        except ValueError as exc:
            raise ValueError(f"cannot read a 3x4 P from the input: {exc}") from None
    return P.reshape(3, 4) if P.size == 12 else P


def cmd_decompose(args) -> int:
    if args.P == "-":
        text = sys.stdin.read()
    elif args.P.endswith((".json", ".txt")):
        with open(args.P, encoding="utf-8") as fh:
            text = fh.read()
    else:
        text = args.P
    d = describe_P(_read_P(text))
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        _print_description("decomposition of P", d)
    return 0


def _device_name(device: str | None) -> str:
    from .engine import resolve_device

    return resolve_device(device)


def cmd_stars(args) -> int:
    out = Path(args.out)
    info = render_stars(args, out, Path(args.truth) if args.truth else None)
    info["device"] = _device_name(args.device)
    _print_table("stars", info)
    return 0


def cmd_terrain(args) -> int:
    out = Path(args.out)
    info = render_moon(args, out)
    info["device"] = _device_name(args.device)
    _print_table("terrain", info)
    return 0


def _read_points(path: Path) -> np.ndarray:
    if path.suffix.lower() == ".npy":
        pts = np.load(path, allow_pickle=False)
    elif path.suffix.lower() == ".csv":
        with open(path, encoding="utf-8") as fh:
            first = fh.readline()
        skip = 1 if any(c.isalpha() for c in first) else 0
        pts = np.loadtxt(path, delimiter=",", skiprows=skip, ndmin=2)
    else:
        raise ValueError(f"points must be a .npy or .csv file, got {path.name!r}")
    return pts


def cmd_project(args) -> int:
    from .engine import project
    from .io.atomic import atomic_write
    from .io.cameras_json import read_cameras_json

    pts = _read_points(Path(args.points))
    records = read_cameras_json(args.cameras)
    if args.camera:
        records = [r for r in records if r.camera.name in args.camera]
        if not records:
            raise ValueError(f"no camera named {args.camera} in {args.cameras}")
    cams = [r.camera for r in records]
    res, t = _timed(project, pts, cams, device=args.device, near=args.near, far=args.far, margin_px=args.margin_px,
                    zbuffer=args.zbuffer, compact=True, progress=args.progress)
    out = Path(args.out)
    names = np.array([c.name or "" for c in cams])
    if out.suffix.lower() == ".npz":
        atomic_write(out, lambda f: np.savez(f, camera_index=res.camera_index, point_index=res.point_index,
                                             uv=res.uv, depth=res.depth, counts=res.counts, offsets=res.offsets,
                                             camera_names=names))
    elif out.suffix.lower() == ".csv":
        rows = np.column_stack([res.camera_index, res.point_index, res.uv, res.depth])
        atomic_write(out, lambda f: np.savetxt(f, rows, delimiter=",", header="camera,point,u_px,v_px,depth",
                                               comments="", fmt=["%d", "%d", "%.6f", "%.6f", "%.9g"]))
    else:
        raise ValueError(f"--out must end in .npz or .csv, got {out.name!r}")
    _print_table("project", {"points": len(pts), "cameras": len(cams), "visible (all cameras)": int(res.counts.sum()),
                             "per camera": res.counts.tolist(), "project s": t, "device": _device_name(args.device),
                             "out": str(out)})
    return 0


def _print_table(title: str, info: dict, out=sys.stdout) -> None:
    print(f"{title}", file=out)
    for k, v in info.items():
        v = f"{v:.3f}" if isinstance(v, float) else v
        print(f"  {k:<36}{v}", file=out)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="warpcam", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    def device(s):
        s.add_argument("--device", default=None, help="cpu, cuda, cuda:N (default: CUDA when present, else CPU)")

    s = sub.add_parser("demo", help="the seed's cameras, Hipparcos through a star tracker, lunar terrain from orbit")
    s.add_argument("--out", default="out", help="folder for the images (default ./out)")
    s.add_argument("--quick", action="store_true", help="only the seed's worked examples (no images)")
    device(s)
    s.set_defaults(func=cmd_demo)

    s = sub.add_parser("decompose", help="P (12 numbers, JSON, or a .json/.txt file; '-' for stdin) -> K, R, C, ...")
    s.add_argument("P")
    s.add_argument("--json", action="store_true", help="print JSON instead of a table")
    s.set_defaults(func=cmd_decompose)

    s = sub.add_parser("stars", help="render a star field through a star-tracker camera")
    s.add_argument("--catalog", default="hipparcos", help="hipparcos, synthetic, a .csv (ra_deg,dec_deg,mag[,id]) "
                   "or a tetra3 .npz")
    s.add_argument("--synthetic-n", type=int, default=1_000_000, help="stars in the synthetic sky")
    s.add_argument("--synthetic-radius-deg", type=float, default=180.0,
                   help="synthetic stars fill a cap of this radius around the boresight (180: the whole sky)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--epoch", type=float, default=2026.0, help="Julian year for proper motion")
    s.add_argument("--mag-limit", type=float, default=None)
    s.add_argument("--ra", type=float, default=83.8, help="boresight right ascension, degrees")
    s.add_argument("--dec", type=float, default=-1.2, help="boresight declination, degrees")
    s.add_argument("--roll", type=float, default=0.0, help="degrees; 0 = celestial north up")
    s.add_argument("--fov", type=float, default=20.0, help="horizontal field of view, degrees")
    s.add_argument("--width", type=int, default=1024)
    s.add_argument("--height", type=int, default=1024)
    s.add_argument("--pixel-pitch-um", type=float, default=5.5)
    s.add_argument("--exposure-s", type=float, default=1.0)
    s.add_argument("--psf-sigma-px", type=float, default=1.1)
    s.add_argument("--read-noise-e", type=float, default=6.0)
    s.add_argument("--dark-current-e-s", type=float, default=20.0)
    s.add_argument("--full-well-e", type=float, default=20_000.0)
    s.add_argument("--bit-depth", type=int, default=8)
    s.add_argument("--no-shot-noise", action="store_true")
    s.add_argument("--out", required=True, help="image: .png (ADU), .tif/.exr (electrons)")
    s.add_argument("--truth", default=None, help="CSV of true centroids (x_px, y_px, mag, id, flux_e)")
    device(s)
    s.set_defaults(func=cmd_stars)

    s = sub.add_parser("terrain", help="procedural lunar terrain from orbit: shaded PNG and depth EXR")
    s.add_argument("--size", type=int, default=2048, help="height-map samples per side")
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--altitude-km", type=float, default=100.0)
    s.add_argument("--fov", type=float, default=60.0, help="horizontal field of view, degrees")
    s.add_argument("--width", type=int, default=1280)
    s.add_argument("--height", type=int, default=720)
    s.add_argument("--out", default="out", help="folder for moon.png and moon_depth.exr")
    s.add_argument("--progress", action="store_true", help="progress bar while the craters are made")
    s.add_argument("--heightmap", default=None, help="an image to use instead of the procedural terrain "
                   "(16-bit PNG/TIFF, EXR, ...; integer images scaled to [0, 1])")
    s.add_argument("--height-scale-m", type=float, default=None,
                   help="metres per height unit (default: the grid spacing for procedural heights, 5000 for images)")
    device(s)
    s.set_defaults(func=cmd_terrain)

    s = sub.add_parser("project", help="points (.npy/.csv) through cameras (warpcam.cameras/1 JSON) -> visible set")
    s.add_argument("points")
    s.add_argument("cameras")
    s.add_argument("--out", required=True, help=".npz or .csv")
    s.add_argument("--camera", action="append", help="only this camera (repeatable)")
    s.add_argument("--near", type=float, default=None)
    s.add_argument("--far", type=float, default=None)
    s.add_argument("--margin-px", type=float, default=0.0)
    s.add_argument("--zbuffer", action="store_true")
    s.add_argument("--progress", action="store_true", help="progress bar over chunks")
    device(s)
    s.set_defaults(func=cmd_project)

    # listed for --help; main() hands `compare ...` to warpcam.compare.cli before this parser runs
    sub.add_parser("compare", add_help=False, help="render a .blend camera with Cycles and check the camera model "
                   "pixel by pixel (warpcam compare --help)")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["compare"]:  # its own parser, options included (see warpcam.compare.cli)
        from .compare.cli import main_compare

        return main_compare(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, OSError) as exc:
        print(f"warpcam {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

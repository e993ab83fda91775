"""The ``warpcam`` command line (also ``python -m warpcam``)."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from . import geometry as g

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
    return 0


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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="warpcam", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("demo", help="decompose the seed's cameras and print what P says")
    s.set_defaults(func=cmd_demo)
    s = sub.add_parser("decompose", help="P (12 numbers, JSON, or a .json/.txt file; '-' for stdin) -> K, R, C, ...")
    s.add_argument("P")
    s.add_argument("--json", action="store_true", help="print JSON instead of a table")
    s.set_defaults(func=cmd_decompose)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, OSError) as exc:
        print(f"warpcam {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

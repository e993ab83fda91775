"""The README's Python examples run as printed, and compute what an independent float64 reference computes."""

import os
import re
from pathlib import Path

import numpy as np
import pytest

import warpcam as wc

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


@pytest.fixture(scope="module")
def namespace(tmp_path_factory):
    blocks = python_blocks()
    assert len(blocks) >= 3, "the README should show the geometry, engine and star-field examples"
    ns: dict = {}
    cwd = Path.cwd()
    try:
        os.chdir(tmp_path_factory.mktemp("readme"))
        for block in blocks:
            exec(compile(block, str(README), "exec"), ns)
        ns["_cwd"] = Path.cwd()
    finally:
        os.chdir(cwd)
    return ns


def test_decomposition_example_gives_the_corrected_wilibus_center(namespace):
    np.testing.assert_allclose(namespace["C"], [31 / 30, -17 / 12, 13 / 30], atol=1e-12)


def test_engine_example_counts_one_point_per_covered_pixel(namespace):
    r, cams, X = namespace["r"], namespace["cams"], namespace["X"].astype(np.float64)
    for m, cam in enumerate(cams):
        uv = wc.project_points(cam.P, X)
        front = wc.depth_from_P(cam.P, X) > 0
        inside = front & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
        pixels = np.unique(np.floor(uv[inside]).astype(np.int64) @ [1, cam.width])
        np.testing.assert_allclose(r.counts[m], len(pixels), rtol=1e-4)  # z-buffer: one winner per pixel


def test_star_field_example_shows_the_stars_a_float64_projection_puts_on_the_image(namespace):
    sf, cam = namespace["sf"], namespace["cam"]
    d = wc.load_hipparcos().directions(2026.0)
    uv = wc.project_points(cam.P, d)
    on = (wc.depth_from_P(cam.P, d) > 0) & np.all((uv >= 0) & (uv < [cam.width, cam.height]), axis=1)
    assert len(sf.x_px) == int(on.sum())
    np.testing.assert_allclose(np.sort(sf.x_px), np.sort(uv[on, 0]), atol=1e-9)
    assert (namespace["_cwd"] / "stars.png").is_file()

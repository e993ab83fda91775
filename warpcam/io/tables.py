"""Tables the commands write: the visible set of ``warpcam project`` (CSV or NPZ) and the true star centroids
of ``warpcam stars --truth`` (CSV).

Writers only write (to the path they are given: a temporary file of an
:class:`~warpcam.io.atomic.AtomicFileSet`, or a final path); the layouts are on the docs' file-formats page.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Header of the visible-set CSV.
VISIBLE_CSV_HEADER = "camera,point,u_px,v_px,depth"
#: Header of the star-truth CSV.
STAR_TRUTH_CSV_HEADER = "x_px,y_px,mag,id,flux_e"


def write_visible_csv(path, visible, *, progress: bool = False, block_rows: int = 200_000) -> Path:
    """The visible set (a :class:`~warpcam.engine.results.CompactProjection`) as CSV, one row per visible point.

    Columns ``camera, point, u_px, v_px, depth``; written in blocks of ``block_rows`` rows (a progress bar over
    them with ``progress``), so the text of a large set is never held in memory at once.
    """
    path = Path(path)
    n = len(visible.point_index)
    blocks = range(0, n, block_rows)
    if progress and n > block_rows:
        from tqdm.auto import tqdm

        blocks = tqdm(blocks, desc=f"writing {path.name}", unit="block")
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        fh.write(VISIBLE_CSV_HEADER + "\n")
        for s in blocks:
            e = s + block_rows
            rows = np.column_stack([visible.camera_index[s:e], visible.point_index[s:e], visible.uv[s:e],
                                    visible.depth[s:e]])
            np.savetxt(fh, rows, delimiter=",", fmt=["%d", "%d", "%.6f", "%.6f", "%.9g"])
    return path


def write_visible_npz(path, visible, camera_names) -> Path:
    """The visible set as ``.npz``: ``camera_index, point_index, uv, depth, counts, offsets, camera_names``."""
    path = Path(path)
    with open(path, "wb") as fh:
        np.savez(fh, camera_index=visible.camera_index, point_index=visible.point_index, uv=visible.uv,
                 depth=visible.depth, counts=visible.counts, offsets=visible.offsets,
                 camera_names=np.asarray(camera_names))
    return path


def write_star_truth_csv(path, x_px, y_px, mag, ids, flux_e) -> Path:
    """The true centroids of a star field, one row per star on the image: ``x_px, y_px, mag, id, flux_e``."""
    path = Path(path)
    rows = np.rec.fromarrays([np.asarray(x_px, np.float64), np.asarray(y_px, np.float64), np.asarray(mag, np.float64),
                              np.asarray(ids, np.int64), np.asarray(flux_e, np.float64)])  # ids stay int64 (Gaia)
    np.savetxt(path, rows, delimiter=",", header=STAR_TRUTH_CSV_HEADER, comments="",
               fmt=["%.6f", "%.6f", "%.4f", "%d", "%.3f"])
    return path

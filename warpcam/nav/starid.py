"""Star identification: lost-in-space by geometric hashing of 4-star patterns, and tracking from a prior.

Lost in space (after tetra3: G. Brown, "Tetra3", ESA 2023, and J. Brown and K. Stubis, "TETRA: Star
Identification with Hash Tables", AIAA/USU SmallSat 2017):

- **Database** (:func:`build_pattern_database`, once per field of view and magnitude limit): catalog stars to
  ``mag_limit`` at an epoch, thinned brightest-first so that no two *pattern stars* are closer than
  ``separation_deg`` (a roughly uniform ``pattern_stars_per_fov``); every 4-star combination of pattern
  stars whose six pairwise angles are all ≤ ``pattern_size_deg`` (default the field of view) is a pattern. Its
  key is the five smaller chord lengths divided by the largest, each quantised to ``bins`` levels; the
  patterns are stored sorted by key (binary search), with their largest angle and their stars ordered by
  distance from the pattern's centroid (a labelling that both sides can reproduce).
- **Solve** (:func:`solve_lost_in_space`): image stars → unit vectors through K; the brightest ones, thinned
  with the same separation, form 4-star patterns in order of brightness; each pattern's ratios (± an error
  bound) select database patterns by key, then by ratio and largest angle; the four pairs give an attitude
  (Wahba, SVD); the attitude is **verified** by projecting the catalog through the camera with the engine
  (:func:`warpcam.project`) and counting image stars within ``match_radius_px`` of a prediction. A solution
  is accepted when the chance of that many matches by accident (binomial, with the fraction of the image
  covered by match discs) is below ``false_probability``; it is then refined by Wahba over all matches.

Tracking (:func:`track`): the catalog is projected through the prior attitude; candidate pairs (image star,
prediction) within the prior's uncertainty make attitude hypotheses from pairs of the brightest image stars
(kept when the two angles agree), scored by consensus (a deterministic, exhaustive RANSAC), then the
catalog is re-projected through the solution and matched within a few pixels, and Wahba re-solved, until the
match set stops changing. False stars (hot pixels, planets, cosmic rays) simply never match.
"""

from __future__ import annotations

import itertools
import math
import numbers
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data.catalogs import StarCatalog
from ..geometry.camera import Camera, as_K
from ..geometry.checks import as_float_array, as_rotation, as_size
from ..geometry.rotation_formats import rotvec_from_R
from ..io.archives import read_archive, write_archive
from .rays import bearings_from_pixels
from .wahba import AttitudeSolution, R_from_directions, _R_svd

DB_FORMAT = "warpcam.patterns/1"


@dataclass(frozen=True, eq=False)
class PatternDatabase:
    """A 4-star pattern hash database for one field of view.

    Attributes
    ----------
    fov_deg, mag_limit, verification_mag_limit, epoch_jyear, separation_deg, pattern_size_deg : float
        Build parameters (pattern stars to ``mag_limit``, verification stars to ``verification_mag_limit``).
    bins : int
        Quantisation levels per edge ratio.
    star_vectors : (S, 3) float64
        ICRS unit vectors of the catalog stars kept (to ``verification_mag_limit``; all are used for
        verification and refinement).
    star_ids : (S,) int64
    star_mag : (S,) float64
    pattern_star : (S,) bool
        Which of them are pattern stars.
    patterns : (P, 4) int32
        Star rows of each pattern, in centroid-distance order.
    keys : (P,) int64
        Sorted hash keys.
    ratios : (P, 5) float32
        Sorted edge ratios (smaller chords / largest).
    largest_rad : (P,) float32
        Largest pairwise angle of each pattern.
    """

    fov_deg: float
    mag_limit: float
    verification_mag_limit: float
    epoch_jyear: float
    separation_deg: float
    pattern_size_deg: float
    bins: int
    star_vectors: np.ndarray
    star_ids: np.ndarray
    star_mag: np.ndarray
    pattern_star: np.ndarray
    patterns: np.ndarray
    keys: np.ndarray
    ratios: np.ndarray
    largest_rad: np.ndarray

    _ARRAYS = ("star_vectors", "star_ids", "star_mag", "pattern_star", "patterns", "keys", "ratios", "largest_rad")
    _SCALARS = ("fov_deg", "mag_limit", "verification_mag_limit", "epoch_jyear", "separation_deg",
                "pattern_size_deg", "bins")

    def save(self, path) -> Path:
        """Write the database to a ``.npz`` (atomically; :func:`warpcam.io.archives.write_archive`)."""
        return write_archive(path, DB_FORMAT, {**{k: getattr(self, k) for k in self._ARRAYS},
                                               **{k: getattr(self, k) for k in self._SCALARS}})

    @classmethod
    def load(cls, path) -> PatternDatabase:
        """Read a database written by :meth:`save`; ValueError naming the file and what is wrong."""
        z = read_archive(path, DB_FORMAT, cls._ARRAYS + cls._SCALARS, what="warpcam pattern database")
        scalars = {k: z[k].item() for k in cls._SCALARS}
        scalars["bins"] = int(scalars["bins"])
        return cls(**scalars, **{k: z[k] for k in cls._ARRAYS})

    def __len__(self) -> int:
        return len(self.keys)

    def check_built_from(self, catalog: StarCatalog, epoch_jyear: float) -> None:
        """Raise ValueError unless this database holds ``catalog``'s stars to its verification magnitude, at
        ``epoch_jyear``: the same ids, magnitudes and directions (a database reused with another catalog or
        epoch would identify stars that are not there)."""
        if abs(self.epoch_jyear - float(epoch_jyear)) > 1e-9:
            raise ValueError(f"the pattern database is for epoch {self.epoch_jyear}, not {epoch_jyear}")
        sub = catalog.select(np.flatnonzero(catalog.mag <= self.verification_mag_limit))
        same = (len(sub) == len(self.star_ids) and np.array_equal(sub.ids, self.star_ids)
                and np.array_equal(sub.mag, self.star_mag)
                and np.allclose(sub.directions(self.epoch_jyear)[:, :3], self.star_vectors, rtol=0, atol=1e-12))
        if not same:
            raise ValueError(f"the pattern database holds {len(self.star_ids)} stars to magnitude "
                             f"{self.verification_mag_limit} that are not this catalog's ({len(sub)}): it was built "
                             "from another catalog")


def _thin(vectors: np.ndarray, order: np.ndarray, separation_rad: float) -> np.ndarray:
    """Indices (into vectors) kept brightest-first with no two closer than ``separation_rad``."""
    cos_sep = math.cos(separation_rad)
    kept: list[int] = []
    kv = np.empty((len(order), 3))
    for i in order:
        if kept and np.max(kv[: len(kept)] @ vectors[i]) > cos_sep:
            continue
        kv[len(kept)] = vectors[i]
        kept.append(int(i))
    return np.array(kept, dtype=np.int64)


def _edges(v: np.ndarray) -> np.ndarray:
    """(..., 6) chord lengths of (..., 4, 3) unit vectors, pairs (01, 02, 03, 12, 13, 23)."""
    i, j = np.array([0, 0, 0, 1, 1, 2]), np.array([1, 2, 3, 2, 3, 3])
    return np.linalg.norm(v[..., i, :] - v[..., j, :], axis=-1)


def _pattern_features(v: np.ndarray, bins: int):
    """Sorted ratios (..., 5), largest angle (...), key (...) and centroid-distance order (..., 4)."""
    e = np.sort(_edges(v), axis=-1)
    ratios = e[..., :5] / e[..., 5:6]
    largest = 2.0 * np.arcsin(np.minimum(e[..., 5] / 2.0, 1.0))
    q = np.minimum((ratios * bins).astype(np.int64), bins - 1)
    key = np.zeros(q.shape[:-1], np.int64)
    for k in range(5):
        key = key * bins + q[..., k]
    c = v.mean(axis=-2, keepdims=True)
    order = np.argsort(np.linalg.norm(v - c, axis=-1), axis=-1, kind="stable")
    return ratios, largest, key, order


def build_pattern_database(catalog: StarCatalog, fov_deg: float, mag_limit: float, *,
                           verification_mag_limit: float | None = None, epoch_jyear: float | None = None,
                           pattern_stars_per_fov: float = 14.0, pattern_size_deg: float | None = None,
                           bins: int = 64) -> PatternDatabase:
    """Build a pattern database for a camera of ``fov_deg`` (the narrower full field) and a magnitude limit.

    Parameters
    ----------
    catalog : StarCatalog
    fov_deg : float
        Full field of view (the narrower side), degrees.
    mag_limit : float
        Faintest pattern star.
    verification_mag_limit : float, optional
        Faintest star kept for verification and the final fit (default ``mag_limit``); a limit near the
        tracker's detection limit matches more stars and pins the roll better.
    epoch_jyear : float, optional
        Epoch of the star directions (proper motion); default the catalog's.
    pattern_stars_per_fov : float
        Target density of pattern stars: separation ``= fov / √(pattern_stars_per_fov)`` · 0.6.
    pattern_size_deg : float, optional
        Largest pairwise angle of a pattern (default ``fov``: smaller databases miss images whose few bright
        stars are spread across the field).
    bins : int
        Quantisation of each edge ratio.
    """
    if not isinstance(catalog, StarCatalog):
        raise TypeError(f"catalog must be a StarCatalog, got {type(catalog).__name__}")
    fov = float(fov_deg)
    if not 0.5 <= fov <= 90:
        raise ValueError(f"fov_deg must lie in [0.5, 90], got {fov_deg}")
    size = fov if pattern_size_deg is None else float(pattern_size_deg)
    sep = 0.6 * fov / math.sqrt(float(pattern_stars_per_fov))
    vlim = float(mag_limit) if verification_mag_limit is None else float(verification_mag_limit)
    if vlim < float(mag_limit):
        raise ValueError(f"verification_mag_limit ({vlim}) must not be brighter than mag_limit ({mag_limit})")
    if np.count_nonzero(catalog.mag <= float(mag_limit)) < 4:
        raise ValueError(f"only {np.count_nonzero(catalog.mag <= float(mag_limit))} catalog stars are brighter "
                         f"than mag_limit {mag_limit}")
    sub = catalog.select(np.flatnonzero(catalog.mag <= vlim))
    vec = sub.directions(epoch_jyear)[:, :3]
    mag = sub.mag
    bright = np.flatnonzero(mag <= float(mag_limit))
    pat = _thin(vec, bright[np.argsort(mag[bright], kind="stable")], math.radians(sep))
    pv = vec[pat]
    cos_size = math.cos(math.radians(size))
    near = (pv @ pv.T) >= cos_size
    np.fill_diagonal(near, False)
    combos: dict[int, np.ndarray] = {}
    rows = []
    for i in range(len(pat)):
        nb = np.flatnonzero(near[i, i + 1:]) + i + 1
        m = len(nb)
        if m < 3:
            continue
        if m not in combos:
            combos[m] = np.array(list(itertools.combinations(range(m), 3)), dtype=np.int64)
        c = combos[m]
        a, b, d = nb[c[:, 0]], nb[c[:, 1]], nb[c[:, 2]]
        ok = near[a, b] & near[a, d] & near[b, d]
        if ok.any():
            rows.append(np.column_stack([np.full(ok.sum(), i), a[ok], b[ok], d[ok]]))
    quads = pat[np.concatenate(rows)] if rows else np.zeros((0, 4), np.int64)
    ratios, largest, keys, order = _pattern_features(vec[quads], bins)
    quads = np.take_along_axis(quads, order, axis=1)
    srt = np.argsort(keys, kind="stable")
    is_pat = np.zeros(len(vec), bool)
    is_pat[pat] = True
    return PatternDatabase(fov_deg=fov, mag_limit=float(mag_limit), verification_mag_limit=vlim, epoch_jyear=float(
        sub.epoch_jyear if epoch_jyear is None else epoch_jyear), separation_deg=sep, pattern_size_deg=size,
        bins=int(bins), star_vectors=vec, star_ids=sub.ids.copy(), star_mag=mag.copy(), pattern_star=is_pat,
        patterns=quads[srt].astype(np.int32), keys=keys[srt], ratios=ratios[srt].astype(np.float32),
        largest_rad=largest[srt].astype(np.float32))


@dataclass(frozen=True)
class StarSolution:
    """An identified star image.

    Attributes
    ----------
    R : (3, 3) float64
        World (ICRS) → camera rotation; None when not solved.
    covariance_rad2 : (3, 3) float64
        Of the camera-frame error rotation (cross-boresight x, y; roll z).
    matched_image : (K,) int64
        Image star indices matched ...
    matched_catalog : (K,) int64
        ... to these database/catalog rows.
    probability_false : float
        Chance of the verification matches by accident.
    residual_rms_rad : float
    time_s : float
    patterns_tried : int
    status : str
        "solved", "no match", "too few stars".
    """

    R: np.ndarray | None
    covariance_rad2: np.ndarray | None
    matched_image: np.ndarray
    matched_catalog: np.ndarray
    probability_false: float
    residual_rms_rad: float
    time_s: float
    patterns_tried: int
    status: str


def _project(vectors: np.ndarray, camera: Camera, margin_px: float = 0.0):
    """Catalog rows and float64 pixels of the stars inside the image (the engine culls, float64 positions)."""
    from ..engine import project

    d = np.zeros((len(vectors), 4))
    d[:, :3] = vectors
    res = project(d, camera, device="cpu", compact=True, margin_px=margin_px, threads=1)
    idx = np.asarray(res.point_index, dtype=np.int64)
    x = vectors[idx] @ camera.M.T
    return idx, x[:, :2] / x[:, 2:3]


def _match_nearest(pred: np.ndarray, xy: np.ndarray, radius_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Mutually nearest (prediction, image star) pairs closer than radius: (pred rows, image rows)."""
    if len(pred) == 0 or len(xy) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    d2 = np.sum((pred[:, None, :] - xy[None, :, :]) ** 2, axis=2)
    j = d2.argmin(axis=1)
    i = d2.argmin(axis=0)
    rows = np.flatnonzero((i[j] == np.arange(len(pred))) & (d2[np.arange(len(pred)), j] < radius_px**2))
    return rows, j[rows]


def _log_binom_tail(n: int, k: int, p: float) -> float:
    """log P(X ≥ k), X ~ Binomial(n, p)."""
    if k <= 0:
        return 0.0
    if k > n:
        return -math.inf
    terms = [math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * math.log(p)
             + (n - i) * math.log1p(-p) for i in range(k, n + 1)]
    m = max(terms)
    return m + math.log(sum(math.exp(t - m) for t in terms))


def _log_false_match(predicted: int, image_stars: int, matched: int, used: int, radius_px: float, width: int,
                     height: int) -> float:
    """log of the chance that ``matched`` of ``image_stars`` land within ``radius_px`` of one of ``predicted``
    catalog stars on a ``width × height`` image by accident, ``used`` of them having made the attitude
    (binomial over the other stars, each hitting the match discs' share of the image)."""
    p_hit = min(0.5, predicted * math.pi * radius_px**2 / (width * height))
    return _log_binom_tail(image_stars - used, matched - used, p_hit)


#: Centroid error not in a star's own fit σ (blends with faint neighbours, PSF mismatch), pixels: added in
#: quadrature. 0.03 px makes the attitude covariance match the errors on the benchmark images.
CENTROID_SYSTEMATIC_PX = 0.03


def _image_inputs(xy_px, K, width, height, centroid_sigma_px, n_max: int | None = None):
    """Validated centroids (first ``n_max``), K, size, and per-star centroid σ in pixels, with
    :data:`CENTROID_SYSTEMATIC_PX` added in quadrature."""
    xy = as_float_array("xy_px", xy_px, (None, 2))[:n_max]
    K = as_K(K)
    width, height = as_size("width", width), as_size("height", height)
    sig = as_float_array("centroid_sigma_px", centroid_sigma_px)
    if sig.ndim == 1:
        sig = sig[:n_max]
    try:
        sig = np.broadcast_to(sig, (len(xy),)).astype(np.float64)
    except ValueError:
        raise ValueError(f"centroid_sigma_px must be a number or one per star ({len(xy)}), got shape "
                         f"{np.shape(centroid_sigma_px)}") from None
    if np.any(sig <= 0):
        raise ValueError(f"centroid_sigma_px must be positive, got min {sig.min()}")
    return xy, K, width, height, np.sqrt(sig**2 + CENTROID_SYSTEMATIC_PX**2)


def _camera(K, width: int, height: int, R) -> Camera:
    return Camera(K, R, np.zeros(3), width, height)


def _refine(db_vectors, cam_K, width, height, R, xy, b, sigma_rad, radius_px, rounds=4):
    """Re-project, match, re-solve Wahba weighted by the image stars' ``sigma_rad`` (the first round within 3
    radii, then within the radius) until the matches repeat; returns (solution, catalog rows, image rows)."""
    sol = None
    rows = cols = np.zeros(0, np.int64)
    for k in range(rounds):
        radius = 3 * radius_px if k == 0 else radius_px
        idx, pred = _project(db_vectors, _camera(cam_K, width, height, R), margin_px=radius)
        r_, c_ = _match_nearest(pred, xy, radius)
        if len(r_) < 2:
            break
        new_rows, new_cols = idx[r_], c_
        sol = R_from_directions(b[new_cols], db_vectors[new_rows], sigma_rad=sigma_rad[new_cols])
        same = k > 0 and np.array_equal(new_rows, rows) and np.array_equal(new_cols, cols)
        rows, cols, R = new_rows, new_cols, sol.R
        if same:
            break
    return sol, rows, cols


def solve_lost_in_space(xy_px, K, width: int, height: int, db: PatternDatabase, *, pattern_checking_stars: int = 12,
                        max_ratio_error: float = 0.004, max_largest_error: float = 0.01,
                        match_radius_px: float = 2.0, verification_stars: int = 40, false_probability: float = 1e-9,
                        centroid_sigma_px=0.1, min_stars: int = 4,
                        timeout_s: float | None = None) -> StarSolution:
    """Identify stars with no prior attitude (see the module docstring).

    Parameters
    ----------
    xy_px : (N, 2) array_like
        Image star centroids, **brightest first** (e.g. :class:`warpcam.nav.centroid.Stars` ``.xy``).
    K : (3, 3) array_like
        Camera calibration (pixel convention: warpcam's).
    width, height : int
        Image size, pixels.
    db : PatternDatabase
    pattern_checking_stars : int
        Brightest (thinned) image stars whose 4-combinations are tried.
    max_ratio_error : float
        Tolerance on each edge ratio.
    max_largest_error : float
        Relative tolerance on the largest angle (the field of view is known through K).
    match_radius_px : float
        Verification match radius.
    verification_stars : int
        Brightest image stars used for verification.
    false_probability : float
        Accept when the chance of the verification matches by accident is below this.
    centroid_sigma_px : float or (N,) array_like
        Centroid 1σ, pixels (e.g. :attr:`warpcam.nav.centroid.Stars.sigma_px`), with
        :data:`CENTROID_SYSTEMATIC_PX` added in quadrature: weights of the final Wahba fit and its covariance.
    min_stars : int
        Fewer image stars: status "too few stars".
    timeout_s : float, optional
        Give up after this many seconds.
    """
    t0 = time.perf_counter()
    if not isinstance(db, PatternDatabase):
        raise TypeError(f"db must be a PatternDatabase, got {type(db).__name__}")
    xy, K, width, height, sig_px = _image_inputs(xy_px, K, width, height, centroid_sigma_px)
    empty = np.zeros(0, np.int64)
    if len(xy) < max(4, min_stars):
        return StarSolution(None, None, empty, empty, 1.0, math.nan, time.perf_counter() - t0, 0, "too few stars")
    f_px = math.sqrt(K[0, 0] * K[1, 1])
    sigma_rad = sig_px / f_px
    b = bearings_from_pixels(K, xy)
    cand = _thin(b, np.arange(len(b)), math.radians(db.separation_deg))[:pattern_checking_stars]
    nver = min(len(xy), verification_stars)
    xy_v = xy[:nver]
    tried = 0
    n = len(cand)
    quads = sorted(itertools.combinations(range(n), 4), key=lambda q: (q[3], q))
    bins = db.bins
    mult = bins ** np.arange(4, -1, -1, dtype=np.int64)
    for q in quads:
        if timeout_s is not None and time.perf_counter() - t0 > timeout_s:
            break
        tried += 1
        v = b[cand[list(q)]]
        ratios, largest, _, order = _pattern_features(v, bins)
        if largest > math.radians(db.pattern_size_deg) * (1 + max_largest_error):
            continue
        lo = np.floor((ratios - max_ratio_error) * bins).astype(np.int64).clip(0, bins - 1)
        hi = np.floor((ratios + max_ratio_error) * bins).astype(np.int64).clip(0, bins - 1)
        grids = np.array(list(itertools.product(*[range(a, c + 1) for a, c in zip(lo, hi, strict=True)])))
        keys = grids @ mult
        starts = np.searchsorted(db.keys, keys, side="left")
        ends = np.searchsorted(db.keys, keys, side="right")
        hits = np.concatenate([np.arange(s, e) for s, e in zip(starts, ends, strict=True) if e > s] or [empty])
        if len(hits) == 0:
            continue
        ok = (np.abs(db.ratios[hits] - ratios).max(axis=1) <= max_ratio_error) & (
            np.abs(db.largest_rad[hits] - largest) <= max_largest_error * largest)
        img_v = v[order]
        for h in hits[ok]:
            cat_v = db.star_vectors[db.patterns[h]]
            R = _R_svd(img_v.T @ cat_v)
            if np.max(np.linalg.norm(img_v - cat_v @ R.T, axis=1)) > 5 * match_radius_px / f_px:
                continue
            _, pred = _project(db.star_vectors, _camera(K, width, height, R), margin_px=0.0)
            rows, _ = _match_nearest(pred, xy_v, match_radius_px)
            logp = _log_false_match(len(pred), nver, len(rows), 4, match_radius_px, width, height)
            if logp > math.log(false_probability):
                continue
            sol, mrows, mcols = _refine(db.star_vectors, K, width, height, R, xy, b, sigma_rad, match_radius_px)
            if sol is None:
                continue
            return StarSolution(sol.R, sol.covariance_rad2, mcols, mrows, math.exp(logp),
                                float(np.sqrt(np.mean(sol.residuals_rad**2))), time.perf_counter() - t0, tried,
                                "solved")
    return StarSolution(None, None, empty, empty, 1.0, math.nan, time.perf_counter() - t0, tried, "no match")


#: (hypothesis, pair) products scored at a time by :func:`_vote_attitude` (32 MB of float64).
VOTE_CHUNK = 4_000_000


def _vote_attitude(b, xy, pi, ii, s_pred, thr_rad: float, m: int, score_stars: int = 25):
    """Exhaustive consensus over candidate pairings of the ``m`` brightest image stars.

    ``(pi[k], ii[k])`` pairs prediction rows of ``s_pred`` (unit vectors) with image stars. Every two image stars
    among the first ``m`` and every pairing of each with a candidate prediction whose mutual angle agrees
    within ``thr_rad`` gives an attitude (two-vector SVD, batched); the one under which most of the first
    ``score_stars`` image stars have a candidate prediction within ``thr_rad`` wins. None without hypotheses.
    """
    cos_thr = math.cos(thr_rad)
    cands = [pi[ii == i] for i in range(min(m, len(b)))]
    H_b, H_s = [], []
    for i, j in itertools.combinations(range(len(cands)), 2):
        if len(cands[i]) == 0 or len(cands[j]) == 0 or b[i] @ b[j] > math.cos(math.radians(0.5)):
            continue
        P, Q = np.meshgrid(cands[i], cands[j], indexing="ij")
        P, Q = P.ravel(), Q.ravel()
        ang_img = math.acos(min(1.0, float(b[i] @ b[j])))
        ang_cat = np.arccos(np.clip(np.sum(s_pred[P] * s_pred[Q], axis=1), -1, 1))
        ok = np.abs(ang_cat - ang_img) < 2 * thr_rad
        for p, q in zip(P[ok], Q[ok], strict=True):
            H_b.append((i, j))
            H_s.append((p, q))
    if not H_b:
        return None
    hb, hs = np.array(H_b), np.array(H_s)
    B = np.einsum("hki,hkj->hij", b[hb], s_pred[hs])  # Σ b sᵀ over the two pairs
    U, _, Vt = np.linalg.svd(B)
    d = np.linalg.det(U) * np.linalg.det(Vt)
    U[:, :, 2] *= d[:, None]
    R = U @ Vt  # (H, 3, 3)
    n_img = min(score_stars, len(b))
    sel = ii < n_img
    s_c, i_c = s_pred[pi[sel]], ii[sel]
    score = np.zeros(len(R), np.int64)
    star_cols = [cols for cols in (i_c == k for k in range(n_img)) if cols.any()]  # each image star's pairs
    step = max(1, VOTE_CHUNK // max(1, len(i_c)))  # hypotheses scored at a time: memory bounded
    for h0 in range(0, len(R), step):
        dots = np.einsum("hij,kj,ki->hk", R[h0:h0 + step], s_c, b[i_c])  # (h, pairs): b_i · R s_p
        for cols in star_cols:
            score[h0:h0 + step] += (dots[:, cols] > cos_thr).any(axis=1)
    return R[int(np.argmax(score))]


def within_prior(R, R_prior, prior_sigma_deg: float) -> bool:
    """Whether attitude ``R`` lies within the prior's 3σ: the rotation from ``R_prior`` to it at most √3 · 3σ
    (3σ on each of three axes)."""
    moved = float(np.linalg.norm(rotvec_from_R(np.asarray(R) @ np.asarray(R_prior).T)))
    return moved <= math.sqrt(3) * math.radians(3 * prior_sigma_deg)


def track(xy_px, K, width: int, height: int, star_vectors, R_prior, *, prior_sigma_deg: float = 1.0,
          match_radius_px: float = 2.0, centroid_sigma_px=0.1, max_stars: int = 60,
          min_matches: int = 4, hypothesis_stars: int = 8, false_probability: float = 1e-9) -> StarSolution:
    """Attitude from a prior (tracking mode): predicted catalog stars, RANSAC over nearby pairs, refinement.

    Parameters
    ----------
    xy_px : (N, 2) array_like
        Image centroids, brightest first.
    K : (3, 3) array_like
    width, height : int
    star_vectors : (S, 3) array_like
        Catalog unit vectors (ICRS), e.g. a database's pattern-magnitude stars,
        ``db.star_vectors[db.star_mag <= db.mag_limit]`` (fainter ones cost time in the hypothesis stage and
        gain little).
    R_prior : (3, 3) array_like
        Prior world → camera rotation.
    prior_sigma_deg : float
        Prior uncertainty (each axis); candidate pairs lie within ``3σ`` (and ``3σ`` of roll at the corner).
    match_radius_px : float
        Final match radius.
    centroid_sigma_px : float or (N,) array_like
        Centroid 1σ, pixels, as in :func:`solve_lost_in_space`.
    max_stars : int
        Brightest image stars used.
    min_matches : int
        Fewer matched stars: status "no match" (the verification below asks for more where stars are dense:
        7 of 60 image stars against 60 predicted on a 1024² image).
    hypothesis_stars : int
        Brightest image stars whose candidate pairings make the attitude hypotheses.
    false_probability : float
        The solution is **verified** as in :func:`solve_lost_in_space`: accepted when the chance of its matches
        by accident (beyond the two stars of its hypothesis) is below this, and when it lies within the prior's
        3σ (each axis, √3 · 3σ in all); else "no match" (a wrong prior finds coincidences, not the sky).
    """
    t0 = time.perf_counter()
    if not (isinstance(prior_sigma_deg, numbers.Real) and math.isfinite(prior_sigma_deg) and 0 < prior_sigma_deg
            <= 180):
        raise ValueError(f"prior_sigma_deg must be a number in (0, 180], got {prior_sigma_deg!r}")
    if not 0 < false_probability < 1:
        raise ValueError(f"false_probability must lie in (0, 1), got {false_probability!r}")
    xy, K, width, height, sig_px = _image_inputs(xy_px, K, width, height, centroid_sigma_px, max_stars)
    R0 = as_rotation("R_prior", R_prior, atol=1e-6)
    sv = as_float_array("star_vectors", star_vectors, (None, 3))
    empty = np.zeros(0, np.int64)
    if len(xy) < min_matches:
        return StarSolution(None, None, empty, empty, 1.0, math.nan, time.perf_counter() - t0, 0, "too few stars")
    f_px = math.sqrt(K[0, 0] * K[1, 1])
    b = bearings_from_pixels(K, xy)
    # candidate pairs: every prediction within the prior's 3σ box of an image star
    r3 = math.radians(3 * prior_sigma_deg)
    radius = r3 * f_px * (1 + math.hypot(width, height) / (2 * f_px))
    idx, pred = _project(sv, _camera(K, width, height, R0), margin_px=radius)
    d2 = np.sum((pred[:, None, :] - xy[None, :, :]) ** 2, axis=2)
    pi, ii = np.nonzero(d2 < radius**2)
    if len(pi) < 2:
        return StarSolution(None, None, empty, empty, 1.0, math.nan, time.perf_counter() - t0, 0, "no match")
    sigma_rad = sig_px / f_px
    R_best = _vote_attitude(b, xy, pi, ii, sv[idx], 3 * match_radius_px / f_px, hypothesis_stars)
    if R_best is None:
        return StarSolution(None, None, empty, empty, 1.0, math.nan, time.perf_counter() - t0, 0, "no match")
    sol, rows, cols = _refine(sv, K, width, height, R_best, xy, b, sigma_rad, match_radius_px)
    if sol is None or len(rows) < min_matches:
        return StarSolution(None, None, empty, empty, 1.0, math.nan, time.perf_counter() - t0, 0, "no match")
    _, pred = _project(sv, _camera(K, width, height, sol.R), margin_px=0.0)
    logp = _log_false_match(len(pred), len(xy), len(rows), 2, match_radius_px, width, height)
    if logp > math.log(false_probability) or not within_prior(sol.R, R0, prior_sigma_deg):
        return StarSolution(None, None, empty, empty, math.exp(logp), math.nan, time.perf_counter() - t0, 0,
                            "no match")
    return StarSolution(sol.R, sol.covariance_rad2, cols, rows, math.exp(logp),
                        float(np.sqrt(np.mean(sol.residuals_rad**2))), time.perf_counter() - t0, 0, "solved")


__all__ = ["AttitudeSolution", "PatternDatabase", "StarSolution", "build_pattern_database", "solve_lost_in_space",
           "track"]

"""The camera's depth-noise model as computed (`control/camera.py`) against the model written out plainly.

The reference below is the model as first written (the normal as the cross product of the back-projected
points' differences, numpy's float64 normal deviates, a 2-D gather). The computed model differs from it in
arithmetic (incidence angles: to 1e-9 rad) and in how its deviates are drawn (16-bit uniform integers looked up
in a table of normal quantiles), so on seeded images the two agree in distribution, not pixel for pixel: the
tests compare the dropout fractions, the distribution of the depth error and the lateral jitter at a depth step
with tolerances stated from the sample sizes.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
import pytest

from kejia_arm.control.camera import (
    QUANTILE_BITS,
    axial_sigma,
    incidence_angles,
    lateral_sigma_px,
    noisy_depth,
    normal_quantiles,
    standard_normals,
)
from kejia_arm.planning.perception.point_cloud import Intrinsics

K = Intrinsics.centred(320, 240, 290.0)


def _reference_incidence(depth: np.ndarray, K: Intrinsics) -> np.ndarray:
    h, w = depth.shape
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
    x = ((np.arange(w) + 0.5 - K.cx) / K.fx)[None, :] * z
    y = ((np.arange(h) + 0.5 - K.cy) / K.fy)[:, None] * z
    P = np.stack([x, y, z], axis=-1)
    A = np.full_like(P, np.nan)
    B = np.full_like(P, np.nan)
    A[:, 1:-1] = P[:, 2:] - P[:, :-2]
    B[1:-1] = P[2:] - P[:-2]
    n = np.cross(A, B)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.abs(np.sum(n * P, axis=-1)) / (np.linalg.norm(n, axis=-1) * np.linalg.norm(P, axis=-1))
    theta = np.arccos(np.clip(c, 0.0, 1.0))
    return np.where(np.isfinite(theta), theta, math.pi / 2)


def _reference_noisy(depth: np.ndarray, K: Intrinsics, rng: np.random.Generator, dropout: float) -> np.ndarray:
    h, w = depth.shape
    theta = _reference_incidence(depth, K)
    valid = np.isfinite(depth) & (depth >= 0.5) & (depth <= 4.5) & (theta <= dropout)
    s_l = lateral_sigma_px(theta)
    du = np.rint(rng.standard_normal((h, w)) * s_l).astype(int)
    dv = np.rint(rng.standard_normal((h, w)) * s_l).astype(int)
    vs, us = np.clip(np.arange(h)[:, None] + dv, 0, h - 1), np.clip(np.arange(w)[None, :] + du, 0, w - 1)
    valid = valid & valid[vs, us]
    zv = np.where(valid, depth[vs, us], 1.0)
    sigma = 0.0012 + 0.0019 * (zv - 0.4) ** 2
    th = np.minimum(theta[vs, us], math.radians(89.0))
    extra = 0.0001 / np.sqrt(zv) * th**2 / (math.pi / 2 - th) ** 2
    z = zv + np.where(theta[vs, us] > math.radians(60), sigma + extra, sigma) * rng.standard_normal((h, w))
    return np.where(valid, z, 0.0)


def _scene_depth() -> np.ndarray:
    """A depth image of a plane turned 70 deg about the camera's y axis through (0, 0, 1.6) m (incidence from
    past the dropout angle at the left to about 44 deg at the right), a box face at 0.55 m in front of it (a
    step of about 0.2 m at column 240), and a hole without readings."""
    u = (np.arange(K.width) + 0.5 - K.cx) / K.fx
    plane = 1.6 / (1 + math.tan(math.radians(70.0)) * u)
    d = np.tile(np.where(plane > 0, plane, np.inf), (K.height, 1))
    d[40:200, 240:] = 0.55
    d[10:30, 150:200] = np.nan
    return d


def test_incidence_angles_are_the_cross_product_of_the_points_differences() -> None:
    """On the seeded scene image and on random smooth surfaces: the angle of every pixel to 1e-9 rad, and
    exactly the same pixels without an angle (pi/2: the border, holes and their neighbours)."""
    rng = np.random.default_rng(11)
    images = [_scene_depth()]
    v, u = np.mgrid[0 : K.height, 0 : K.width] / 50.0
    for _ in range(3):
        a, b, c = rng.uniform(-1, 1, 3)
        d = 1.5 + 0.3 * np.sin(a * u + b) * np.cos(c * v) + rng.uniform(-0.2, 0.2) * u
        d[rng.random(d.shape) < 0.01] = 0.0
        images.append(d)
    for d in images:
        ref, got = _reference_incidence(d, K), incidence_angles(d, K)
        assert np.array_equal(ref == math.pi / 2, got == math.pi / 2)
        np.testing.assert_allclose(got, ref, atol=1e-9, rtol=0)


def test_the_table_normals_have_the_normal_distribution_function() -> None:
    """The table is Phi^-1 at the bins' centres (Phi of each entry within 1e-6 of (k + 1/2) / 2^16, increasing,
    symmetric); 2^20 seeded draws have mean 0 and standard deviation 1 within 5 standard errors and a
    Kolmogorov distance from Phi under 2^-16 + 1.95 / sqrt(n) (1.95/sqrt(n): the 0.1 % critical value)."""
    t = normal_quantiles().astype(float)
    n_bins = 1 << QUANTILE_BITS
    assert len(t) == n_bins and np.all(np.diff(t) > 0) and np.array_equal(t, -t[::-1])
    phi = np.array([NormalDist().cdf(x) for x in t[::257]])
    np.testing.assert_allclose(phi, (np.arange(0, n_bins, 257) + 0.5) / n_bins, atol=1e-6)
    n = 1 << 20
    g = standard_normals(np.random.default_rng(5), (n,)).astype(float)
    assert abs(g.mean()) < 5 / math.sqrt(n) and abs(g.std() - 1) < 5 / math.sqrt(2 * n)
    s = np.sort(g)
    cdf = np.array([NormalDist().cdf(x) for x in s[:: n // 4096]])
    emp = np.arange(0, n, n // 4096) / n
    assert np.abs(cdf - emp).max() < 2.0**-16 + 1.95 / math.sqrt(n) + 1.0 / n


def test_the_noise_model_has_the_reference_models_distribution() -> None:
    """Sixteen seeded images of each: the fraction of pixels without a reading within 0.3 % of the image (its
    binomial standard error is 0.1 %); the depth error (noisy - clean where both read) two-sample Kolmogorov
    distance under 0.005 (the 0.1 % critical value for independent samples of these sizes is 0.003) and its
    spread within 2 % (the 68 % interval; the standard deviation within 5 %); next to the depth step, the
    fraction of pixels without a reading in each column within 0.04 (3 standard errors of the difference over
    160 rows x 16 images)."""
    d = _scene_depth()
    dropout = math.radians(78.0)
    ref = [_reference_noisy(d, K, np.random.default_rng([3, k]), dropout) for k in range(16)]
    got = [noisy_depth(d, K, np.random.default_rng([3, k]), dropout_angle=dropout).astype(float) for k in range(16)]
    zero_ref = np.array([np.mean(r == 0) for r in ref])
    zero_got = np.array([np.mean(g == 0) for g in got])
    assert 0.05 < zero_ref.mean() < 0.95
    assert abs(zero_ref.mean() - zero_got.mean()) < 0.003

    def errors(images: list[np.ndarray]) -> np.ndarray:
        return np.concatenate([(im - d)[(im > 0) & np.isfinite(d)] for im in images])

    e_ref, e_got = np.sort(errors(ref)), np.sort(errors(got))
    both = np.sort(np.concatenate([e_ref, e_got]))
    ks = np.abs(np.searchsorted(e_ref, both, side="right") / len(e_ref)
                - np.searchsorted(e_got, both, side="right") / len(e_got)).max()
    assert ks < 0.005, ks
    # the robust spread (the step's crossings make the plain std heavy-tailed)
    spread = [np.subtract(*np.percentile(e, [84.13, 15.87])) for e in (e_ref, e_got)]
    assert spread[1] == pytest.approx(spread[0], rel=0.02)
    assert np.std(e_got) == pytest.approx(np.std(e_ref), rel=0.05)

    def edge_dropouts(images: list[np.ndarray]) -> np.ndarray:
        """Per column 234..245 (the step's two columns, 239 and 240, read nothing: their normals are not
        defined): the fraction of rows 40..199 without a reading - the pixels the jitter moves onto them."""
        return np.array([np.mean(np.concatenate([im[40:200, c] for im in images]) == 0) for c in range(234, 246)])

    c_ref, c_got = edge_dropouts(ref), edge_dropouts(got)
    assert c_ref[4] > 0.1 and c_ref[0] < 0.05  # the jitter reaches one or two columns from the step
    np.testing.assert_allclose(c_got, c_ref, atol=0.04)


def test_axial_sigma_takes_the_incidence_term_above_60_deg_only() -> None:
    """Seeded (z, theta): Nguyen et al.'s formula written out, elementwise, to 1e-15 m, for arrays and
    scalars."""
    rng = np.random.default_rng(4)
    z, th = rng.uniform(0.3, 5.0, 5000), rng.uniform(0.0, 1.6, 5000)
    base = 0.0012 + 0.0019 * (z - 0.4) ** 2
    t = np.minimum(th, math.radians(89.0))
    want = np.where(th > math.radians(60), base + 0.0001 / np.sqrt(z) * t**2 / (math.pi / 2 - t) ** 2, base)
    np.testing.assert_allclose(axial_sigma(z, th), want, rtol=0, atol=1e-15)
    for zz, tt in ((1.2, 1.3), (2.0, 1.5)):
        assert float(axial_sigma(zz, tt)) == float(axial_sigma(np.array([zz]), np.array([tt]))[0])
    assert float(axial_sigma(1.2, 0.3)) == pytest.approx(0.0012 + 0.0019 * 0.8**2, abs=1e-15)

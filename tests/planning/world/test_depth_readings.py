"""The 3 x 3 neighbour windows of a depth image (:func:`~kejia_arm.planning.world.depth_readings.neighbour_readings`),
which the smoothing and the lone-reading test read: each pair of neighbours compared once (the gate's test is the
same seen from either pixel). The reference is the window-by-window version it replaced, kept here."""

from __future__ import annotations

import numpy as np

from kejia_arm.planning.world.depth_readings import neighbour_readings


def _reference(depth: np.ndarray, gate: float):
    """Every offset's neighbour and gate test made on its own (the version before the pairs were shared)."""
    z = np.asarray(depth, dtype=float)
    ok = np.isfinite(z) & (z > 0)
    zz = np.where(ok, z, 0.0)
    h, w = z.shape
    pad = np.zeros((h + 2, w + 2))
    pad[1:-1, 1:-1] = zz
    okp = np.zeros((h + 2, w + 2), dtype=bool)
    okp[1:-1, 1:-1] = ok
    out = []
    for dr in range(3):
        for dc in range(3):
            n = pad[dr : dr + h, dc : dc + w]
            out.append((dr, dc, n, okp[dr : dr + h, dc : dc + w] & (np.abs(n - zz) <= gate)))
    return z, ok, out


def test_neighbour_readings_are_the_window_by_window_ones_bit_for_bit() -> None:
    """Seeded images of every shape from one pixel (readings rounded so that many pairs lie exactly at the gate;
    NaN, inf, 0 and negative pixels), gates 0, small, large, negative and NaN: the image, its valid pixels and every
    offset's neighbour readings and gate test exactly the reference's, in its order."""
    rng = np.random.default_rng(77)
    exact = 0
    for _ in range(600):
        h, w = (int(x) for x in rng.integers(1, 40, 2))
        z = np.round(rng.uniform(-0.1, 1.0, (h, w)), int(rng.integers(1, 4)))
        m = rng.random((h, w))
        z[m < 0.1] = np.nan
        z[(m >= 0.1) & (m < 0.15)] = np.inf
        z[(m >= 0.15) & (m < 0.25)] = 0.0
        gate = float(rng.choice([0.0, 0.005, 0.01, 0.1, -0.01, np.nan]))
        got, want = neighbour_readings(z, gate), _reference(z, gate)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        assert [x[:2] for x in got[2]] == [x[:2] for x in want[2]]
        for (dr, dc, n, use), (_, _, n_ref, use_ref) in zip(got[2], want[2], strict=True):
            np.testing.assert_array_equal(n, n_ref, err_msg=f"{h} x {w}, offset {dr, dc}")
            np.testing.assert_array_equal(use, use_ref, err_msg=f"{h} x {w}, gate {gate}, offset {dr, dc}")
        # pairs exactly at the gate (rounded readings), where a difference taken the other way round would show
        zz = np.where(got[1], z, 0.0)
        exact += int(np.sum(np.abs(np.diff(zz, axis=1)) == gate))
    assert exact > 100


def test_readings_at_any_pixels_are_the_whole_images_smoothing() -> None:
    """The build's readings made only where asked (_Readings.depth_at: pixels gathered one by one, the border's among
    them, and smooth_lattice: every stride-th one by slices) are smooth_depth's of the whole image, bit for bit."""
    from types import SimpleNamespace

    from kejia_arm.planning.world.depth_readings import _Readings, smooth_depth

    rng = np.random.default_rng(78)
    for _ in range(150):
        h, w = (int(x) for x in rng.integers(1, 30, 2))
        z = np.round(rng.uniform(0.3, 0.32, (h, w)), 3)
        m = rng.random((h, w))
        z[m < 0.1] = np.nan
        z[(m >= 0.1) & (m < 0.2)] = 0.0
        gate = float(rng.choice([0.002, 0.005, 0.01]))
        want = smooth_depth(z, gate)
        view = SimpleNamespace(depth=z)
        rd = _Readings(view, gate)  # type: ignore[arg-type]
        rows, cols = np.nonzero(np.ones((h, w), dtype=bool))
        border = (rows == 0) | (rows == h - 1) | (cols == 0) | (cols == w - 1)
        some = rng.random(rows.size) < 0.5
        pick = np.flatnonzero(border | some)
        np.testing.assert_array_equal(rd.depth_at(rows[pick], cols[pick]), want[rows[pick], cols[pick]])
        rd2 = _Readings(view, gate)  # type: ignore[arg-type]
        stride = int(rng.integers(1, 4))
        lr, lc, lz = rd2.lattice(stride)
        np.testing.assert_array_equal(lz, want[lr, lc])
        np.testing.assert_array_equal(rd2.depth_at(rows, cols), want.ravel())


def test_the_farthest_smoothed_reading_is_the_whole_images() -> None:
    """_Readings.farthest smooths only the pixels read within two gates of the raw farthest: over seeded images
    (steps, noise, holes; the cap below, at and above the readings) it must give the whole image's smoothed farthest
    (capped) exactly."""
    from types import SimpleNamespace

    from kejia_arm.planning.world.depth_readings import _Readings, smooth_depth

    rng = np.random.default_rng(2512)
    below = 0
    for _ in range(2000):
        h, w = (int(x) for x in rng.integers(1, 25, 2))
        gate = float(rng.choice([0.002, 0.005, 0.01]))
        z = rng.uniform(0.5, 0.5 + float(rng.choice([0.002, 0.01, 0.05])), (h, w))
        z[rng.random((h, w)) < 0.3] += float(rng.uniform(-0.02, 0.02))  # steps near the gate
        z = np.round(z, int(rng.integers(3, 6)))  # ties and differences at the gate
        z[rng.random((h, w)) < 0.15] = 0.0
        ok = z > 0
        if not ok.any():
            continue
        want_max = float(smooth_depth(z, gate)[ok].max())
        cap = float(rng.uniform(z[ok].max() - 0.03, z[ok].max() + 0.01))
        rd = _Readings(SimpleNamespace(depth=z), gate)  # type: ignore[arg-type]
        assert rd.farthest(cap) == min(want_max, cap)
        below += want_max < cap
    assert below > 200


def test_the_compiled_smoothing_refuses_what_it_cannot_read() -> None:
    """_perceived.smooth_at takes its arrays as they are: a pixel outside the image, or arrays of the wrong sizes, are
    an error (nothing written past an array), not a crash."""
    import pytest

    from kejia_arm.planning.world import _perceived

    z, ok = np.full((4, 5), 0.5), np.ones((4, 5), dtype=bool)
    out = np.zeros(2)
    r, c = np.array([0, 3], dtype=np.int64), np.array([0, 4], dtype=np.int64)
    _perceived.smooth_at(z, ok, 4, 5, r, c, 0.005, out)
    assert out.tolist() == [0.5, 0.5]
    with pytest.raises(IndexError):
        _perceived.smooth_at(z, ok, 4, 5, np.array([0, 4], dtype=np.int64), c, 0.005, out)
    with pytest.raises(IndexError):
        _perceived.smooth_at(z, ok, 4, 5, r, np.array([-1, 0], dtype=np.int64), 0.005, out)
    with pytest.raises(ValueError):
        _perceived.smooth_at(z, ok, 5, 5, r, c, 0.005, out)  # the image is not 5 x 5
    with pytest.raises(ValueError):
        _perceived.smooth_at(z, ok, 4, 5, r, c, 0.005, np.zeros(3))
    with pytest.raises(ValueError):
        _perceived.smooth_at(z, ok, 4, 5, r.astype(np.int32), c, 0.005, out)
    with pytest.raises(ValueError):  # int32 pixels of one int64's size: refused by their item size
        _perceived.smooth_at(z, ok, 4, 5, np.zeros(4, dtype=np.int32), np.zeros(4, dtype=np.int32), 0.005, out)
    with pytest.raises(ValueError):
        _perceived.smooth_at(z.astype(np.float32), ok, 4, 5, r, c, 0.005, out)

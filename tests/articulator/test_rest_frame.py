"""The rest posture's search (calibrate.rest_frame_cm) in bounded memory: the same frames and
posture as the whole (T, T) distance matrix gave (the previous implementation, kept here as
the reference), and a peak that is no longer O(T^2)."""

import tracemalloc

import numpy as np
import pytest

from artic_sim.articulator.calibrate import REST_ROWS, rest_frame_cm
from artic_sim.resources import examples_dir


def _reference_rest(e, rest_fraction=0.5, max_frames=4000):
    """The previous rest_frame_cm: the whole (T, T) matrix of squared distances at once."""
    e = np.asarray(e, dtype=np.float64)
    if e.shape[0] > max_frames:
        e = e[np.linspace(0, e.shape[0] - 1, max_frames).astype(int)]
    n = max(1, int(round(rest_fraction * e.shape[0])))
    sq = np.sum(e * e, axis=1)
    dist2 = np.maximum(sq[:, None] + sq[None, :] - 2.0 * e @ e.T, 0.0)
    nth = np.partition(dist2, n - 1, axis=1)[:, n - 1]
    centre = int(np.argmin(nth))
    idx = np.argsort(dist2[centre], kind="stable")[:n]
    return e[idx].mean(axis=0)


def _ema(frames, seed):
    """The example utterance's EMA, tiled with small noise to ``frames`` frames."""
    base = np.load(examples_dir() / "example_ema.npy").astype(np.float64)
    rng = np.random.default_rng(seed)
    e = np.tile(base, (-(-frames // len(base)), 1))[:frames]
    return e + 0.01 * rng.standard_normal(e.shape)


@pytest.mark.parametrize("frames, fraction", [(7, 0.5), (REST_ROWS + 1, 0.1),
                                              (1500, 0.5), (4000, 0.3), (9001, 0.5)])
def test_rest_frame_equals_the_whole_matrix_search(frames, fraction):
    e = _ema(frames, seed=frames)
    np.testing.assert_allclose(rest_frame_cm(e, fraction), _reference_rest(e, fraction),
                               rtol=0, atol=1e-12)


def test_rest_frame_of_a_random_cloud_and_the_example():
    rng = np.random.default_rng(5)
    cloud = rng.standard_normal((2000, 12))
    np.testing.assert_allclose(rest_frame_cm(cloud, 0.2), _reference_rest(cloud, 0.2),
                               rtol=0, atol=1e-12)
    ex = np.load(examples_dir() / "example_ema.npy")
    np.testing.assert_allclose(rest_frame_cm(ex), _reference_rest(ex), rtol=0, atol=1e-12)


def test_rest_frame_memory_is_bounded():
    """4000 frames: the whole matrix took 3 x 128 MB; a block of rows takes a few MB."""
    e = _ema(4000, seed=1)
    tracemalloc.start()
    try:
        rest_frame_cm(e)
        peak_mb = tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
    assert peak_mb < 40.0, peak_mb

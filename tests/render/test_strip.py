"""The speech strip drawn a tile at a time (artic_sim.render.strip) against the image of the
whole strip drawn at once (the previous implementation, kept here as the reference), and
its memory against the utterance's length."""

import tracemalloc

import numpy as np
import pytest
import soundfile as sf

from artic_sim.render import strip as S


def _reference_full(audio, rate, duration_s, width, height, window_s=S.WINDOW_S):
    """The whole strip image as the previous ``SpeechStrip`` built it (and its px_per_s)."""
    from artic_sim.speech.chunked import power_blocks
    from artic_sim.speech.features import N_FFT, n_frames

    duration_s = max(float(duration_s), 1.0 / 200)
    scrolls = duration_s > window_s
    px = width / (window_s if scrolls else duration_s)
    n_cols = max(1, int(round(duration_s * px)))
    n = int(round(duration_s * rate))
    x = np.zeros(n, np.float32)
    x[:min(n, len(audio))] = np.asarray(audio, np.float32)[:n]
    h_wave = max(4, int(round(S.WAVE_FRACTION * height)))
    # waveform: a loop over columns
    wav = np.empty((h_wave, n_cols, 3), np.uint8)
    wav[:] = S.STRIP_BG_RGB
    xd = x.astype(np.float64)
    edges = np.linspace(0, len(xd), n_cols + 1).astype(int)
    peak = max(float(np.abs(xd).max()), 1e-9)
    mid = (h_wave - 1) / 2.0
    lo = np.array([xd[a:max(b, a + 1)].min() if a < len(xd) else 0.0
                   for a, b in zip(edges[:-1], edges[1:])])
    hi = np.array([xd[a:max(b, a + 1)].max() if a < len(xd) else 0.0
                   for a, b in zip(edges[:-1], edges[1:])])
    rows = np.arange(h_wave)[:, None]
    wav[(rows >= np.floor(mid - hi / peak * mid)[None])
        & (rows <= np.ceil(mid - lo / peak * mid)[None])] = S.WAVE_RGB
    # spectrogram: the whole (height, n_cols) dB image
    h = height - h_wave
    nf = n_frames(len(x), rate)
    n_bins = N_FFT // 2 + 1
    frame = np.minimum((np.arange(n_cols) + 0.5) * nf / n_cols, nf - 1).astype(int)
    bins = np.minimum(((np.arange(h)[::-1] + 0.5) * n_bins / h).astype(int), n_bins - 1)
    db = np.empty((h, n_cols))
    db_max = -np.inf
    for a, power in power_blocks(x, rate):
        block_db = 10.0 * np.log10(np.maximum(power, 1e-12))
        db_max = max(db_max, float(block_db.max()))
        sel = (frame >= a) & (frame < a + len(power))
        db[:, sel] = block_db[frame[sel] - a][:, bins].T
    full = np.concatenate([wav, S._colormap((db - (db_max - 60.0)) / 60.0)])
    full[-max(2, height // 12):, np.round(np.arange(0, duration_s, 1.0) * px).astype(int)] = \
        S.TICK_RGB
    if scrolls:
        pad = np.empty((height, width // 2, 3), np.uint8)
        pad[:] = S.STRIP_BG_RGB
        full = np.concatenate([pad, full, pad], axis=1)
    return full, px, scrolls


def _reference_at(ref, strip, t):
    full, px, scrolls = ref
    start = int(round(t * px)) if scrolls else 0
    img = full[:, start:start + strip.width].copy()
    if img.shape[1] < strip.width:
        img = np.pad(img, ((0, 0), (0, strip.width - img.shape[1]), (0, 0)))
    c = strip.cursor_col(t)
    img[:, max(0, c - 1):c + 1] = S.CURSOR_RGB
    return strip._label.paste(img)


def _speechlike(rate, seconds, seed=0):
    """Noise bursts and tones with silences: every row and level of the strip used."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * rate)) / rate
    x = 0.3 * np.sin(2 * np.pi * (300 + 200 * np.sin(t)) * t) * (np.sin(3 * t) > 0)
    x += 0.1 * rng.standard_normal(len(t)) * (np.sin(1.3 * t + 1) > 0.5)
    return x.astype(np.float32)


def _times(duration_s, fps=30.0):
    return [j / fps for j in range(int(duration_s * fps) + 1)]


@pytest.mark.parametrize("rate, seconds, duration_s, size", [
    (16000, 2.5, 2.5, (400, 100)),      # shown whole
    (16000, 11.0, 11.3, (320, 96)),     # scrolling, padded past the audio's end
    (44100, 9.0, 8.7, (256, 64)),       # another rate, cut to the video's duration
])
def test_tiles_equal_the_whole_strip_image_at_every_frame(rate, seconds, duration_s, size):
    audio = _speechlike(rate, seconds)
    s = S.SpeechStrip(audio, rate, duration_s, *size)
    ref = _reference_full(audio, rate, duration_s, *size)
    assert s.scrolls == ref[2]
    for t in _times(duration_s):
        np.testing.assert_array_equal(s.at(t), _reference_at(ref, s, t), err_msg=f"t={t}")
    assert len(s._tiles) <= 2


def test_strip_of_a_file_equals_the_in_memory_strip(tmp_path):
    """16 kHz: identical. 44.1 kHz cut or padded to the video: the file's 16 kHz copy is
    resampled before the cut (or the padding), the in-memory one after: only the columns
    within the resampling filter's reach of that point may differ (stated tolerance: 3
    columns either side), the rest identical."""
    a16 = _speechlike(16000, 9.0, seed=1)
    sf.write(tmp_path / "a16.wav", a16, 16000, subtype="FLOAT")
    f, m = S.speech_strip(tmp_path / "a16.wav", 9.2, 320, 96), S.SpeechStrip(a16, 16000, 9.2, 320, 96)
    for t in _times(9.2, fps=7.0):
        np.testing.assert_array_equal(f.at(t), m.at(t))
    a44 = _speechlike(44100, 9.0, seed=2)
    sf.write(tmp_path / "a44.wav", a44, 44100, subtype="FLOAT")
    for duration_s in (8.7, 9.2):
        f = S.speech_strip(tmp_path / "a44.wav", duration_s, 320, 96)
        m = S.SpeechStrip(a44, 44100, duration_s, 320, 96)
        assert f._peak == m._peak and f._speech.n_samples == m._speech.n_samples
        differ = np.flatnonzero(np.any(f.columns(0, f.n_cols) != m.columns(0, m.n_cols),
                                       axis=(0, 2)))
        edge = min(9.0, duration_s) * f.px_per_s
        assert np.all(np.abs(differ - edge) <= 3), (duration_s, differ, edge)


def _strip_peak_mb(path, duration_s):
    tracemalloc.start()
    try:
        s = S.speech_strip(path, duration_s, 640, 96)
        for t in np.linspace(0, duration_s, 25):
            s.at(float(t))
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def test_strip_memory_does_not_grow_with_the_utterance(tmp_path):
    """The previous strip held its whole image and a float image of its spectrogram
    (about 1.4 MB per second at this size: 60 s -> 80 MB, 240 s -> 330 MB)."""
    x = _speechlike(16000, 60.0, seed=3)
    sf.write(tmp_path / "short.wav", x, 16000)
    sf.write(tmp_path / "long.wav", np.tile(x, 4), 16000)
    short, long = _strip_peak_mb(tmp_path / "short.wav", 60.0), _strip_peak_mb(tmp_path / "long.wav", 240.0)
    assert long < 1.15 * short + 2.0, (short, long)
    assert long < 60.0, long

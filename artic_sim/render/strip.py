"""The speech strip under the video's panels: the waveform, a spectrogram and a time cursor.

The strip of the whole utterance is drawn once (:class:`SpeechStrip`), at a fixed number
of pixels per second, with a tick every second; each video frame then copies the part of it that is shown and draws
the cursor at the frame's time. An utterance that fits the strip's width is shown whole
and the cursor moves across it; a longer one scrolls under a cursor fixed at the centre.

The spectrogram is the 200 Hz frame power spectra of the feature analysis
(``artic_sim.speech.features.audio_power_spectra``: 16 kHz, 0-8 kHz), in dB over a
60 dB range, low frequencies at the bottom.
"""

from __future__ import annotations

import numpy as np

from artic_sim.conventions import FRAME_RATE_HZ

WINDOW_S = 4.0  # seconds of speech across the strip's width (a longer utterance scrolls)
DYNAMIC_RANGE_DB = 60.0
WAVE_FRACTION = 0.3  # the waveform's share of the strip's height (the spectrogram: the rest)
WAVE_RGB = (150, 200, 235)
CURSOR_RGB = (255, 215, 40)
STRIP_BG_RGB = (18, 19, 24)
TICK_RGB = (200, 200, 200)  # a tick every second along the bottom edge


def _colormap(level: np.ndarray) -> np.ndarray:
    """Levels in [0, 1] -> RGB uint8: black, deep blue, magenta, orange, pale yellow."""
    stops = np.array([[0, 0, 0], [30, 20, 90], [160, 40, 120], [240, 120, 40],
                      [255, 245, 180]], dtype=np.float64)
    x = np.clip(level, 0.0, 1.0) * (len(stops) - 1)
    lo = np.minimum(np.floor(x).astype(int), len(stops) - 2)
    f = (x - lo)[..., None]
    return ((1 - f) * stops[lo] + f * stops[lo + 1]).astype(np.uint8)


def _resize_columns(values: np.ndarray, n_cols: int) -> np.ndarray:
    """(T, ...) -> (n_cols, ...) by nearest frame (T frames spread over n_cols columns)."""
    idx = np.minimum((np.arange(n_cols) + 0.5) * len(values) / n_cols, len(values) - 1)
    return values[idx.astype(int)]


def waveform_image(audio: np.ndarray, n_cols: int, height: int) -> np.ndarray:
    """(height, n_cols, 3) uint8: each column the min..max of its samples, scaled to the
    utterance's peak."""
    img = np.empty((height, n_cols, 3), np.uint8)
    img[:] = STRIP_BG_RGB
    x = np.asarray(audio, dtype=np.float64)
    edges = np.linspace(0, len(x), n_cols + 1).astype(int)
    peak = max(float(np.abs(x).max()) if len(x) else 0.0, 1e-9)
    mid = (height - 1) / 2.0
    rows = np.arange(height)[:, None]
    lo = np.array([x[a:max(b, a + 1)].min() if a < len(x) else 0.0
                   for a, b in zip(edges[:-1], edges[1:])])
    hi = np.array([x[a:max(b, a + 1)].max() if a < len(x) else 0.0
                   for a, b in zip(edges[:-1], edges[1:])])
    top = np.floor(mid - hi / peak * mid)
    bottom = np.ceil(mid - lo / peak * mid)
    img[(rows >= top[None]) & (rows <= bottom[None])] = WAVE_RGB
    return img


def spectrogram_image(audio: np.ndarray, rate_hz: float, n_cols: int, height: int
                      ) -> np.ndarray:
    """(height, n_cols, 3) uint8: the log power spectra, 0 Hz at the bottom.

    The 200 Hz frame spectra (``audio_power_spectra``) a block of frames at a time
    (``artic_sim.speech.chunked.power_blocks``), each column's frame and rows kept: the
    memory is the image's, not the whole (T, 513) spectra's (GBs for a long recording)."""
    from artic_sim.speech.chunked import power_blocks
    from artic_sim.speech.features import N_FFT, n_frames

    x = np.asarray(audio)
    n = n_frames(len(x), rate_hz)
    n_bins = N_FFT // 2 + 1
    frame = _resize_columns(np.arange(n), n_cols)  # each column's frame
    bins = np.minimum(((np.arange(height)[::-1] + 0.5) * n_bins / height).astype(int),
                      n_bins - 1)
    db = np.empty((height, n_cols))
    db_max = -np.inf
    for a, power in power_blocks(x, rate_hz):
        block_db = 10.0 * np.log10(np.maximum(power, 1e-12))
        db_max = max(db_max, float(block_db.max()))
        sel = (frame >= a) & (frame < a + len(power))
        db[:, sel] = block_db[frame[sel] - a][:, bins].T
    level = (db - (db_max - DYNAMIC_RANGE_DB)) / DYNAMIC_RANGE_DB
    return _colormap(level)


class SpeechStrip:
    """The strip of one utterance, ``width`` x ``height`` pixels.

    Args:
        audio: samples (N,) mono; rate_hz: their rate.
        duration_s: the video's duration (the strip's time axis runs 0 .. duration_s).
        width, height: the strip's size in pixels.
        window_s: seconds shown across the width (a shorter utterance fills it exactly).
    """

    def __init__(self, audio: np.ndarray, rate_hz: float, duration_s: float, width: int,
                 height: int, window_s: float = WINDOW_S):
        self.width, self.height = int(width), int(height)
        self.duration_s = max(float(duration_s), 1.0 / FRAME_RATE_HZ)
        self.scrolls = self.duration_s > window_s
        shown_s = window_s if self.scrolls else self.duration_s
        self.px_per_s = self.width / shown_s
        n_cols = max(1, int(round(self.duration_s * self.px_per_s)))
        n_samples = int(round(self.duration_s * rate_hz))
        x = np.zeros(n_samples, np.float32)  # the audio cut or padded to the video's length
        x[:min(n_samples, len(audio))] = np.asarray(audio, np.float32)[:n_samples]
        h_wave = max(4, int(round(WAVE_FRACTION * self.height)))
        full = np.concatenate([waveform_image(x, n_cols, h_wave),
                               spectrogram_image(x, rate_hz, n_cols, self.height - h_wave)])
        full[-max(2, self.height // 12):, np.round(np.arange(0, self.duration_s, 1.0)
                                                    * self.px_per_s).astype(int)] = TICK_RGB
        if self.scrolls:  # half a width of background either side: the cursor stays central
            pad = np.empty((self.height, self.width // 2, 3), np.uint8)
            pad[:] = STRIP_BG_RGB
            full = np.concatenate([pad, full, pad], axis=1)
        self._full = full
        self._label = self._frequency_label(h_wave)

    def _frequency_label(self, top: int):
        """The spectrogram's top frequency, written at its top-left corner."""
        from artic_sim.render.layout import Overlay

        ov = Overlay(self.width, self.height, font_px=max(9, self.height // 8))
        ov.text((3, top + 1), "8 kHz", rgb=(200, 200, 200))
        return ov

    def cursor_col(self, t_s: float) -> int:
        """The cursor's column in the strip at time ``t_s``."""
        if self.scrolls:
            return self.width // 2
        return int(min(self.width - 1, max(0, round(t_s * self.px_per_s))))

    def at(self, t_s: float) -> np.ndarray:
        """The strip (height, width, 3) uint8 at time ``t_s``, the cursor drawn."""
        if self.scrolls:
            start = int(round(t_s * self.px_per_s))
            img = self._full[:, start:start + self.width].copy()
            if img.shape[1] < self.width:
                img = np.pad(img, ((0, 0), (0, self.width - img.shape[1]), (0, 0)))
        else:
            img = self._full[:, :self.width].copy()
            if img.shape[1] < self.width:
                img = np.pad(img, ((0, 0), (0, self.width - img.shape[1]), (0, 0)))
        c = self.cursor_col(t_s)
        img[:, max(0, c - 1):c + 1] = CURSOR_RGB
        return self._label.paste(img)


def speech_strip(audio_path, duration_s: float, width: int, height: int) -> SpeechStrip:
    """The strip of the speech in ``audio_path`` (read by ``artic_sim.io.audio``)."""
    from artic_sim.io.audio import read_audio

    audio, rate = read_audio(audio_path)
    return SpeechStrip(audio, rate, duration_s, width, height)

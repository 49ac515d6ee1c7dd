"""Acoustic features of a live signal, frame by frame as its samples arrive.

Offline (``artic_sim.speech.features``) frame k is the 25 ms Hann window (400 samples at
16 kHz) centred on sample 80 k of the signal reflect-padded at both ends. Here frame k is
analysed as soon as its window's last sample, 80 k + 199, has arrived: the analysis looks
**200 samples = 12.5 ms** past the frame's centre (:data:`LOOKAHEAD_S`). The padding at the
start is the offline reflection (it needs samples 1..200, which frame 0's window holds
anyway); the frames whose windows run past the end are analysed by :meth:`finish`, once the
length, and so the reflection at the end and the number of frames, is known. Each frame's
spectrum comes from ``artic_sim.speech.chunked.power_spectra`` (the rows of
``features.frame_power_spectra`` of the whole signal) on the samples held here, then
``spectral.features_from_power``, which is per frame: the features equal the offline ones
to float rounding (tests/stream/test_stream.py). Only the samples that later frames still
need are kept.
"""

from __future__ import annotations

import numpy as np

from artic_sim.conventions import AUDIO_RATE_HZ, FRAME_SHIFT_S
from artic_sim.errors import DataError

HOP = int(round(AUDIO_RATE_HZ * FRAME_SHIFT_S))  # 80 samples
HALF_WINDOW = 200  # samples: half the 25 ms analysis window at 16 kHz
LOOKAHEAD_S = HALF_WINDOW / AUDIO_RATE_HZ
"""How far past a frame's centre its analysis window reads (12.5 ms)."""


class StreamingFeatures:
    """``push(samples)`` 16 kHz mono float samples -> raw features (k, spec.width) of the
    frames completed by them; ``finish()`` -> the last frames. Per-utterance normalisation
    (a whole-utterance statistic) cannot run live and is refused."""

    def __init__(self, spec, source=None):
        if spec.utterance_norm:
            raise DataError("per-utterance normalisation needs the whole utterance: not a streaming model", source)
        self.spec = spec
        self.source = source
        self.n_samples = 0  # received so far
        self.next_frame = 0  # the first frame not analysed yet
        self.n_frames = 0  # as chunked.power_spectra reads it: the frames of the signal so far
        self._buf = np.zeros(0, np.float32)
        self._offset = 0  # signal index of _buf[0]

    def samples(self, start: int, stop: int) -> np.ndarray:
        """Samples start .. stop - 1 (of those still held), float32."""
        start, stop = max(start, self._offset), min(stop, self.n_samples)
        return self._buf[start - self._offset : max(start, stop) - self._offset]

    def _analyse(self, stop: int) -> np.ndarray:
        from artic_sim.speech.chunked import power_spectra
        from artic_sim.speech.spectral import features_from_power

        a = self.next_frame
        if stop <= a:
            return np.zeros((0, self.spec.width), np.float32)
        out = features_from_power(power_spectra(self, a, stop), self.spec)
        self.next_frame = stop
        keep = max(0, stop * HOP - HALF_WINDOW)  # the next frame's first sample
        if keep > self._offset:
            self._buf = self._buf[keep - self._offset :].copy()
            self._offset = keep
        return out

    def push(self, samples) -> np.ndarray:
        x = np.asarray(samples, dtype=np.float32).reshape(-1)
        if not np.all(np.isfinite(x)):
            raise DataError("audio contains NaN or infinite samples", self.source)
        self._buf = np.concatenate([self._buf, x])
        self.n_samples += len(x)
        from artic_sim.speech.features import n_frames

        self.n_frames = n_frames(self.n_samples, AUDIO_RATE_HZ)
        if self.n_samples <= HALF_WINDOW:  # the start's reflection needs sample 200
            return np.zeros((0, self.spec.width), np.float32)
        return self._analyse((self.n_samples - HALF_WINDOW) // HOP + 1)

    def finish(self, n_frames: int | None = None) -> np.ndarray:
        """The remaining frames, up to ``n_frames`` (default: round(duration / 5 ms), as
        offline; a file resampled to 16 kHz passes the frames of its own rate)."""
        from artic_sim.speech.features import n_frames as frames_of

        self.n_frames = frames_of(self.n_samples, AUDIO_RATE_HZ) if n_frames is None else int(n_frames)
        if self.n_frames < 1:
            raise DataError(f"audio is too short ({self.n_samples} samples, under one 5 ms frame)", self.source)
        return self._analyse(self.n_frames)

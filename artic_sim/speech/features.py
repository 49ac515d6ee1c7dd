"""Acoustic features: speech -> (T, 41) = 40 frequency-warped LSFs (rad) + log gain at 200 Hz.

Method (the project's own warped LPC, numpy/scipy only)
-------------------------------------------------------
The paper analysed MNGU0 with STRAIGHT; STRAIGHT is not available as a maintained library,
and pyworld/pysptk need ``pkg_resources`` (setuptools < 81), so the envelope here is the
project's own all-pole analysis on a mel-warped frequency axis. (diffsptk's mel-cepstral
analysis with gamma = -1 would also give a warped all-pole model, but iteratively and in
torch; the closed form below is exact, faster on a CPU and has simple references.) It is
short, fully vectorised over frames, deterministic and checked against exact references in
the tests; benchmarks/bench_features.py measures its speed (docs/performance.md):

1. Audio is mixed to mono and resampled to 16 kHz (``scipy.signal.resample_poly``).
2. Frame k is centred at t = k * 5 ms (sample 80 k), Hann window of 25 ms (400 samples),
   signal reflect-padded at both ends; T = round(duration / 5 ms), so T matches EMA at
   200 Hz for the same duration (within one frame).
3. Power spectrum |X(w)|^2 / sum(window^2) per frame (rFFT, 1024 points).
4. Warped autocorrelation: the autocorrelation of that spectrum seen on the warped axis
   w~ = beta(w) (the phase of the first-order all-pass (z^-1 - a) / (1 - a z^-1),
   a = 0.42 at 16 kHz, close to the mel scale):
       r[k] = (1/pi) * integral_0^pi P(w) cos(k beta(w)) beta'(w) dw,   k = 0..40,
   one matrix product (T, 513) @ (513, 41) with trapezoid weights (exact for a = 0: then
   r is the ordinary autocorrelation of the windowed frame). The Jacobian beta'(w) makes
   the fit uniform on the warped axis, so the model is exactly
       P(w) ~ g^2 / |A(exp(j beta(w)))|^2,    A(z) = 1 + a_1 z^-1 + ... + a_40 z^-40.
5. Conditioning, so that every frame (digital silence included) gives a minimum-phase A and
   40 distinct LSFs: a Gaussian lag window (bandwidth 0.008 rad on the warped axis), a
   white-noise floor of -60 dB relative to the frame power plus an absolute floor of 1e-8
   (-80 dB re full scale, above 16-bit quantisation noise, so a float signal and its PCM16
   wav give the same features), reflection coefficients clipped to |k| <= 0.9999.
6. Levinson-Durbin (vectorised over frames) -> A and the prediction error power g^2.
7. LSFs: the roots of P(z) = A(z) + z^-41 A(1/z) and Q(z) = A(z) - z^-41 A(1/z), less their
   trivial roots at z = -1 and z = 1. Each is a cosine series of degree 20 in w; its 20
   roots in (0, pi) are bracketed by sign changes on a 1024-interval grid (one matrix
   product for all frames) and polished by two Newton steps kept inside each bracket. A
   frame where the grid does not separate all 20 roots falls back to the eigenvalues of
   the Chebyshev colleague matrix (20 x 20); a frame whose LSFs are still not strictly
   ascending in (0, pi) (never seen) is re-analysed with bandwidth expansion a_k 0.99^k.

Steps 6 and 7 (Levinson and the grid and Newton fast path) run compiled where a C compiler is
(``artic_sim.speech.native``, csrc/lsf.c: the same steps frame by frame, so a live stream's
two frames per call do not pay numpy's fixed cost of 40 array operations per step); the
numpy functions here (``levinson_numpy``, ``lpc_to_lsf_numpy``) are their references, used
without a compiler, and the two agree to summation-order rounding (tests/speech/test_lsf_native.py).
The offline ``extract`` and the stream (``artic_sim.stream.features``) both come through
``analyse_power``, so they share this code.

Output columns: 0..39 LSFs in radians on the warped axis, strictly ascending in (0, pi);
column 40 the natural log of the gain g (g^2 = prediction error power for samples in
[-1, 1]; white noise of standard deviation s gives about ln s). No pre-emphasis, no dither.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from artic_sim.conventions import AUDIO_RATE_HZ, FRAME_SHIFT_S, N_FEATURES, N_LSF, WARP_ALPHA
from artic_sim.errors import DataError, PathLike

WINDOW_S = 0.025
"""Analysis window length, seconds (Hann)."""
N_FFT = 1024
LAG_WINDOW_RAD = 0.008
"""Gaussian lag window bandwidth on the warped frequency axis, radians per sample."""
NOISE_FLOOR_REL = 1e-6
"""White-noise floor added to r[0], relative to the frame power (-60 dB)."""
NOISE_FLOOR_ABS = 1e-8
"""Absolute floor added to r[0] (-80 dB re full scale): digital silence is defined, and it lies
above the quantisation noise of 16-bit PCM (about -101 dB), so the features of a float signal
and of its PCM16 wav agree: LSFs within 0.01 rad on speech, 0.03 rad on near-silence below one
PCM16 step (0.10 rad with a -100 dB floor), tests/test_features.py."""
MAX_REFLECTION = 0.9999
MIN_RATE_HZ = 8000


# ----------------------------------------------------------------------------- warping


def warp_frequency(omega_rad: np.ndarray, alpha: float = WARP_ALPHA) -> np.ndarray:
    """beta(w): the frequency w (rad/sample) seen through the all-pass (z^-1 - a)/(1 - a z^-1).

    beta(w) = w + 2 atan(a sin w / (1 - a cos w)); beta(0) = 0, beta(pi) = pi, and
    warp_frequency(warp_frequency(w, a), -a) == w.
    """
    w = np.asarray(omega_rad, dtype=np.float64)
    return w + 2.0 * np.arctan2(alpha * np.sin(w), 1.0 - alpha * np.cos(w))


def warp_derivative(omega_rad: np.ndarray, alpha: float = WARP_ALPHA) -> np.ndarray:
    """d beta / d w = (1 - a^2) / (1 - 2 a cos w + a^2)."""
    w = np.asarray(omega_rad, dtype=np.float64)
    return (1.0 - alpha * alpha) / (1.0 - 2.0 * alpha * np.cos(w) + alpha * alpha)


_KERNEL_CACHE: dict = {}


def _warped_cosine_kernel(n_fft: int, order: int, alpha: float) -> np.ndarray:
    """(n_fft/2 + 1, order + 1) matrix C with r = P @ C (trapezoid quadrature of step 4)."""
    key = (n_fft, order, float(alpha))
    if key not in _KERNEL_CACHE:
        w = 2.0 * np.pi * np.arange(n_fft // 2 + 1) / n_fft
        weight = np.full(w.shape, 2.0)
        weight[0] = weight[-1] = 1.0
        weight *= warp_derivative(w, alpha) / n_fft
        c = np.cos(np.outer(warp_frequency(w, alpha), np.arange(order + 1))) * weight[:, None]
        _KERNEL_CACHE[key] = c
    return _KERNEL_CACHE[key]


def warped_autocorrelation(power: np.ndarray, alpha: float = WARP_ALPHA, order: int = N_LSF) -> np.ndarray:
    """Power spectra (F, n_fft/2 + 1) (rFFT bins of |X|^2) -> warped autocorrelation (F, order + 1)."""
    p = np.asarray(power, dtype=np.float64)
    n_fft = 2 * (p.shape[-1] - 1)
    return p @ _warped_cosine_kernel(n_fft, order, alpha)


# ----------------------------------------------------------------------------- LPC


def levinson(r: np.ndarray, max_reflection: float = MAX_REFLECTION) -> tuple[np.ndarray, np.ndarray]:
    """Levinson-Durbin over a batch: autocorrelation (F, p + 1) -> (a (F, p + 1), err (F,)).

    a[:, 0] = 1; A(z) = sum_k a_k z^-k is minimum phase (|reflection| <= max_reflection);
    err is the prediction error power g^2. Compiled (``artic_sim.speech.native``, csrc/lsf.c)
    where a C compiler is, else :func:`levinson_numpy`, its reference.
    """
    from artic_sim.speech.native import levinson_c

    got = levinson_c(r, max_reflection)
    return levinson_numpy(r, max_reflection) if got is None else got


def levinson_numpy(r: np.ndarray, max_reflection: float = MAX_REFLECTION) -> tuple[np.ndarray, np.ndarray]:
    """:func:`levinson` in numpy, vectorised over frames (the reference of the compiled one)."""
    r = np.asarray(r, dtype=np.float64)
    n, p1 = r.shape
    a = np.zeros((n, p1))
    a[:, 0] = 1.0
    err = r[:, 0].copy()
    for i in range(1, p1):
        acc = r[:, i] + np.einsum("fj,fj->f", a[:, 1:i], r[:, i - 1 : 0 : -1])
        k = np.clip(-acc / err, -max_reflection, max_reflection)
        a[:, 1:i] = a[:, 1:i] + k[:, None] * a[:, i - 1 : 0 : -1]
        a[:, i] = k
        err = err * (1.0 - k * k)
    return a, err


def condition_autocorrelation(r: np.ndarray) -> np.ndarray:
    """Step 5: lag window and noise floor, so Levinson always sees a well-posed problem."""
    r = np.array(r, dtype=np.float64)
    lags = np.arange(r.shape[1])
    r *= np.exp(-0.5 * (LAG_WINDOW_RAD * lags) ** 2)
    r[:, 0] = r[:, 0] * (1.0 + NOISE_FLOOR_REL) + NOISE_FLOOR_ABS
    return r


# ----------------------------------------------------------------------------- LSF


def _symmetric_halves(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A (F, p + 1), p even -> symmetric P'(z), Q'(z) coefficients (F, p + 1) each,
    P = A + z^-(p+1) A(1/z) divided by (1 + z^-1), Q = A - z^-(p+1) A(1/z) by (1 - z^-1)."""
    f, p1 = a.shape
    ext = np.concatenate([a, np.zeros((f, 1))], axis=1)  # (F, p + 2)
    rev = ext[:, ::-1]
    psum, qdif = ext + rev, ext - rev
    pp = np.empty((f, p1))
    qq = np.empty((f, p1))
    pp[:, 0] = psum[:, 0]
    qq[:, 0] = qdif[:, 0]
    for k in range(1, p1):
        pp[:, k] = psum[:, k] - pp[:, k - 1]
        qq[:, k] = qdif[:, k] + qq[:, k - 1]
    return pp, qq


def _chebyshev_series(sym: np.ndarray) -> np.ndarray:
    """Symmetric c_0..c_2m (F, 2m + 1) -> t (F, m + 1) with
    exp(j m w) C(exp(jw)) = sum_k t_k cos(k w)."""
    m = (sym.shape[1] - 1) // 2
    t = 2.0 * sym[:, m::-1].copy()
    t[:, 0] = sym[:, m]
    return t


def _chebyshev_roots_cos(t: np.ndarray) -> np.ndarray:
    """Real parts of the roots x of sum_k t_k T_k(x), batched colleague matrix: (F, m)."""
    f, m1 = t.shape
    n = m1 - 1
    mat = np.zeros((f, n, n))
    off = np.full(n - 1, 0.5)
    off[0] = np.sqrt(0.5)
    idx = np.arange(n - 1)
    mat[:, idx, idx + 1] = off
    mat[:, idx + 1, idx] = off
    scl = np.ones(n)
    scl[1:] = np.sqrt(0.5)
    mat[:, :, -1] -= (t[:, :-1] / t[:, -1:]) * (scl / scl[-1]) * 0.5
    roots = np.linalg.eigvals(mat)
    return np.clip(roots.real, -1.0, 1.0)


def _cosine_series(t: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """G(w) = sum_k t_k cos(k w) and dG/dw for t (F, m + 1), w (F, r): two (F, r) arrays,
    by the Chebyshev recurrence cos/sin((k+1) w) = 2 cos w cos/sin(k w) - cos/sin((k-1) w)."""
    x2 = 2.0 * np.cos(omega)
    c_prev, c = np.cos(omega), np.ones_like(omega)  # cos(-w), cos(0)
    s_prev, s = -np.sin(omega), np.zeros_like(omega)
    g = t[:, :1] * c
    dg = np.zeros_like(omega)
    for k in range(1, t.shape[1]):
        c, c_prev = x2 * c - c_prev, c
        s, s_prev = x2 * s - s_prev, s
        g += t[:, k : k + 1] * c
        dg -= (k * t[:, k : k + 1]) * s
    return g, dg


def _newton_refine(t: np.ndarray, omega: np.ndarray, lo=None, hi=None, steps: int = 2) -> np.ndarray:
    """Newton steps on G(w) = sum_k t_k cos(k w) for each root estimate w (F, r), kept
    inside the bracket [lo, hi] when one is given (else steps over 1e-3 rad are refused)."""
    for _ in range(steps):
        g, dg = _cosine_series(t, omega)
        with np.errstate(divide="ignore", invalid="ignore"):
            new = omega - g / dg
        if lo is None:
            ok = np.isfinite(new) & (np.abs(new - omega) < 1e-3)
        else:
            ok = np.isfinite(new) & (new >= lo) & (new <= hi)
        omega = np.where(ok, new, omega)
    return omega


_GRID_CACHE: dict = {}


def _grid(m: int, n_grid: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    if (m, n_grid) not in _GRID_CACHE:
        w = np.linspace(0.0, np.pi, n_grid + 1)
        _GRID_CACHE[(m, n_grid)] = (w, np.cos(np.outer(np.arange(m + 1), w)))
    return _GRID_CACHE[(m, n_grid)]


def _cosine_series_roots(t: np.ndarray) -> np.ndarray:
    """All m roots in (0, pi) of sum_k t_k cos(k w), t (F, m + 1) -> (F, m) ascending.

    Fast path: sign changes on a 1024-interval grid of (0, pi), then Newton steps kept in
    each bracket. Rows where the grid does not separate all m roots (two roots within one
    interval) fall back to the eigenvalues of the colleague matrix."""
    f, m1 = t.shape
    m = m1 - 1
    w, basis = _grid(m)
    vals = t @ basis  # (F, G + 1)
    neg = vals < 0
    change = neg[:, 1:] != neg[:, :-1]
    ok = change.sum(axis=1) == m
    out = np.empty((f, m))
    if np.any(ok):
        rows, cols = np.nonzero(change[ok])
        cols = cols.reshape(-1, m)
        v = vals[ok]
        r_idx = np.arange(v.shape[0])[:, None]
        lo, hi = w[cols], w[cols + 1]
        flo, fhi = v[r_idx, cols], v[r_idx, cols + 1]
        start = lo + (hi - lo) * flo / (flo - fhi)  # linear interpolation
        out[ok] = _newton_refine(t[ok], start, lo, hi, steps=2)
    if not np.all(ok):
        tb = t[~ok]
        omega = np.sort(np.arccos(_chebyshev_roots_cos(tb)), axis=1)
        out[~ok] = _newton_refine(tb, omega)
    return out


def _lpc_frames(a: np.ndarray) -> np.ndarray:
    """A (p + 1,) or (F, p + 1) -> (F, p + 1) float64; ValueError unless the order p is even
    (the LSFs alternate between P's and Q's roots, p / 2 each)."""
    a = np.atleast_2d(np.asarray(a, dtype=np.float64))
    if a.shape[1] % 2 != 1:
        raise ValueError("lpc_to_lsf needs an even order p (p + 1 coefficients)")
    return a


def lpc_to_lsf(a: np.ndarray) -> np.ndarray:
    """Minimum-phase A (F, p + 1) with a_0 = 1 and even p -> LSFs (F, p) in radians, ascending.

    LSFs at even indices (0, 2, ...) are roots of P, at odd indices roots of Q. The grid and
    Newton fast path is compiled (``artic_sim.speech.native``, csrc/lsf.c) where a C compiler
    is; the frames it does not separate, and every frame without the compiled code, go to
    :func:`lpc_to_lsf_numpy`, the reference.
    """
    from artic_sim.speech.native import lpc_to_lsf_c

    a = _lpc_frames(a)
    w, basis = _grid((a.shape[1] - 1) // 2)
    got = lpc_to_lsf_c(a, w, basis)
    if got is None:
        return lpc_to_lsf_numpy(a)
    lsf, ok = got
    if not np.all(ok):
        lsf[~ok] = lpc_to_lsf_numpy(a[~ok])
    return np.sort(lsf, axis=1)


def lpc_to_lsf_numpy(a: np.ndarray) -> np.ndarray:
    """:func:`lpc_to_lsf` in numpy, vectorised over frames (the reference of the compiled one)."""
    a = _lpc_frames(a)
    pp, qq = _symmetric_halves(a)
    out = [_cosine_series_roots(_chebyshev_series(sym)) for sym in (pp, qq)]
    return np.sort(np.concatenate(out, axis=1), axis=1)


def lsf_to_lpc(lsf: np.ndarray) -> np.ndarray:
    """LSFs (F, p) ascending, p even -> A (F, p + 1) with a_0 = 1 (inverse of lpc_to_lsf)."""
    lsf = np.atleast_2d(np.asarray(lsf, dtype=np.float64))
    f, p = lsf.shape
    polys = []
    for roots, trivial in ((lsf[:, 0::2], 1.0), (lsf[:, 1::2], -1.0)):
        poly = np.zeros((f, p + 2))
        poly[:, 0] = 1.0
        poly[:, 1] = trivial
        deg = 1
        for i in range(roots.shape[1]):
            c = -2.0 * np.cos(roots[:, i : i + 1])
            new = poly.copy()
            new[:, 1 : deg + 2] += c * poly[:, : deg + 1]
            new[:, 2 : deg + 3] += poly[:, : deg + 1]
            poly = new
            deg += 2
        polys.append(poly)
    return (0.5 * (polys[0] + polys[1]))[:, : p + 1]


def lsf_is_valid(lsf: np.ndarray) -> np.ndarray:
    """(F, p) -> (F,) bool: finite, strictly ascending, inside (0, pi)."""
    lsf = np.atleast_2d(lsf)
    return (
        np.all(np.isfinite(lsf), axis=1)
        & np.all(np.diff(lsf, axis=1) > 0, axis=1)
        & (lsf[:, 0] > 0)
        & (lsf[:, -1] < np.pi)
    )


# ----------------------------------------------------------------------------- envelope


def log_envelope(a: np.ndarray, log_gain: np.ndarray, omega_rad: np.ndarray, alpha: float = WARP_ALPHA) -> np.ndarray:
    """Natural-log power envelope ln(g^2 / |A(exp(j beta(w)))|^2), (F, len(omega_rad)),
    at linear frequencies ``omega_rad`` (rad/sample)."""
    a = np.atleast_2d(np.asarray(a, dtype=np.float64))
    beta = warp_frequency(omega_rad, alpha)
    resp = np.exp(-1j * np.outer(np.arange(a.shape[1]), beta))  # (p + 1, W)
    mag2 = np.abs(a @ resp) ** 2
    return 2.0 * np.asarray(log_gain, dtype=np.float64).reshape(-1, 1) - np.log(mag2)


def features_to_log_envelope(features: np.ndarray, omega_rad: np.ndarray, alpha: float = WARP_ALPHA) -> np.ndarray:
    """(T, 41) features -> natural-log power envelope (T, W) re-made from the LSFs and gain."""
    f = np.asarray(features, dtype=np.float64)
    return log_envelope(lsf_to_lpc(f[:, :N_LSF]), f[:, N_LSF], omega_rad, alpha)


# ----------------------------------------------------------------------------- analysis


@dataclass
class Analysis:
    """Per-frame warped LPC analysis (float64): ``lpc`` (T, 41) with a_0 = 1,
    ``log_gain`` (T,) natural log of g, ``lsf`` (T, 40) radians."""

    lpc: np.ndarray
    log_gain: np.ndarray
    lsf: np.ndarray

    def features(self) -> np.ndarray:
        """(T, 41) float32: [lsf | log_gain]."""
        return np.concatenate([self.lsf, self.log_gain[:, None]], axis=1).astype(np.float32)


def n_frames(n_samples: int, rate_hz: float) -> int:
    """T = round(duration / 5 ms) for a signal of ``n_samples`` at ``rate_hz``."""
    return int(np.floor(n_samples / rate_hz / FRAME_SHIFT_S + 0.5))


_WINDOW: list = []


def analysis_window() -> tuple[np.ndarray, float]:
    """(the 400-sample Hann window of step 2, sum of its squares), made once (read-only)."""
    if not _WINDOW:
        win_len = int(round(AUDIO_RATE_HZ * WINDOW_S))
        window = np.hanning(win_len + 2)[1:-1]
        window.flags.writeable = False
        _WINDOW.append((window, float(np.sum(window**2))))
    return _WINDOW[0]


def frame_power_spectra(audio_16k: np.ndarray, n: int) -> np.ndarray:
    """16 kHz mono (N,) -> (n, N_FFT/2 + 1) windowed power spectra |X|^2 / sum(w^2),
    frame k centred on sample 80 k (t = k * 5 ms)."""
    hop = int(round(AUDIO_RATE_HZ * FRAME_SHIFT_S))
    win_len = int(round(AUDIO_RATE_HZ * WINDOW_S))
    half = win_len // 2
    x = np.asarray(audio_16k, dtype=np.float64)
    need = (n - 1) * hop + win_len  # padded length needed
    pad_right = max(need - half - len(x), half)
    mode = "reflect" if len(x) > max(half, pad_right) else "constant"
    xp = np.pad(x, (half, pad_right), mode=mode)
    frames = np.lib.stride_tricks.sliding_window_view(xp, win_len)[: (n - 1) * hop + 1 : hop]
    window, norm = analysis_window()
    spec = np.fft.rfft(frames * window, n=N_FFT, axis=1)
    return (spec.real**2 + spec.imag**2) / norm


def analyse_power(power: np.ndarray, alpha: float = WARP_ALPHA) -> Analysis:
    """Power spectra (F, N_FFT/2 + 1) -> warped LPC, gain and LSFs (steps 4-7)."""
    r = condition_autocorrelation(warped_autocorrelation(power, alpha, N_LSF))
    a, err = levinson(r)
    lsf = lpc_to_lsf(a)
    bad = ~lsf_is_valid(lsf)
    gamma = 0.99
    while np.any(bad) and gamma > 0.5:
        shrink = gamma ** np.arange(N_LSF + 1)
        a[bad] = a[bad] * shrink
        lsf[bad] = lpc_to_lsf(a[bad])
        bad = ~lsf_is_valid(lsf)
        gamma *= 0.99
    if np.any(bad):  # pragma: no cover - would need a pathological spectrum
        raise DataError(f"LSF root finding failed on {int(bad.sum())} frames")
    return Analysis(lpc=a, log_gain=0.5 * np.log(err), lsf=lsf)


def _check_audio(audio: np.ndarray, sample_rate: float, source: Optional[PathLike]) -> np.ndarray:
    from artic_sim.io.audio import mix_to_mono

    x = np.asarray(audio)
    if x.ndim not in (1, 2):
        raise DataError(f"audio must be (N,) or (N, channels), got shape {x.shape}", source)
    if x.size == 0:
        raise DataError("audio is empty", source)
    if not np.issubdtype(x.dtype, np.number):
        raise DataError(f"audio has non-numeric type {x.dtype}", source)
    if not np.isfinite(sample_rate) or sample_rate < MIN_RATE_HZ:
        raise DataError(f"sample rate {sample_rate} Hz is under {MIN_RATE_HZ} Hz", source)
    x = mix_to_mono(x)
    if not np.all(np.isfinite(x)):
        raise DataError("audio contains NaN or infinite samples", source)
    return x


def audio_power_spectra(audio: np.ndarray, sample_rate: float,
                        source: Optional[PathLike] = None) -> np.ndarray:
    """Audio (N,) or (N, channels) at any rate >= 8 kHz -> the power spectra of its frames at
    200 Hz (checked, resampled to 16 kHz): the start of every feature kind."""
    from artic_sim.io.audio import resample

    x = _check_audio(audio, sample_rate, source)
    n = n_frames(len(x), sample_rate)
    if n < 1:
        raise DataError(f"audio is too short ({len(x)} samples, under one 5 ms frame)", source)
    if sample_rate != AUDIO_RATE_HZ:
        x = resample(x, sample_rate, AUDIO_RATE_HZ)
    return frame_power_spectra(x, n)


def analyse(audio: np.ndarray, sample_rate: float, *, alpha: float = WARP_ALPHA, source: Optional[PathLike] = None) -> Analysis:
    """Audio (N,) or (N, channels) at any rate >= 8 kHz -> :class:`Analysis` at 200 Hz."""
    return analyse_power(audio_power_spectra(audio, sample_rate, source), alpha)


def extract(audio: np.ndarray, sample_rate: float, *, alpha: float = WARP_ALPHA, source: Optional[PathLike] = None) -> np.ndarray:
    """Speech -> (T, 41) float32 features: 40 warped LSFs (rad, strictly ascending in
    (0, pi)) + ln gain; frame k centred at k * 5 ms, T = round(duration / 5 ms).

    ``audio``: (N,) or (N, channels) samples in [-1, 1], any rate >= 8 kHz (resampled to
    16 kHz). ``alpha``: all-pass warping factor (0.42 is mel-like at 16 kHz; 0 gives plain
    LPC). ``source``: file name used in error messages. Empty, NaN or too-short audio and
    rates under 8 kHz raise DataError.
    """
    return analyse(audio, sample_rate, alpha=alpha, source=source).features()


def extract_file(path: PathLike) -> np.ndarray:
    """Audio file (any libsndfile format, any rate >= 8 kHz, any channels) -> (T, 41) float32."""
    from artic_sim.io.audio import read_audio

    samples, rate = read_audio(path)
    return extract(samples, rate, source=path)


def validate_features(x: np.ndarray, path: Optional[PathLike] = None) -> np.ndarray:
    """Check a feature matrix: shape (T, 41), T > 0, all finite. Returns it as float32;
    raises DataError naming ``path`` otherwise (``artic_sim.io.arrays.check_frames``)."""
    from artic_sim.io.arrays import check_frames

    return check_frames(x, N_FEATURES, "features", path, dtype=np.float32)


def save_features(path: PathLike, features: np.ndarray) -> Path:
    """Write (T, 41) float32 features as .npy atomically (temp file + os.replace)."""
    from artic_sim.io.atomic import save_npy

    p = Path(path)
    return save_npy(p, validate_features(features, p))


def load_features(path: PathLike) -> np.ndarray:
    """Read and validate a (T, 41) .npy feature file (DataError naming the file if bad)."""
    from artic_sim.io.arrays import load_npy

    return validate_features(load_npy(path, "feature"), Path(path))

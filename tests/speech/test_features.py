"""artic_sim.speech.features: warped LPC -> 40 LSFs + log gain at 200 Hz, against exact references."""

import subprocess
import sys

import numpy as np
import pytest
import soundfile as sf
from scipy.signal import lfilter

from artic_sim.speech import features as F
from artic_sim.conventions import N_FEATURES, WARP_ALPHA
from artic_sim.errors import DataError
from artic_sim.io.audio import write_wav

DB = 10.0 / np.log(10.0)  # natural-log power -> dB


def formant_polynomial(freqs_rad, bandwidths_rad):
    """A(z) of a cascade of second-order resonators (poles at radius exp(-b/2))."""
    a = np.array([1.0])
    for f, b in zip(freqs_rad, bandwidths_rad):
        r = np.exp(-b / 2)
        a = np.convolve(a, [1.0, -2 * r * np.cos(f), r * r])
    return a


def speech_like(rng, seconds=1.0, rate=16000):
    """Voiced (120 Hz pulses through three formants), a noise burst (fricative), and silence."""
    n = int(seconds * rate)
    third = n // 3
    pulses = np.zeros(third)
    pulses[:: rate // 120] = 1.0
    voiced = lfilter([1.0], formant_polynomial([0.3, 0.9, 1.5], [0.05, 0.06, 0.1]), pulses)
    voiced = 0.3 * voiced / np.abs(voiced).max()
    fric = lfilter([1.0, -0.9], [1.0], 0.05 * rng.standard_normal(third))
    silence = np.zeros(n - 2 * third)
    return np.concatenate([voiced, fric, silence]).astype(np.float32)


def assert_valid_lsf(feats):
    lsf = feats[:, :40].astype(np.float64)
    assert np.all(np.isfinite(feats))
    assert np.all(lsf > 0) and np.all(lsf < np.pi)
    assert np.all(np.diff(lsf, axis=1) > 0)


def test_shape_dtype_and_frame_count(rng):
    x = speech_like(rng, 1.0)
    f = F.extract(x, 16000)
    assert f.shape == (200, N_FEATURES) and f.dtype == np.float32
    assert_valid_lsf(f)
    for n, rate in [(16000 + 37, 16000), (44100 * 2 + 100, 44100), (12345, 22050), (8000, 8000)]:
        dur = n / rate
        got = F.extract(np.zeros(n), rate).shape[0]
        assert got == round(dur / 0.005)
        assert abs(got - dur * 200) <= 1  # within one frame of EMA at 200 Hz


def test_lsfs_ordered_on_speech_and_silence(rng):
    x = speech_like(rng, 1.5)
    assert_valid_lsf(F.extract(x, 16000))
    # digital silence: A = 1, so the LSFs are k pi / 41 and the gain is the floor
    s = F.extract(np.zeros(4000), 16000)
    assert_valid_lsf(s)
    np.testing.assert_allclose(s[:, :40], np.tile(np.pi * np.arange(1, 41) / 41, (len(s), 1)), atol=1e-6)
    assert np.allclose(s[:, 40], 0.5 * np.log(F.NOISE_FLOOR_ABS), atol=1e-4)
    # near-silence and a pure tone (a very sharp line) stay valid too
    assert_valid_lsf(F.extract(1e-7 * rng.standard_normal(4000), 16000))
    t = np.arange(8000) / 16000
    assert_valid_lsf(F.extract(0.9 * np.sin(2 * np.pi * 1000 * t), 16000))


def test_alpha_zero_autocorrelation_is_exact(rng):
    frames = rng.standard_normal((3, 400))
    power = np.abs(np.fft.rfft(frames, F.N_FFT, axis=1)) ** 2
    r = F.warped_autocorrelation(power, alpha=0.0)
    ref = np.array([[np.dot(f[: 400 - k], f[k:]) for k in range(41)] for f in frames])
    np.testing.assert_allclose(r, ref, atol=1e-10)


def test_warped_autocorrelation_matches_uniform_warped_axis(rng):
    """Reference: the exact DTFT power sampled uniformly on the warped axis (w = beta^-1(w~))."""
    frame = rng.standard_normal(400) * np.hanning(400)
    power = np.abs(np.fft.rfft(frame, F.N_FFT)) ** 2
    r = F.warped_autocorrelation(power[None], alpha=WARP_ALPHA)[0]
    n_grid = 8192
    wt = (np.arange(n_grid) + 0.5) * np.pi / n_grid  # midpoint rule on the warped axis
    w = F.warp_frequency(wt, -WARP_ALPHA)  # inverse warping
    dtft = np.exp(-1j * np.outer(w, np.arange(400))) @ frame
    p_w = np.abs(dtft) ** 2
    ref = np.array([np.mean(p_w * np.cos(k * wt)) for k in range(41)])
    np.testing.assert_allclose(r, ref, rtol=1e-6, atol=1e-9 * ref[0])


def test_warp_inverse_and_endpoints():
    w = np.linspace(0, np.pi, 101)
    np.testing.assert_allclose(F.warp_frequency(F.warp_frequency(w, 0.42), -0.42), w, atol=1e-12)
    assert F.warp_frequency(np.pi, 0.42) == pytest.approx(np.pi)
    # finite-difference check of the Jacobian
    h = 1e-6
    fd = (F.warp_frequency(w[1:-1] + h) - F.warp_frequency(w[1:-1] - h)) / (2 * h)
    np.testing.assert_allclose(F.warp_derivative(w[1:-1]), fd, rtol=1e-7)


def test_known_warped_all_pole_filter_is_recovered():
    """Power spectrum of g^2 / |A(exp(j beta(w)))|^2 with five known resonances in."""
    a_true = np.zeros(41)
    a5 = formant_polynomial([0.4, 1.0, 1.6, 2.2, 2.8], [0.05, 0.08, 0.1, 0.15, 0.2])
    a_true[: len(a5)] = a5
    w = 2 * np.pi * np.arange(F.N_FFT // 2 + 1) / F.N_FFT
    power = np.exp(F.log_envelope(a_true[None], np.array([np.log(0.1)]), w))
    got = F.analyse_power(power)
    lsf_true = F.lpc_to_lsf(a_true[None])
    # tolerance 2e-3 rad: the lag window and -60 dB floor of step 5 are the only bias
    np.testing.assert_allclose(got.lsf, lsf_true, atol=2e-3)
    assert got.log_gain[0] == pytest.approx(np.log(0.1), abs=5e-3)


def test_known_all_pole_filter_from_audio_alpha_zero(rng):
    """White noise through a known 4-pole filter, plain LPC (alpha = 0): the two
    resonances' LSF pairs (averaged over frames) are recovered to 0.02 rad."""
    a = formant_polynomial([0.5, 1.5], [0.05, 0.08])
    x = lfilter([1.0], a, 0.01 * rng.standard_normal(16000 * 2))
    feats = F.extract(x, 16000, alpha=0.0)
    a40 = np.zeros(41)
    a40[:5] = a
    lsf_true = F.lpc_to_lsf(a40[None])[0]
    mean_lsf = feats[20:-20, :40].mean(axis=0)
    # the LSFs that bracket each resonance
    for f0 in (0.5, 1.5):
        idx = np.argsort(np.abs(lsf_true - f0))[:2]
        np.testing.assert_allclose(mean_lsf[idx], lsf_true[idx], atol=0.02)


def test_lsf_round_trip_and_envelope_remade(rng):
    an = F.analyse(speech_like(rng, 1.0), 16000)
    np.testing.assert_allclose(F.lsf_to_lpc(an.lsf), an.lpc, atol=1e-6 * np.abs(an.lpc).max())
    w = np.linspace(0, np.pi, 1024)
    analysed = F.log_envelope(an.lpc, an.log_gain, w)
    remade = F.features_to_log_envelope(an.features(), w)  # from the float32 features
    # tolerance: 1e-3 dB anywhere (float32 rounding of the LSFs costs about 1e-4 dB)
    assert np.abs(analysed - remade).max() * DB < 1e-3


def test_envelope_follows_the_spectrum(rng):
    """The model envelope tracks the smoothed periodogram of a vowel to within 3 dB rms."""
    pulses = np.zeros(4000)
    pulses[::133] = 1.0
    a = formant_polynomial([0.3, 0.9, 1.5], [0.05, 0.06, 0.1])
    x = lfilter([1.0], a, pulses)
    an = F.analyse(x, 16000)
    k = 10
    w = 2 * np.pi * np.arange(F.N_FFT // 2 + 1) / F.N_FFT
    env = F.log_envelope(an.lpc[k : k + 1], an.log_gain[k : k + 1], w)[0]
    true = -np.log(np.abs(np.fft.rfft(a, F.N_FFT)) ** 2)
    diff = (env - true) * DB
    diff -= np.median(diff)  # the level depends on the pulse rate, the shape must not
    band = (w > 0.1) & (w < 2.5)
    assert np.sqrt(np.mean(diff[band] ** 2)) < 3.0


def test_close_lsfs_use_the_eigenvalue_fallback():
    lsf = np.linspace(0.05, 3.1, 40)
    lsf[10:13] = [lsf[10], lsf[10] + 5e-4, lsf[10] + 1e-3]  # three within one grid step
    got = F.lpc_to_lsf(F.lsf_to_lpc(lsf[None]))
    np.testing.assert_allclose(got[0], lsf, atol=1e-6)


def test_lpc_to_lsf_matches_numpy_roots(rng):
    a = F.analyse(speech_like(rng, 0.3), 16000).lpc[5]
    ext = np.r_[a, 0.0]
    ang = np.concatenate([np.angle(np.roots(ext + ext[::-1])), np.angle(np.roots(ext - ext[::-1]))])
    ang = np.sort(ang[(ang > 1e-9) & (ang < np.pi - 1e-9)])
    np.testing.assert_allclose(F.lpc_to_lsf(a[None])[0], ang, atol=1e-9)


@pytest.mark.parametrize("lpc_to_lsf", [F.lpc_to_lsf, F.lpc_to_lsf_numpy])
def test_lpc_to_lsf_takes_one_frame_and_refuses_an_odd_order(lpc_to_lsf):
    """Both paths: one A (p + 1,) is one frame; an odd order p (an even coefficient count) is
    a ValueError, not a wrong answer."""
    lsf = np.linspace(0.1, 3.0, 4)
    a = F.lsf_to_lpc(lsf[None])[0]
    np.testing.assert_allclose(lpc_to_lsf(a), lsf[None], atol=1e-9)
    with pytest.raises(ValueError, match="even order"):
        lpc_to_lsf(np.r_[a, 0.0])


def test_resampled_and_stereo_input_match_16k(rng):
    x16 = speech_like(rng, 0.6)
    from artic_sim.io.audio import resample

    x48 = resample(x16, 16000, 48000)
    f16 = F.extract(x16, 16000)
    f48 = F.extract(x48, 48000)
    assert f48.shape == f16.shape
    voiced = slice(5, 35)
    assert np.median(np.abs(f48[voiced] - f16[voiced])) < 0.01
    stereo = np.stack([x16, x16], axis=1)
    np.testing.assert_allclose(F.extract(stereo, 16000), f16, atol=1e-5)


def test_pcm16_quantisation_does_not_change_features(tmp_path, rng):
    """A float signal and its PCM16 wav give nearly the same features: speech within
    0.01 rad (measured 0.005), near-silence below one PCM16 step (which the wav rounds
    to digital zero) within 0.05 rad (measured 0.03; 0.10 with a -100 dB floor)."""
    x = speech_like(rng, 0.9)
    n = len(x) // 3
    x[2 * n :] = 1e-5 * rng.standard_normal(len(x) - 2 * n)  # 0.3 PCM16 steps rms
    wav = write_wav(tmp_path / "q.wav", x, 16000)
    diff = np.abs(F.extract(x, 16000) - F.extract_file(wav))
    frames_loud = slice(0, int(2 * n / 80) - 5)
    frames_quiet = slice(int(2 * n / 80) + 5, None)
    assert diff[frames_loud, :40].max() < 0.01
    assert diff[frames_quiet, :40].max() < 0.05
    assert diff[:, 40].max() < 0.05


def test_deterministic(rng):
    x = speech_like(rng, 0.4)
    np.testing.assert_array_equal(F.extract(x, 16000), F.extract(x.copy(), 16000))


@pytest.mark.parametrize(
    "audio, rate, problem",
    [
        (np.zeros(0), 16000, "empty"),
        (np.array([0.0, np.nan] * 800), 16000, "NaN"),
        (np.zeros(1600), 6000, "under 8000 Hz"),
        (np.zeros(10), 16000, "too short"),
        (np.zeros((10, 2, 2)), 16000, "shape"),
    ],
)
def test_bad_audio_is_data_error(audio, rate, problem):
    with pytest.raises(DataError, match=problem):
        F.extract(audio, rate, source="x.wav")


def test_bad_files_name_the_file(tmp_path):
    p = tmp_path / "notaudio.wav"
    p.write_text("hello, I am text\n" * 20)
    with pytest.raises(DataError, match="notaudio.wav"):
        F.extract_file(p)
    sf.write(str(tmp_path / "low.wav"), np.zeros(700), 7000)
    with pytest.raises(DataError, match=r"low.wav: sample rate 7000 Hz is under 8000 Hz"):
        F.extract_file(tmp_path / "low.wav")


def test_validate_features(tmp_path):
    good = np.zeros((3, 41), np.float64)
    assert F.validate_features(good).dtype == np.float32
    for bad, problem in [(np.zeros((3, 40)), "shape"), (np.zeros((0, 41)), "no frames"), (np.full((2, 41), np.nan), "NaN")]:
        with pytest.raises(DataError, match=problem) as err:
            F.validate_features(bad, tmp_path / "f.npy")
        assert "f.npy" in str(err.value)
    p = F.save_features(tmp_path / "ok.npy", good)
    assert (p.stat().st_mode & 0o777) == 0o644
    np.testing.assert_array_equal(F.load_features(p), good.astype(np.float32))
    (tmp_path / "junk.npy").write_bytes(b"junk")
    with pytest.raises(DataError, match="junk.npy"):
        F.load_features(tmp_path / "junk.npy")


def test_command_writes_npy_atomically(tmp_path, rng):
    wav = write_wav(tmp_path / "in.wav", speech_like(rng, 0.5), 16000)
    out = tmp_path / "out.npy"
    cmd = [sys.executable, "-m", "artic_sim.cli.main", "features", str(wav), "--out", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    arr = np.load(out)
    assert arr.shape == (100, 41) and arr.dtype == np.float32
    np.testing.assert_allclose(arr, F.extract_file(wav), atol=0)
    # exists without --force
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 2 and "already exists" in res.stderr
    # bad input: one-line error, non-zero exit, no output
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"RIFF1234WAVEjunk")
    out2 = tmp_path / "out2.npy"
    res = subprocess.run(cmd[:4] + [str(bad), "--out", str(out2)], capture_output=True, text=True)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "bad.wav" in res.stderr
    assert not out2.exists()
    assert sorted(q.name for q in tmp_path.iterdir()) == ["bad.wav", "in.wav", "out.npy"]

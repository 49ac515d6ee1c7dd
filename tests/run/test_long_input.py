"""Long input a block at a time (artic_sim.run.blocks and its parts) gives the whole-input
result, boundaries included: the features and the resampled speech exactly, the inversion
to float32 rounding (< 1e-5 cm: the networks' context and MLPG's margin cover every
block's boundaries), the fit and the simulation bit for bit given the same EMA (their
state carried across blocks); end to end, the fit's sensitivity to that rounding is the
stated tolerance (activations 0.02, simulated coils 0.02 mm)."""

import json

import numpy as np
import pytest

from artic_sim.conventions import FRAME_RATE_HZ
from artic_sim.errors import DataError, OutputError
from artic_sim.io.incremental import NpyAppender, npz_from_files, read_rows
from artic_sim.resources import default_model_dir, examples_dir

INVERSION_TOL_CM = 1e-5


@pytest.fixture(scope="module")
def articulator():
    from artic_sim.articulator.model import ArticulatorModel

    return ArticulatorModel.load()


@pytest.fixture(scope="module")
def long_features():
    """1200 frames (6 s): the example's features, forwards then backwards, three times."""
    f = np.load(examples_dir() / "example_features.npy")
    return np.concatenate([f, f[::-1], f])[:1200]


def test_npy_written_and_read_a_block_at_a_time(tmp_path):
    x = np.random.default_rng(0).standard_normal((101, 6, 3))
    with NpyAppender(tmp_path / "a.npy", 101, (6, 3)) as out:
        for a in range(0, 101, 17):
            out.append(x[a:a + 17])
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), x)
    np.testing.assert_array_equal(read_rows(tmp_path / "a.npy", 40, 90), x[40:90])
    npz_from_files(tmp_path / "z.npz", {"x": tmp_path / "a.npy", "names": np.array(["p", "q"])})
    z = np.load(tmp_path / "z.npz")
    np.testing.assert_array_equal(z["x"], x)
    assert list(z["names"]) == ["p", "q"]
    short = NpyAppender(tmp_path / "b.npy", 10, (2,))
    short.append(np.zeros((4, 2)))
    with pytest.raises(OutputError, match="4 of 10 rows"):
        short.close()
    with pytest.raises(DataError, match="holds 3"):
        with NpyAppender(tmp_path / "c.npy", 3) as out:
            out.append(np.zeros(5))


@pytest.mark.parametrize("rate", [16000, 44100])
def test_block_features_equal_the_whole_recording(tmp_path, monkeypatch, rate):
    """Decoded (and resampled) in blocks of 5000 samples, analysed in blocks of 97 frames:
    the features of the whole file, boundaries and padded ends included."""
    import soundfile as sf

    from artic_sim.io.audio import read_audio, resample
    from artic_sim.speech import chunked
    from artic_sim.speech.spectral import LSF_SPEC, features_from_file

    x, r = read_audio(examples_dir() / "example.wav")
    path = tmp_path / f"speech{rate}.flac"
    sf.write(path, resample(x, r, rate) if rate != r else x, rate)
    monkeypatch.setattr(chunked, "BLOCK_SAMPLES", 5000)
    speech = chunked.decode_speech(path, tmp_path)
    whole_x, whole_rate = read_audio(path)
    np.testing.assert_array_equal(speech.samples(0, speech.n_samples),
                                  resample(whole_x, whole_rate, 16000))
    blocks = [f for _, f in chunked.feature_blocks(speech, LSF_SPEC, 97)]
    whole = features_from_file(path)
    assert len(blocks) > 3 and speech.n_frames == len(whole)
    np.testing.assert_array_equal(np.concatenate(blocks), whole)


STREAM_MODEL = default_model_dir().parent / "stream_model"


@pytest.mark.parametrize("kind", [None, "dnn", "bigru_jd3", "stream"])
def test_inversion_blocks_equal_the_whole_input(long_features, kind):
    """TCN (receptive field 455 frames), DNN (a 22-frame window), BiGRU (2 s of margin) and
    the causal stream TCN, all with MLPG: blocks of 150 frames give the whole input's EMA."""
    from artic_sim.inversion.chunked import context_frames, predict_ema_blocks
    from artic_sim.inversion.predict import bundled_model_dir, load_model
    from artic_sim.resources import default_model_dir

    root = default_model_dir() / "baselines" / kind if kind == "bigru_jd3" else (
        STREAM_MODEL if kind == "stream" else bundled_model_dir(kind))
    model = load_model(root)
    feats = long_features if kind != "bigru_jd3" else long_features[:700]
    whole = model.predict_ema_cm(feats)
    blocks = list(predict_ema_blocks(model, lambda lo, hi: feats[lo:hi], len(feats), 150))
    assert [a for a, _ in blocks] == list(range(0, len(feats), 150))
    assert context_frames(model) < len(feats)  # the blocks do not all see the whole input
    got = np.concatenate([e for _, e in blocks])
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, whole, rtol=0, atol=INVERSION_TOL_CM)


@pytest.mark.parametrize("causal", [False, True])
def test_tcn_receptive_field_is_what_the_network_reads(causal):
    """A change to one input frame moves the TCN's outputs within the receptive field only
    (the shipped TCN, and the causal stream TCN: a kernel span back, its lookahead ahead)."""
    from artic_sim.inversion.chunked import receptive_field_frames
    from artic_sim.inversion.predict import load_model

    model = load_model(STREAM_MODEL if causal else None)
    rf = receptive_field_frames(model.config["architecture"])
    x = model.network_inputs(np.load(examples_dir() / "example_features.npy")[:400])
    x = np.concatenate([x, x, x])
    y0 = model.predict_normalised(x)
    x[600] += 1.0
    moved = np.flatnonzero(np.abs(model.predict_normalised(x) - y0).max(axis=1) > 0)
    assert moved.min() >= 600 - rf and moved.max() <= 600 + rf
    assert moved.max() - moved.min() > (rf // 2 if causal else rf)  # and not much wider than it reaches
    if causal:  # output t reads input up to t + lookahead only
        assert moved.min() >= 600 - model.config["architecture"]["lookahead_frames"]


def test_block_fit_equals_the_whole_fit(articulator):
    """BlockFit over blocks of 1, 2 and 7 frames: fit_activations' result, bit for bit."""
    from artic_sim.fit import fit_activations
    from artic_sim.run.chunked_fit import BlockFit

    rest = np.asarray(articulator.rest_coil_positions_m, dtype=float)
    n = 40
    t = np.arange(n) / 200.0
    targets = np.repeat(rest[None], n, axis=0)
    targets[:, 1:3, 2] -= 0.004 * np.sin(np.pi * t / t[-1])[:, None]
    targets[:, 3:, 2] += 0.002 * np.sin(2 * np.pi * 3 * t)[:, None]
    targets[25, 3:, 2] += 0.03  # out of reach: the next frame restarts
    init = np.repeat(np.asarray(articulator.home_qpos, float)[None], n, axis=0)
    whole = fit_activations(articulator, targets, initial_qpos=init)
    fit, frames, sizes = BlockFit(articulator), [], [1, 2, 7, 7, 7, 7, 9]
    parts, a = [], 0
    for k in sizes:
        parts.append(fit.fit(targets[a:a + k], init[a:a + k],
                             on_frame=lambda j, act, q: frames.append(j)))
        a += k
    assert frames == list(range(n)) and whole.unreachable[25]
    for name in ("activations", "qpos", "residual_mm", "unreachable", "success"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts]),
                                      getattr(whole, name), err_msg=name)
    # the initial postures as a function (a live stream's), called only for blocks with a restart
    fit, calls, lazy_parts, a = BlockFit(articulator), [], [], 0
    for k in sizes:
        lazy_parts.append(fit.fit(targets[a:a + k], lambda a=a, k=k: calls.append(a) or init[a:a + k]))
        a += k
    assert calls == [0]  # only the first frame restarts here (25 is out of reach, not failed)
    for name in ("activations", "qpos", "residual_mm", "unreachable", "success"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in lazy_parts]),
                                      getattr(whole, name), err_msg=name)
    # a restart in a later block (as after a failed frame), from postures other than the last fit's
    moved = init + 0.02 * np.sin(np.arange(n))[:, None] * (np.arange(init.shape[1]) % 2)
    runs = []
    for lazy in (False, True):
        fit, calls, got, a = BlockFit(articulator), [], [], 0
        for i, k in enumerate(sizes):
            fit.restart = fit.restart or i == 4
            got.append(fit.fit(targets[a:a + k], (lambda a=a, k=k: calls.append(a) or moved[a:a + k]) if lazy
                               else moved[a:a + k]))
            a += k
        runs.append(got)
    assert calls == [0, sum(sizes[:4])]
    for name in ("activations", "qpos", "residual_mm", "success"):
        np.testing.assert_array_equal(*[np.concatenate([getattr(p, name) for p in r]) for r in runs], err_msg=name)


def test_video_rows_equal_the_whole_resampling(articulator):
    """VideoRows over blocks of 13 frames: resample_qpos / resample_frames of the whole."""
    from artic_sim.render.frames import resample_qpos
    from artic_sim.render.video import resample_frames
    from artic_sim.run.blocks import VideoRows

    n, m = 203, articulator.mj_model
    rng = np.random.default_rng(1)
    q = rng.standard_normal((n, m.nq))
    targets = rng.standard_normal((n, 6, 3))
    for fps in (30.0, 25.0, 7.0):
        rows = VideoRows(m, n, fps, ["physics"])
        for a in range(0, n, 13):
            rows.add({"physics": q[a:a + 13]}, targets[a:a + 13])
        got, got_targets = rows.result()
        np.testing.assert_allclose(got["physics"], resample_qpos(m, q, FRAME_RATE_HZ, fps),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(got_targets, resample_frames(targets, FRAME_RATE_HZ, fps),
                                   rtol=0, atol=1e-12)


def _animate(in_path, out, block_frames, **kw):
    from artic_sim.run import pipeline

    opt = pipeline.AnimateOptions(video=False, progress=False, block_frames=block_frames,
                                  **kw)
    return pipeline.animate(in_path, out, opt)


@pytest.fixture(scope="module")
def whole_and_blocks(tmp_path_factory, long_features):
    """sim-animate of 600 frames (controls both, a reference) in one block, in blocks of 97
    frames (the inversion's blocks see less than the whole input, the fit and the
    simulation carry their state six times), and in blocks of 97 fed the one-block run's
    EMA (the inversion's float32 rounding taken out)."""
    from artic_sim.run import blocks as run_blocks

    root = tmp_path_factory.mktemp("long")
    feats = root / "f.npy"
    np.save(feats, long_features[:600])
    ref = root / "ref.npy"
    np.save(ref, np.load(examples_dir() / "example_ema.npy")[:600])
    kw = dict(controls="both", reference_path=ref)
    runs = {"whole": _animate(feats, root / "whole", None, **kw),
            "blocks": _animate(feats, root / "blocks", 97, **kw)}
    real = run_blocks.inversion_pass

    def same_ema(*args):
        path, busy_s = real(*args)
        path.write_bytes((root / "whole" / "ema_pred.npy").read_bytes())
        return path, busy_s

    run_blocks.inversion_pass = same_ema
    try:
        runs["same_ema"] = _animate(feats, root / "same_ema", 97, **kw)
    finally:
        run_blocks.inversion_pass = real
    return root, runs


@pytest.mark.slow
def test_run_in_blocks_equals_the_run_in_one_block(whole_and_blocks):
    """Fed the same EMA, the run in blocks writes the one-block run's files: every array
    and the report's scores equal to float64 rounding (the fit and the simulation bit for
    bit), boundaries included."""
    root, runs = whole_and_blocks
    a, b = root / "whole", root / "same_ema"
    assert runs["whole"].report["block_frames"] == 600
    assert runs["same_ema"].report["block_frames"] == 97
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
    np.testing.assert_array_equal(np.load(b / "activations.npy"), np.load(a / "activations.npy"))
    za, zb = np.load(a / "trajectories.npz"), np.load(b / "trajectories.npz")
    assert list(za.keys()) == list(zb.keys())
    for k in za.keys():
        if za[k].dtype.kind in "fb":
            np.testing.assert_allclose(zb[k].astype(float), za[k].astype(float), rtol=0,
                                       atol=1e-12, err_msg=k)
        else:
            assert list(za[k]) == list(zb[k]), k
    ra, rb = (json.loads((d / "report.json").read_text()) for d in (a, b))
    for section in ("analytic", "fit", "simulation", "reference"):
        _assert_close_tree(ra[section], rb[section], section, rel=1e-9)


@pytest.mark.slow
def test_run_in_blocks_end_to_end_is_within_the_stated_tolerance(whole_and_blocks):
    """Unpatched: the EMA within 1e-5 cm; the fit turns that float32 rounding into
    activations within 0.02 of the one-block run (1e-3 on average) and simulated coils
    within 0.02 mm. Measured with the tongue's and jaw's tied weights (artic_sim.fit.problem,
    TIED_MUSCLES): activations 1.5e-5 apart at most, simulated coils 5e-6 mm; with 1e-5 cm
    of random noise on the EMA instead, 0.003 at most. Before them (one weight for every
    muscle) the capped Gauss-Newton amplified the rounding along the co-contractions the
    coils do not see: up to 0.21-0.80 apart (11-24 % of the frames over 0.02, mean
    0.001-0.005), coils 0.07-0.18 mm (docs/physics.md, "The fit's undetermined muscles")."""
    root, _ = whole_and_blocks
    a, b = root / "whole", root / "blocks"
    np.testing.assert_allclose(np.load(b / "ema_pred.npy"), np.load(a / "ema_pred.npy"),
                               rtol=0, atol=INVERSION_TOL_CM)
    diff = np.abs(np.load(b / "activations.npy") - np.load(a / "activations.npy"))
    assert diff.max() < 0.02 and diff.mean() < 1e-3, (diff.mean(), np.mean(diff.max(axis=1) > 0.02), diff.max())
    za, zb = np.load(a / "trajectories.npz"), np.load(b / "trajectories.npz")
    for k, tol_m in (("coil_positions_physics_m", 2e-5), ("coil_positions_analytic_m", 1e-4), ("targets_m", 1e-4)):
        np.testing.assert_allclose(zb[k], za[k], rtol=0, atol=tol_m, err_msg=k)


def _assert_close_tree(x, y, where, rel):
    if isinstance(x, dict):
        assert set(x) == set(y), where
        for k in x:
            if k != "mean_time_per_frame_s":
                _assert_close_tree(x[k], y[k], f"{where}.{k}", rel)
    elif isinstance(x, float):
        assert y == pytest.approx(x, rel=rel, abs=1e-12), where
    else:
        assert x == y, where


def test_a_bad_block_names_the_frame_of_the_input(tmp_path):
    """A NaN in the third block of a features .npy: one error naming the input's frame,
    no output left."""
    f = np.load(examples_dir() / "example_features.npy")[:300].copy()
    f[250, 3] = np.nan
    np.save(tmp_path / "bad.npy", f)
    with pytest.raises(DataError, match="frame 250"):
        _animate(tmp_path / "bad.npy", tmp_path / "out", 100)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npy"]


@pytest.mark.parametrize("kind", ["fork", "thread"])
def test_inversion_workers_give_the_serial_result(tmp_path, kind):
    """The blocks' features and inversion shared by two workers (forked processes or
    threads): the same ema_pred.npy as one thread, bit for bit."""
    from artic_sim.inversion.predict import load_model
    from artic_sim.run import blocks

    model = load_model()
    source = blocks.features_pass(examples_dir() / "example.wav", model, tmp_path, 100)
    out = {}
    for k in ("serial", kind):
        (tmp_path / k).mkdir()
        path, busy_s = blocks.inversion_pass(model, source, tmp_path / k, 100, k)
        out[k] = np.load(path)
        assert (busy_s is None) == (k == "serial")
    assert out["serial"].shape == (source.n_frames, 12)
    np.testing.assert_array_equal(out[kind], out["serial"])


def test_block_seconds_option(tmp_path, capsys):
    """--block-seconds S: blocks of S x 200 frames (0: the whole input); a negative one is
    refused with one line."""
    from artic_sim.cli.main import sim_animate

    np.save(tmp_path / "f.npy", np.load(examples_dir() / "example_features.npy")[:120])
    for seconds, frames in (("0.25", 50), ("0", 120)):
        out = tmp_path / f"out{seconds}"
        assert sim_animate([str(tmp_path / "f.npy"), "--out", str(out), "--no-video", "--quiet",
                            "--controls", "analytic", "--no-plots", "--block-seconds",
                            seconds]) == 0
        assert json.loads((out / "report.json").read_text())["block_frames"] == frames
    np.testing.assert_array_equal(np.load(tmp_path / "out0.25" / "ema_pred.npy"),
                                  np.load(tmp_path / "out0" / "ema_pred.npy"))
    assert sim_animate([str(tmp_path / "f.npy"), "--out", str(tmp_path / "bad"), "--no-video",
                        "--quiet", "--block-seconds", "-1"]) == 2
    assert "--block-seconds" in capsys.readouterr().err and not (tmp_path / "bad").exists()

"""artic stream as a long live run: the outputs are written as the stream goes (open-ended
.npy files valid after every sync, a killed process included), Ctrl-C, SIGTERM and a
producer that crashed end it with complete files, an error midway keeps what was done;
nothing per block is kept in memory; the report's figures come in fixed memory (percentiles
from a histogram, the backlog by Lindley's recursion); a late block holds the posture and
the fit then goes on. The bundled stream model and the real fit and simulation throughout."""

import gc
import json
import signal
import subprocess
import sys
import threading
import time
import tracemalloc

import numpy as np
import pytest
import soundfile as sf

from artic_sim.io.incremental import NpyAppender
from artic_sim.resources import assets_dir, examples_dir
from artic_sim.stream.soak import speech_pcm
from artic_sim.stream.timing import BlockTimes, Durations, StageClock

WAV = examples_dir() / "example.wav"
CLI = [sys.executable, "-m", "artic_sim.cli.main", "stream", "--stdin-rate", "16000"]
SYNC_FRAMES = 20  # outputs.SYNC_S at 200 Hz: how far apart the files of a killed run may be


@pytest.fixture(scope="module")
def live_parts():
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.inversion.predict import load_model
    from artic_sim.stream.run import resolve_calibration

    model = load_model(assets_dir() / "stream_model")
    return model, ArticulatorModel.load(), resolve_calibration(None, model)


def test_open_ended_npy_is_valid_after_every_sync(tmp_path, rng):
    path = tmp_path / "a.npy"
    rows = rng.standard_normal((25, 6, 3))
    out = NpyAppender(path, None, (6, 3), np.float64, sync_rows=4)
    assert np.load(path).shape == (0, 6, 3)
    for k in range(len(rows)):
        out.append(rows[k : k + 1])
        got = np.load(path)
        assert len(got) == 4 * ((k + 1) // 4)  # the rows up to the last sync, never more
        np.testing.assert_array_equal(got, rows[: len(got)])
    out.abort()  # a failed stream keeps what it wrote
    np.testing.assert_array_equal(np.load(path), rows)


def test_percentiles_in_fixed_memory_match_numpy(rng):
    x = np.exp(rng.normal(np.log(5e-3), 0.4, 20000))
    d = Durations()
    for v in x:
        d.add(v)
    s = d.summary_ms()
    assert s["mean"] == pytest.approx(1000 * x.mean(), rel=1e-9) and s["max"] == pytest.approx(1000 * x.max())
    assert s["p95"] == pytest.approx(1000 * np.percentile(x, 95, method="inverted_cdf"), rel=1.2e-3)
    assert d.counts.nbytes < 100_000  # the same for any number of blocks


def test_backlog_is_lindleys_recursion():
    t = BlockTimes(0.010)
    for c_ms in (5, 25, 25, 5, 5, 5, 5, 30):
        t.add(c_ms / 1000, c_ms / 1000, {"fit": c_ms / 1000})
    s = t.summary()
    # backlog after each: 0, 15, 30, 25, 20, 15, 10, 30 ms
    assert s["late_blocks"] == 3 and s["max_backlog_ms"] == pytest.approx(30.0)
    assert s["max_backlog_blocks"] == 3 and s["max_delay_ms"] == pytest.approx(40.0)
    assert t.backlog_s == pytest.approx(0.030) and s["stages"]["fit"]["max"] == pytest.approx(30.0)


def test_a_stage_clock_laps_wall_and_cpu_time_at_the_same_boundaries():
    """Each lap is one stage on both clocks (a sleep takes wall-clock time, not the thread's
    CPU), and the laps add up to no more than the whole."""
    clock = StageClock()
    time.sleep(0.02)
    clock.lap("features")
    sum(i * i for i in range(200_000))
    clock.lap("network")
    wall, cpu = clock.elapsed()
    assert list(clock.wall) == list(clock.cpu) == ["features", "network"]
    assert clock.wall["features"] >= 0.02 > clock.cpu["features"]
    assert clock.cpu["network"] > 0.0
    assert sum(clock.wall.values()) <= wall and sum(clock.cpu.values()) <= cpu


def test_a_late_block_holds_the_posture_and_the_fit_goes_on(live_parts):
    from artic_sim.stream.session import StreamSession

    model, art, cal = live_parts
    x, _ = sf.read(str(WAV), dtype="float32")
    # a bound no machine reaches, and a backlog set beyond it: the test does not depend on its speed
    session = StreamSession(model, art, cal, "x", block_ms=10.0, max_backlog_ms=1e9)
    blocks = iter(x[s : s + 160] for s in range(0, len(x), 160))
    before = [session.push(next(blocks)) for _ in range(40)]
    last = next(b for b in reversed(before) if len(b["activations"]))
    assert session.times.held == 0
    session.times.backlog_s = 2e6  # as if the blocks so far had been that much too slow
    held = session.push(next(blocks))
    assert len(held["ema_cm"]) == 2 and held["fit_held"].all() and session.times.held == 1
    np.testing.assert_array_equal(held["activations"], np.repeat(last["activations"][-1:], 2, axis=0))
    np.testing.assert_array_equal(held["qpos_fit"], np.repeat(last["qpos_fit"][-1:], 2, axis=0))
    assert held["qpos"].shape == (2, art.mj_model.nq) and np.all(np.isfinite(held["qpos"]))  # simulated on
    assert np.all(held["fit_residual_mm"] >= 0)
    session.times.backlog_s = 0.0
    after = [session.push(next(blocks)) for _ in range(5)]
    assert not any(b["fit_held"].any() for b in after)
    assert not np.array_equal(after[-1]["activations"][-1], last["activations"][-1])  # fitted again
    assert session.held_frames == 2


def test_blocks_queued_while_behind_are_taken_together(live_parts):
    """Behind by more than the bound, the next push takes the whole blocks the backlog
    stands for (at most 50) and holds them; the EMA is the offline causal model's all the
    same, and every block is counted."""
    from artic_sim.speech.spectral import features_from_file
    from artic_sim.stream.run import file_blocks, run_stream
    from artic_sim.stream.session import MAX_MERGED_BLOCKS, StreamSession

    model, art, cal = live_parts
    session = StreamSession(model, art, cal, "x", block_ms=10.0, max_backlog_ms=1e9)
    blocks, n = file_blocks(WAV, 160)
    pushed, push = [], session.push

    def counted(samples, sink=None):
        out = push(samples, sink)
        pushed.append(len(samples))
        if len(pushed) == 30:
            session.times.backlog_s = 2e6  # far behind from here on
        return out

    session.push = counted
    ema = []
    run_stream(session, blocks, lambda f: ema.append(f["ema_cm"]), n)
    n_samples = sf.info(str(WAV)).frames
    n_blocks = -(-n_samples // 160)
    assert pushed[:30] == [160] * 30 and pushed[30] == MAX_MERGED_BLOCKS * 160 and sum(pushed) == n_samples
    assert session.times.total.n == n_blocks and session.times.held == n_blocks - 30
    offline = model.predict_ema_cm(features_from_file(WAV, model.feature_spec), use_mlpg=False)
    np.testing.assert_allclose(np.concatenate(ema), offline, atol=1e-4, rtol=0)


LEAK_BYTES_PER_BLOCK = 100  # the previous stream kept ~1 KB a block in Python's heap alone


@pytest.mark.slow
def test_nothing_per_block_is_kept_in_memory(live_parts, tmp_path):
    """tracemalloc over 1200 blocks of 10 ms with the fit, the simulation and the output files,
    sampled every 100 blocks after a 300-block warm-up: the least-squares slope of the Python
    heap is under LEAK_BYTES_PER_BLOCK (the previous stream grew by ~1 KB a block, plus its
    native heap). A slope, not the difference of two samples: small objects freed and made
    again move a single difference by tens of KB either way."""
    from artic_sim.stream.run import stream

    model, art, cal = live_parts
    x = np.tile(sf.read(str(WAV), dtype="float32")[0], 8)
    n_blocks, marks = 1500, range(300, 1501, 100)
    seen, count = {}, [0]

    def on_block(frames):
        count[0] += 1
        if count[0] in marks:
            gc.collect()  # garbage in reference cycles is not what a stream keeps
            seen[count[0]] = tracemalloc.get_traced_memory()[0]

    tracemalloc.start()
    try:
        stream((x[s : s + 160] for s in range(0, n_blocks * 160, 160)), tmp_path / "run", model,
               articulator=art, calibration=cal, on_block=on_block)
    finally:
        tracemalloc.stop()
    blocks = np.array(sorted(seen), dtype=float)
    slope = np.polyfit(blocks, [seen[b] for b in sorted(seen)], 1)[0]
    assert slope < LEAK_BYTES_PER_BLOCK, (slope, seen)
    assert len(np.load(tmp_path / "run" / "ema.npy")) == n_blocks * 2


def _start(out, *extra):
    return subprocess.Popen(CLI + ["--out", str(out), *extra], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)


def _feed(proc, seconds, seed=1):
    def run():
        try:
            for data in speech_pcm(seconds, seed):
                proc.stdin.write(data)
            proc.stdin.flush()
        except (BrokenPipeError, ValueError):
            pass

    threading.Thread(target=run, daemon=True).start()


def _wait_rows(path, n, timeout_s=180.0):
    t0 = time.time()
    while time.time() - t0 < timeout_s:
        try:
            if len(np.load(path)) >= n:
                return
        except (OSError, ValueError, EOFError):
            pass
        time.sleep(0.2)
    raise AssertionError(f"{path} did not reach {n} rows")


def test_a_killed_stream_leaves_readable_files(tmp_path):
    out = tmp_path / "live"
    proc = _start(out)
    _feed(proc, 4.0)  # the pipe stays open: a live producer
    _wait_rows(out / "ema.npy", 300)
    proc.kill()
    proc.wait(timeout=30)
    ema, acts = np.load(out / "ema.npy"), np.load(out / "activations.npy")
    parts = {p.stem: np.load(p) for p in (out / "trajectories.parts").glob("*.npy")}
    assert {"qpos_physics", "targets_m", "fit_held", "times_s"} <= set(parts)
    assert len(ema) >= 300 and abs(len(acts) - len(ema)) <= SYNC_FRAMES
    assert all(abs(len(v) - len(ema)) <= SYNC_FRAMES for v in parts.values())
    assert np.all(np.isfinite(parts["qpos_physics"])) and ema.dtype == np.float32
    assert json.loads((out / "report.json").read_text())["status"] == "running"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_and_sigterm_finish_the_folder(tmp_path, sig):
    from artic_sim.render.viewer import load_run

    out = tmp_path / "live"
    proc = _start(out)
    _feed(proc, 4.0)
    _wait_rows(out / "ema.npy", 200)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()[-2000:]
    rep = json.loads((out / "report.json").read_text())
    n = len(np.load(out / "ema.npy"))
    z = np.load(out / "trajectories.npz")
    assert rep["status"] == "complete" and rep["frames"] == n >= 200 and not (out / "trajectories.parts").exists()
    assert all(len(z[k]) == n for k in z.files) and len(np.load(out / "activations.npy")) == n
    assert rep["compute_per_block_ms"]["blocks"] >= n // 2 - 20
    assert load_run(out).qpos.shape[0] == n  # artic view plays it


def test_a_producer_that_crashes_ends_the_stream_cleanly(tmp_path):
    """The producer dies (SIGKILL) mid-sample after 2 s of PCM: EOF for the stream."""
    out = tmp_path / "live"
    pcm = b"".join(speech_pcm(2.0, seed=2)) + b"\x01"
    producer = [sys.executable, "-c", "import os, signal, sys; sys.stdout.buffer.write(sys.stdin.buffer.read()); "
                "sys.stdout.flush(); os.kill(os.getpid(), signal.SIGKILL)"]
    prod = subprocess.Popen(producer, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    res = subprocess.Popen(CLI + ["--out", str(out)], stdin=prod.stdout, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    prod.stdout.close()
    prod.communicate(pcm, timeout=60)
    _, err = res.communicate(timeout=180)
    assert prod.returncode == -signal.SIGKILL and res.returncode == 0, err.decode()[-2000:]
    rep = json.loads((out / "report.json").read_text())
    assert rep["status"] == "complete" and rep["frames"] == len(np.load(out / "ema.npy")) == 400


def test_an_error_midway_keeps_what_was_done(tmp_path):
    x = np.zeros(32000, "<f4")
    x[:16000] = 0.1 * np.sin(np.arange(16000) * 0.05)
    x[20000] = np.nan
    res = subprocess.run(CLI + ["--stdin-format", "f32le", "--no-physics", "--out", str(tmp_path / "o")],
                         input=x.tobytes(), capture_output=True, timeout=120)
    err = res.stderr.decode().strip().splitlines()
    assert res.returncode == 2 and len(err) == 1 and err[0].startswith("error: stdin: ") and "NaN" in err[0], err
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert rep["status"] == "failed" and "NaN" in rep["error"] and len(np.load(tmp_path / "o" / "ema.npy")) > 150
    bad = x.copy()
    bad[5] = np.nan  # before the first frame: nothing is left
    res = subprocess.run(CLI + ["--stdin-format", "f32le", "--no-physics", "--out", str(tmp_path / "p")],
                         input=bad.tobytes(), capture_output=True, timeout=120)
    assert res.returncode == 2 and not (tmp_path / "p").exists()

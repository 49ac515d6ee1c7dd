"""``artic stream``'s sources and outputs: a file fed in real-time-sized blocks, raw PCM from
stdin, or a microphone; the frames gathered and written into one output folder at the end.

Output folder (written whole at the end through ``artic_sim.io.atomic.atomic_dir``, so an
interrupted or failed run leaves none): ``ema.npy`` (T, 12) float32 cm, frame k at k x 5 ms;
``activations.npy`` (T, M) fitted muscle activations; ``trajectories.npz`` with sim-animate's
names (``times_s``, ``targets_m``, the simulated state ``qpos_physics``,
``coil_positions_physics_m``, ``muscle_activation``, the fit's ``qpos_fit`` and
``fit_residual_mm``), so ``artic view DIR`` plays it; ``calibration.json``; ``report.json``
(latency, per-block compute time, the run's figures). Without physics only ``ema.npy`` and
``report.json``.
A stream interrupted by Ctrl-C (stdin, microphone) is finished and written like one that
ended.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Iterable, Iterator, Optional

import numpy as np

from artic_sim.conventions import AUDIO_RATE_HZ, FRAME_RATE_HZ
from artic_sim.errors import DataError, PathLike

CALIBRATION_NAME = "calibration.json"
PCM_FORMATS = {"s16le": np.dtype("<i2"), "f32le": np.dtype("<f4")}


def resolve_calibration(path: Optional[PathLike], model):
    """The Calibration from ``path``, else the model folder's ``calibration.json`` (the frame
    its EMA is predicted in); DataError when neither exists."""
    from artic_sim.articulator.calibrate import Calibration

    if path is not None:
        return Calibration.load(path)
    own = Path(model.path) / CALIBRATION_NAME if model.path is not None else None
    if own is not None and own.is_file():
        return Calibration.load(own)
    raise DataError("no calibration: a live run cannot estimate one from the whole utterance; pass "
                    "--calibration FILE (artic calibrate) or use a model folder with calibration.json, "
                    "or --no-physics", model.path)


def file_blocks(path: PathLike, n_block: int) -> tuple[Iterator[np.ndarray], int]:
    """(16 kHz blocks of ``n_block`` samples of an audio file, its frame count as offline
    analysis counts it). A file at another rate is resampled whole first, as offline."""
    from artic_sim.io.audio import read_audio, resample
    from artic_sim.speech.features import n_frames

    x, rate = read_audio(path)
    if rate < 8000:
        raise DataError(f"sample rate {rate} Hz is under 8000 Hz", path)
    n = n_frames(len(x), rate)
    if rate != AUDIO_RATE_HZ:
        x = resample(x, rate, AUDIO_RATE_HZ).astype(np.float32)
    return (x[s : s + n_block] for s in range(0, len(x), n_block)), n


def pcm_blocks(stream, rate_hz: int, fmt: str, n_block: int, source: str = "stdin") -> Iterator[np.ndarray]:
    """Mono raw PCM (``fmt`` s16le or f32le) read ``n_block`` samples at a time until EOF."""
    if int(rate_hz) != AUDIO_RATE_HZ:
        raise DataError(f"--stdin-rate must be {AUDIO_RATE_HZ} (the features' rate), got {rate_hz}; "
                        f"resample upstream, e.g. ffmpeg -i IN -ac 1 -ar {AUDIO_RATE_HZ} -f s16le -", source)
    dtype = PCM_FORMATS[fmt]
    need = n_block * dtype.itemsize
    buf = b""
    while True:
        chunk = stream.read(need - len(buf))  # a pipe's read(n) waits for n bytes or the end
        if not chunk:
            break
        buf += chunk
        if len(buf) >= need:
            yield _pcm_to_float(buf[:need], dtype)
            buf = buf[need:]
    usable = len(buf) - len(buf) % dtype.itemsize
    if usable:
        yield _pcm_to_float(buf[:usable], dtype)


def _pcm_to_float(data: bytes, dtype) -> np.ndarray:
    from artic_sim.io.audio import mix_to_mono

    return mix_to_mono(np.frombuffer(data, dtype=dtype))


def microphone_blocks(n_block: int, seconds: Optional[float]) -> Iterator[np.ndarray]:
    """Blocks from the default input device at 16 kHz (``sounddevice``), until ``seconds``
    or Ctrl-C. DataError (one line) without sounddevice or an input device."""
    try:
        import sounddevice as sd
    except (ImportError, OSError) as exc:  # OSError: the PortAudio library is missing
        raise DataError(f"microphone: sounddevice is not usable ({exc}); pip install sounddevice, "
                        f"or pipe raw PCM to --stdin-rate {AUDIO_RATE_HZ}") from None
    try:
        sd.check_input_settings(samplerate=AUDIO_RATE_HZ, channels=1, dtype="float32")
        stream = sd.InputStream(samplerate=AUDIO_RATE_HZ, channels=1, dtype="float32", blocksize=n_block)
    except Exception as exc:  # sd.PortAudioError, ValueError: no device or no 16 kHz mono input
        raise DataError(f"microphone: no usable input device ({exc})") from None
    total = None if seconds is None else int(round(float(seconds) * AUDIO_RATE_HZ))
    got = 0
    with stream:
        while total is None or got < total:
            block, _overflowed = stream.read(n_block)
            got += len(block)
            yield np.asarray(block[:, 0], dtype=np.float32)


def run_stream(session, blocks: Iterable[np.ndarray], n_frames: Optional[int] = None,
               pace_s: Optional[float] = None, on_block=None, stop=None) -> dict:
    """Push every block into ``session`` and finish it; {name: (T, ...) array} of all
    frames. ``pace_s``: wait so that blocks are pushed no faster than one per pace_s
    (a file played at real time). ``on_block(frames dict)`` after every block. Ctrl-C, or
    ``stop`` (a ``threading.Event``) set, ends the stream where it is as its end would."""
    parts: dict[str, list] = {}

    def keep(out: dict) -> None:
        for k, v in out.items():
            parts.setdefault(k, []).append(v)
        if on_block is not None:
            on_block(out)

    t_next = time.perf_counter()
    try:
        for block in blocks:
            if stop is not None and stop.is_set():
                n_frames = None
                break
            if pace_s:
                t_next += pace_s
                time.sleep(max(0.0, t_next - time.perf_counter()))
            keep(session.push(block))
    except KeyboardInterrupt:
        n_frames = None  # the stream ends where it was stopped
    keep(session.finish(n_frames))
    return {k: np.concatenate(v) for k, v in parts.items()}


def report_of(session, frames: dict, block_ms: float, source: str, wall_s: float) -> dict:
    from artic_sim.stream.session import algorithmic_latency_ms

    lat = algorithmic_latency_ms(session.lookahead_frames, block_ms)
    n = len(frames["ema_cm"])
    rep = {
        "input": source, "model": str(session.model.path), "frames": n, "duration_s": n / FRAME_RATE_HZ,
        "frame_rate_hz": FRAME_RATE_HZ, "block_ms": float(block_ms),
        "lookahead_frames": session.lookahead_frames,
        "algorithmic_latency_ms": lat["total"], "algorithmic_latency_parts_ms": {k: v for k, v in lat.items() if k != "total"},
        "compute_per_block_ms": session.times.summary(block_ms / 1000.0),
        "physics": session.articulator is not None, "wall_s": wall_s,
    }
    if session.articulator is not None and n:
        res = frames["fit_residual_mm"]
        rep["fit_mean_residual_mm"] = float(np.mean(res))
        rep["fit_frames_over_5mm"] = int(np.sum(res.max(axis=1) > 5.0))
    return rep


def write_outputs(out_dir: PathLike, frames: dict, report: dict, calibration=None) -> Path:
    """The output folder (see the module), atomically."""
    from artic_sim.io.atomic import atomic_dir, save_npy, save_npz, write_json

    with atomic_dir(out_dir) as tmp:
        save_npy(tmp / "ema.npy", np.asarray(frames["ema_cm"], dtype=np.float32))
        if "activations" in frames:
            save_npy(tmp / "activations.npy", frames["activations"])
            n = len(frames["activations"])
            save_npz(tmp / "trajectories.npz", times_s=np.arange(n) / FRAME_RATE_HZ, targets_m=frames["targets_m"],
                     qpos_physics=frames["qpos"], coil_positions_physics_m=frames["coil_positions_m"],
                     muscle_activation=frames["muscle_activation"], qpos_fit=frames["qpos_fit"],
                     fit_residual_mm=frames["fit_residual_mm"])
        if calibration is not None:
            calibration.save(tmp / CALIBRATION_NAME)
        write_json(tmp / "report.json", report)
    return Path(out_dir)


def run_session(blocks: Iterable[np.ndarray], model, *, articulator=None, calibration=None,
                block_ms: float = 10.0, source: str = "", n_frames: Optional[int] = None,
                pace: bool = False, on_block=None, stop=None) -> tuple[dict, dict]:
    """(every frame {name: (T, ...)}, the report) of a session over ``blocks``; nothing
    written. ``on_block``, ``stop``: as :func:`run_stream`."""
    from artic_sim.stream.session import StreamSession

    session = StreamSession(model, articulator, calibration, source)
    t0 = time.perf_counter()
    try:
        frames = run_stream(session, blocks, n_frames, block_ms / 1000.0 if pace else None,
                            on_block, stop)
    except BaseException:
        session.close()
        raise
    return frames, report_of(session, frames, block_ms, source, time.perf_counter() - t0)


def stream(blocks: Iterable[np.ndarray], out_dir: PathLike, model, *, articulator=None, calibration=None,
           block_ms: float = 10.0, source: str = "", n_frames: Optional[int] = None,
           pace: bool = False, on_block=None, stop=None) -> dict:
    """Run a session over ``blocks`` and write ``out_dir``; returns the report."""
    frames, rep = run_session(blocks, model, articulator=articulator, calibration=calibration,
                              block_ms=block_ms, source=source, n_frames=n_frames, pace=pace,
                              on_block=on_block, stop=stop)
    write_outputs(out_dir, frames, rep, calibration)
    return rep

"""``artic stream``: live speech to EMA, muscle activations and the simulated articulators,
a block of audio at a time (``artic_sim.stream``)."""

from __future__ import annotations

HELP = "stream speech (a file, raw PCM on stdin, or a microphone) block by block through a causal model, the fit and the simulation"


def add_arguments(parser) -> None:
    parser.add_argument("input", metavar="IN", nargs="?", default=None,
                        help="an audio file fed in real-time-sized blocks (or use --stdin-rate / --mic)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="output folder: ema.npy (T, 12) cm, activations.npy, trajectories.npz (artic view DIR plays it), report.json")
    parser.add_argument("--model", default=None, metavar="DIR",
                        help="causal inversion model folder (default: the bundled stream model)")
    parser.add_argument("--calibration", default=None, metavar="FILE",
                        help="calibration JSON (default: the model folder's calibration.json)")
    parser.add_argument("--block-ms", type=float, default=10.0, help="audio block length, ms (default 10)")
    parser.add_argument("--stdin-rate", type=int, default=None, metavar="HZ",
                        help="read mono raw PCM from stdin at this rate (16000) until EOF or Ctrl-C")
    parser.add_argument("--stdin-format", choices=["s16le", "f32le"], default="s16le", help="stdin PCM sample format")
    parser.add_argument("--mic", action="store_true", help="record from the default microphone (sounddevice)")
    parser.add_argument("--seconds", type=float, default=None, help="stop the microphone after this long")
    parser.add_argument("--pace", action="store_true", help="feed a file no faster than real time")
    parser.add_argument("--no-physics", action="store_true", help="EMA only: no fit, no simulation")
    parser.add_argument("--force", action="store_true", help="replace an existing output folder")


def _model_dir(arg):
    from pathlib import Path

    from artic_sim.errors import ModelError
    from artic_sim.resources import assets_dir

    if arg is not None:
        return Path(arg)
    bundled = assets_dir() / "stream_model"
    if not (bundled / "config.json").is_file():
        raise ModelError("no bundled stream model: pass --model DIR (a causal TCN folder)", bundled)
    return bundled


def run(args) -> int:
    import sys

    from artic_sim.errors import DataError
    from artic_sim.inversion.predict import load_model
    from artic_sim.io.atomic import check_output
    from artic_sim.stream import run as live
    from artic_sim.stream.session import block_samples, check_streaming_model

    sources = [args.input is not None, args.stdin_rate is not None, args.mic]
    if sum(sources) != 1:
        raise DataError("give exactly one source: IN, --stdin-rate HZ or --mic")
    n_block = block_samples(args.block_ms)
    out = check_output(args.out, args.force)
    model = load_model(_model_dir(args.model))
    check_streaming_model(model)
    articulator = calibration = None
    if not args.no_physics:
        from artic_sim.articulator.model import ArticulatorModel

        calibration = live.resolve_calibration(args.calibration, model)
        articulator = ArticulatorModel.load()
    n_frames = None
    if args.input is not None:
        blocks, n_frames = live.file_blocks(args.input, n_block)
        source = str(args.input)
    elif args.mic:
        blocks, source = live.microphone_blocks(n_block, args.seconds), "microphone"
    else:
        blocks, source = live.pcm_blocks(sys.stdin.buffer, args.stdin_rate, args.stdin_format, n_block), "stdin"
    rep = live.stream(blocks, out, model, articulator=articulator, calibration=calibration, block_ms=args.block_ms,
                      source=source, n_frames=n_frames, pace=args.pace)
    c = rep["compute_per_block_ms"]
    print(f"{out}: {rep['frames']} frames ({rep['duration_s']:.2f} s), algorithmic latency "
          f"{rep['algorithmic_latency_ms']:.1f} ms, compute per {args.block_ms:g} ms block: mean "
          f"{c['mean'] if c['mean'] is not None else float('nan'):.2f} ms, p95 "
          f"{c['p95'] if c['p95'] is not None else float('nan'):.2f} ms, max "
          f"{c['max'] if c['max'] is not None else float('nan'):.2f} ms")
    return 0

"""Whole-run speed of ``sim-animate`` on the bundled example: real-time factor per stage.

Figure: the real-time factor (seconds of speech per second of wall clock) of a complete
``sim-animate`` run on the bundled example, each run a fresh process as a user starts it:

    no video            --no-video                     target >= 5 x real time (2 cores)
    no video, no plots  --no-video --no-plots          (the same without the two SVG plots)
    video 640x480       --size 640x480 --fps 30        target >= 1 x real time (the video
                        set up by a worker started before the fit: artic_sim.run.video_job)
    video, no AA        the same with --antialias 0
    video, 1 process    the same with --render-processes 1 (the default, 2 on 2+ CPUs, has
                        a helper worker render every other frame)
    warm                no video and video 640x480, each the second run inside one process
                        (imports done, caches warm): the per-utterance work a long input
                        or a server sees, per stage
    long input          the input repeated --long-copies times (default 15: 30.5 s), cold, with
                        and without video: where the fixed start-up costs stop dominating
    imports             a fresh interpreter importing what a no-video run's main process
                        imported (read from sys.modules after such a run), pyrender as the
                        forked video job imports it (SciPy hidden from trimesh) against a
                        plain ``import pyrender``, and torch (which inference no longer
                        imports): the fixed start-up cost in the cold runs

For each run the stage durations from its report.json are printed (their sum, "compute",
is also given as a factor; the wall clock adds interpreter start-up), and the CPU time of
the process and its children (ffmpeg included): on a busy machine the steadier figure.  Baseline, measured
in the same run: rendering the same physics trajectory with pyrender's stock physically
based shader and colour+depth read-back (what ``pyrender.OffscreenRenderer`` does by
default) against this project's renderer, per video frame.

Workers (``--workers``, or ``--workers-only`` for this part alone): the same cold runs,
no video and video 640x480, on the example and on a ``--seconds`` long input (the example's
features and speech repeated back to back, made in a temporary folder), with every
background worker (``artic_sim.run.workers``: the simulation beside the fit, the video's
set-up and rendering, its rendering helper) of one kind: "serial" (none: everything in
turn), "thread", "fork", and "default" (the chosen kinds, ``DEFAULT_KINDS``); the kinds
alternate run by run, each run a fresh process; the fastest and the median wall clock
of each, and whether every kind gave the same trajectories, bit for bit.

    python3 benchmarks/bench_animate.py [--network DIR] [--repeats 3] [--input FEATURES.npy]
                                        [--workers | --workers-only] [--seconds 30]

``--network`` is the inversion network folder (default: the bundled one).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from artic_sim.resources import examples_dir  # noqa: E402

RUNS = {
    "no video": ["--no-video"],
    "no video, no plots": ["--no-video", "--no-plots"],
    "video 640x480": ["--size", "640x480", "--fps", "30"],
    "video 640x480, no AA": ["--size", "640x480", "--fps", "30", "--antialias", "0"],
    "video 640x480, 1 render process": ["--size", "640x480", "--fps", "30",
                                        "--render-processes", "1"],
}
# the runs' environment: bytecode caching as on any machine (a shell that sets
# PYTHONDONTWRITEBYTECODE would make every run recompile the package's modules)
RUN_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
TARGETS = {"no video": 5.0, "no video, no plots": 5.0, "video 640x480": 1.0,
           "video 640x480, no AA": 1.0, "video 640x480, 1 render process": 1.0}


# a run whose background workers are all of one kind (argv[1]; "default": as chosen)
_KIND_RUN = ("import sys; from artic_sim.run import workers; kind = sys.argv.pop(1); "
             "kind == 'default' or workers.DEFAULT_KINDS.update("
             "dict.fromkeys(workers.DEFAULT_KINDS, kind)); "
             "from artic_sim.cli.main import sim_animate; sys.exit(sim_animate(sys.argv[1:]))")
WORKER_KINDS = ("serial", "thread", "fork", "default")


def run_once(args_in: list, extra: list, model, work: Path, kind: str = "default") -> dict:
    out = work / f"run{len(list(work.iterdir()))}"
    cmd = [sys.executable, "-c", _KIND_RUN, kind, *args_in, "--out", str(out), "--quiet",
           *extra]
    if model is not None:
        cmd += ["--network", str(model)]
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=RUN_ENV)
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"sim-animate failed: {proc.stderr.strip()}")
    report = json.loads((out / "report.json").read_text())
    report["wall_clock_s"] = wall
    # CPU seconds of the run and its children (ffmpeg, llvmpipe threads): a figure that a
    # busy machine distorts less than the wall clock
    report["cpu_s"] = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    report["out"] = str(out)
    return report


def render_baseline(run_dir: Path, size=(640, 480), n_frames: int = 30) -> tuple[float, float]:
    """CPU seconds per video frame (all threads of this process, the llvmpipe rasteriser's
    included): (this renderer, stock pyrender PBR + depth read-back)."""
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.run.pipeline import panel_layout
    from artic_sim.render.renderer import Renderer, resample_qpos

    art = ArticulatorModel.load()
    q = np.load(run_dir / "trajectories.npz")["qpos_physics"]
    q = resample_qpos(art.mj_model, q, 200.0, 30.0)[:n_frames]
    pw, ph = panel_layout(size, 1, 2)
    out = []
    for fast in (True, False):
        with Renderer(art, pw, ph, fast_shading=fast) as r:
            r.render_frame(q[0])  # shaders compiled, buffers made
            t0 = time.process_time()
            for qk in q:
                r.render_frame(qk)
            out.append((time.process_time() - t0) / len(q))
    return out[0], out[1]


# the video job's pyrender import (artic_sim.run.video_job) against a plain one
PYRENDER_IMPORTS = {
    "pyrender, as the video job imports it": (
        "numpy", "mujoco", "from artic_sim.render.renderer import import_pyrender_without_scipy as f; f()"),
    "pyrender, plain import": ("numpy", "mujoco", "import pyrender"),
    "torch (inference before numpy_networks)": ("torch",),
}


def print_stages(rep: dict, speech_s: float) -> None:
    """A run's stage durations (and factors of real time) and its background work."""
    for stage, sec in rep["stage_s"].items():
        print(f"    {stage:<12}{sec:8.2f} s   {speech_s / max(sec, 1e-9):9.1f} x")
    for job, sec in rep.get("background_s", {}).items():
        print(f"    ({job}: {sec:.2f} s of work in a background worker)")


def machine_speed_s() -> float:
    """Seconds of a fixed single-thread CPU workload (pure Python and a small matmul): how
    fast the machine is at the moment. Printed at the start and the end of the run, so
    that figures from a machine slowed down by its neighbours can be told apart."""
    t0 = time.perf_counter()
    sum(i * i for i in range(2_000_000))
    a = np.random.default_rng(0).standard_normal((256, 256))
    for _ in range(30):
        a = np.tanh(a @ a * 0.01)
    return time.perf_counter() - t0


def import_cost(modules) -> tuple[float, float]:
    """(wall s, CPU s) of a fresh interpreter importing ``modules`` (minus a bare start)."""
    def timed(code):
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, env=RUN_ENV)
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        return (time.perf_counter() - t0,
                (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime))

    bare = timed("pass")
    full = timed("; ".join(m if " " in m else f"import {m}" for m in modules))
    return full[0] - bare[0], full[1] - bare[1]


def warm_run(args_in: list, model, work: Path, video: bool) -> dict:
    """Two runs in one process, the second measured: imports done, models loaded once more
    (the per-frame throughput a long input or a server would see)."""
    from artic_sim.run.pipeline import AnimateOptions, animate

    audio = args_in[2] if len(args_in) > 2 else None
    opt = AnimateOptions(model_dir=None if model is None else Path(model), audio_path=audio,
                         size=(640, 480), fps=30.0, progress=False, force=True, video=video)
    out = work / ("warm_video" if video else "warm_no_video")
    animate(args_in[0], out, opt)
    c0 = time.process_time()
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    rep = animate(args_in[0], out, opt).report
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    rep["cpu_s"] = time.process_time() - c0 + (ru1.ru_utime - ru0.ru_utime) + (
        ru1.ru_stime - ru0.ru_stime)
    return rep


def imported_by_a_run(args_in: list, work: Path) -> tuple:
    """The top-level modules a fresh ``sim-animate --no-video`` process imported (beyond a
    bare interpreter's), as ``sys.modules`` shows them at its end (CasADi, registered to be
    loaded on first use and never used on a cached run, is left out)."""
    code = ("import sys; before = set(sys.modules); from artic_sim.cli.main import sim_animate; "
            "rc = sim_animate(sys.argv[1:]); "
            "print(' '.join(sorted({m.split('.')[0] for m in set(sys.modules) - before "
            "if not m.startswith('_') and type(sys.modules[m]).__name__ != '_LazyModule'})))")
    proc = subprocess.run([sys.executable, "-c", code, *args_in, "--no-video", "--quiet",
                           "--out", str(work / "imports_run")], capture_output=True, text=True,
                          check=True, env=RUN_ENV)
    return tuple(proc.stdout.strip().splitlines()[-1].split())


def long_input(args_in: list, seconds: float, work: Path) -> tuple[list, float]:
    """(sim-animate arguments, seconds of speech) of the input's features (and its speech,
    where it has a wav) repeated back to back to at least ``seconds``."""
    from artic_sim.io.audio import read_audio, write_wav

    feats = np.load(args_in[0])
    copies = max(1, int(np.ceil(seconds * 200.0 / len(feats))))
    path = work / f"long_{copies}x_features.npy"
    np.save(path, np.concatenate([feats] * copies))
    out = [str(path)]
    if "--audio" in args_in:
        samples, rate = read_audio(args_in[args_in.index("--audio") + 1])
        out += ["--audio", str(write_wav(work / f"long_{copies}x.wav",
                                         np.tile(samples, copies), rate))]
    return out, copies * len(feats) / 200.0


def compare_workers(inputs: list, model, work: Path, repeats: int) -> None:
    """Cold runs with every background worker of one kind, the kinds alternating (see the
    module); per input and run, the fastest and median wall clock and CPU time per kind."""
    import statistics

    for args_in, speech_s in inputs:
        for name in ("no video", "video 640x480"):
            reps: dict = {k: [] for k in WORKER_KINDS}
            for r in range(repeats):
                order = WORKER_KINDS[r % len(WORKER_KINDS):] + WORKER_KINDS[:r % len(WORKER_KINDS)]
                for kind in order:
                    reps[kind].append(run_once(args_in, RUNS[name], model, work, kind))
            same = all(_same_trajectories(reps["serial"][0], rep)
                       for k in WORKER_KINDS for rep in reps[k])
            base = min(rep["wall_clock_s"] for rep in reps["serial"])
            print(f"\nworkers, {name}, {speech_s:.1f} s of speech, {repeats} runs each "
                  f"(trajectories identical across kinds: {'yes' if same else 'NO'}):")
            for kind in WORKER_KINDS:
                walls = [rep["wall_clock_s"] for rep in reps[kind]]
                cpus = [rep["cpu_s"] for rep in reps[kind]]
                print(f"    {kind:<8} wall fastest {min(walls):6.2f} s (serial - this "
                      f"{base - min(walls):+6.2f} s), median {statistics.median(walls):6.2f} s;"
                      f" CPU fastest {min(cpus):6.2f} s; "
                      + ", ".join(f"{k} {v:.2f} s" for k, v in
                                  min(reps[kind], key=lambda r: r["wall_clock_s"])[
                                      "stage_s"].items() if v >= 0.05))


# the frames of a run's physics trajectory drawn by VideoFrames in a fresh process, with
# its rendering helper of one kind (argv: run folder, kind or "none", frames)
_HELPER_RUN = """
import sys, time, numpy as np
from artic_sim.articulator.model import ArticulatorModel
from artic_sim.render.frames import VideoFrames, resample_qpos
run, kind, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
art = ArticulatorModel.load()
q = resample_qpos(art.mj_model, np.load(run + "/trajectories.npz")["qpos_physics"], 200.0, 30.0)
q = np.resize(q, (n, q.shape[1]))
with VideoFrames(art, None, None, 640, 480, processes=1 if kind == "none" else 2,
                 labels=["physics"], helper_kind=None if kind == "none" else kind) as frames:
    frames.warm_up()
    frames.set_rows({"physics": q})
    t0 = time.perf_counter()
    digest = sum(int(f[::7, ::7].sum()) for f in frames)
    print(time.perf_counter() - t0, digest)
"""


def helper_throughput(run_dir: Path, repeats: int, n_frames: int = 120) -> None:
    """Seconds to draw ``n_frames`` 640x480 video frames (two views, 4x MSAA) with no
    helper, a thread helper and a forked one, each a fresh process, alternating."""
    times: dict = {k: [] for k in ("none", "thread", "fork")}
    digests = set()
    for _ in range(repeats):
        for kind in times:
            out = subprocess.run([sys.executable, "-c", _HELPER_RUN, str(run_dir), kind,
                                  str(n_frames)], capture_output=True, text=True, check=True,
                                 env=RUN_ENV).stdout.split()
            times[kind].append(float(out[0]))
            digests.add(out[1])
    print(f"\nrendering helper, {n_frames} frames 640x480 (frames identical across kinds: "
          f"{'yes' if len(digests) == 1 else 'NO'}):")
    for kind, t in times.items():
        print(f"    {kind:<8} fastest {min(t):6.2f} s ({n_frames / min(t):5.1f} frames/s), "
              f"median {sorted(t)[len(t) // 2]:6.2f} s")


def _same_trajectories(a: dict, b: dict) -> bool:
    """Whether two runs wrote the same trajectories.npz arrays, bit for bit."""
    za, zb = (np.load(Path(r["out"]) / "trajectories.npz") for r in (a, b))
    return za.files == zb.files and all(np.array_equal(za[k], zb[k]) for k in za.files)


_FRAME_COST = """
import sys, time, numpy as np
from artic_sim.articulator.model import ArticulatorModel
from artic_sim.render import layout
from artic_sim.render.frames import VideoFrames, resample_qpos
run, anatomy, w, h, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
art = ArticulatorModel.load()
q = resample_qpos(art.mj_model, np.load(run + "/trajectories.npz")["qpos_physics"], 200.0, 30.0)
q = np.resize(q, (n, q.shape[1]))
init = layout.Panels.__init__
layout.Panels.__init__ = lambda self, m, lay, msaa_samples=4, anatomy_=None: init(
    self, m, lay, msaa_samples, anatomy=anatomy)
with VideoFrames(art, None, None, w, h, labels=["physics"], fps=30.0,
                 audio_path=sys.argv[6]) as frames:
    frames.warm_up()
    frames.set_rows({"physics": q})
    t0, c0 = time.perf_counter(), time.process_time()
    for f in frames:
        pass
    print(time.process_time() - c0, time.perf_counter() - t0)
"""


def frame_cost(run_dir: Path, audio: str, n_frames: int = 90) -> None:
    """CPU and wall seconds per video frame of the video's own layout (one renderer
    process, all its threads, the strip included; no encoding), the model's own shapes
    against VocalTractLab's anatomy, at 640x480 and the default 960x480: the figure
    that a busy machine distorts least."""
    print(f"\nvideo frames, {n_frames} of the example's physics trajectory, one process:")
    for w, h in ((640, 480), (960, 480)):
        for anatomy in ("shapes", "vtl"):
            cpu, wall = (float(v) for v in subprocess.run(
                [sys.executable, "-c", _FRAME_COST, str(run_dir), anatomy, str(w), str(h),
                 str(n_frames), audio], capture_output=True, text=True, check=True,
                env=RUN_ENV).stdout.split()[-2:])
            print(f"    {w}x{h} {anatomy:<7} {cpu / n_frames * 1e3:6.1f} ms CPU per frame "
                  f"({n_frames / cpu / 30:.2f} x real time at 30 fps per CPU-second), "
                  f"{wall / n_frames * 1e3:6.1f} ms wall")


def long_video(args_in: list, seconds: float, model, work: Path, repeats: int) -> None:
    """Cold ``sim-animate`` runs with video on a long input (the input and its speech
    repeated): 640x480 (target >= 1 x real time) and the default size, fastest of
    ``repeats``; the rendering stage's own real-time factor too."""
    long_args, long_s = long_input(args_in, seconds, work)
    run_once(args_in, RUNS["video 640x480"], model, work)  # caches filled
    for name, extra in (("video 640x480", RUNS["video 640x480"]),
                        ("video, default size (960x480)", ["--fps", "30"])):
        rep = min((run_once(long_args, extra, model, work) for _ in range(repeats)),
                  key=lambda r: r["wall_clock_s"])
        render_s = rep["stage_s"].get("rendering", float("nan"))
        print(f"\n{name}, {long_s:.1f} s of speech: {long_s / rep['wall_clock_s']:.2f} x real "
              f"time (wall clock {rep['wall_clock_s']:.2f} s, CPU {rep['cpu_s']:.2f} s); "
              f"rendering stage {render_s:.2f} s = {long_s / render_s:.2f} x")
        print_stages(rep, long_s)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--network", help="inversion network folder (default: bundled)")
    ap.add_argument("--input", help="features .npy (default: the bundled example)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="cold runs per variant; the fastest is reported (as timeit does)")
    ap.add_argument("--long-copies", type=int, default=15,
                    help="also time cold runs on the input repeated this many times back to back "
                         "(a long utterance: the fixed start-up costs amortised); 0 skips them")
    ap.add_argument("--workers", action="store_true",
                    help="also compare the kinds of background worker (serial, thread, fork)")
    ap.add_argument("--workers-only", action="store_true",
                    help="only compare the kinds of background worker")
    ap.add_argument("--seconds", type=float, default=30.0,
                    help="the long input of the workers' comparison: at least this much speech")
    ap.add_argument("--frame-cost", action="store_true",
                    help="only: CPU time per video frame (the layout, shapes vs VocalTractLab's "
                         "anatomy, 640x480 and 960x480)")
    ap.add_argument("--video-seconds", type=float, default=0.0, metavar="S",
                    help="only time cold video runs (640x480 and the default size) on the input "
                         "and its speech repeated to at least S seconds (the 60-s figure)")
    args = ap.parse_args()
    ex = examples_dir()
    if args.input:
        args_in = [args.input]
    else:
        args_in = [str(ex / "example_features.npy"), "--audio", str(ex / "example.wav")]
    n = len(np.load(args_in[0]))
    speech_s = n / 200.0
    print(f"input: {args_in[0]} ({n} frames, {speech_s:.2f} s of speech); "
          f"{os.cpu_count()} CPUs visible; machine speed probe {machine_speed_s():.3f} s "
          f"(a fixed single-thread workload; lower is faster)")
    work = Path(tempfile.mkdtemp(prefix="bench_animate_"))
    try:
        if args.frame_cost:
            run = run_once(args_in, RUNS["no video"], args.network, work)
            frame_cost(Path(run["out"]), str(ex / "example.wav"))
            return 0
        if args.video_seconds > 0:
            long_video(args_in, args.video_seconds, args.network, work, args.repeats)
            return 0
        if args.workers or args.workers_only:
            for extra in (RUNS["no video"], RUNS["video 640x480"]):  # caches filled
                run_once(args_in, extra, args.network, work)
            helper_throughput(Path(run_once(args_in, RUNS["no video"], args.network,
                                            work)["out"]), args.repeats)
            compare_workers([(args_in, speech_s), long_input(args_in, args.seconds, work)],
                            args.network, work, args.repeats)
            print(f"\nmachine speed probe at the end: {machine_speed_s():.3f} s")
            if args.workers_only:
                return 0
        # untimed first runs: Python's bytecode and the fit's compiled C cached on disk, as
        # after any first run on a machine (the compile takes ~20 s once per machine)
        for extra in (RUNS["no video"], RUNS["video 640x480"]):
            run_once(args_in, extra, args.network, work)
        best = {}
        for name, extra in RUNS.items():
            reps = [run_once(args_in, extra, args.network, work) for _ in range(args.repeats)]
            best[name] = min(reps, key=lambda r: r["wall_clock_s"])
        for name, rep in best.items():
            wall_rtf = speech_s / rep["wall_clock_s"]
            comp_rtf = speech_s / rep["compute_s"]
            print(f"\n{name}: {wall_rtf:.2f} x real time (wall clock {rep['wall_clock_s']:.2f} s;"
                  f" stages {rep['compute_s']:.2f} s = {comp_rtf:.2f} x); target >= "
                  f"{TARGETS[name]:g} x -> ratio to target {wall_rtf / TARGETS[name]:.2f}; "
                  f"CPU time {rep['cpu_s']:.2f} s = {speech_s / rep['cpu_s']:.2f} x real time)")
            print_stages(rep, speech_s)
        print("\nimports (a fresh interpreter each; a fixed cost of every cold run above):")
        main_modules = imported_by_a_run(args_in, work)
        imp_wall, imp_cpu = import_cost(main_modules)
        print(f"    {'a no-video run, main process':<42}{imp_wall:6.2f} s wall {imp_cpu:6.2f} s CPU  "
              f"({', '.join(main_modules)})")
        for what, modules in PYRENDER_IMPORTS.items():
            imp_wall, imp_cpu = import_cost(modules)
            print(f"    {what:<42}{imp_wall:6.2f} s wall {imp_cpu:6.2f} s CPU")
        for video in (False, True):
            name = "video 640x480" if video else "no video"
            rep = warm_run(args_in, args.network, work, video)
            rtf = speech_s / rep["compute_s"]
            print(f"\nwarm {name} (second run in one process): {rtf:.2f} x real time "
                  f"({rep['compute_s']:.2f} s; target >= {TARGETS[name]:g} x -> ratio "
                  f"{rtf / TARGETS[name]:.2f}; CPU time {rep['cpu_s']:.2f} s = "
                  f"{speech_s / rep['cpu_s']:.2f} x real time)")
            print_stages(rep, speech_s)
        if args.long_copies > 1:
            long_in = work / "long_features.npy"
            np.save(long_in, np.concatenate([np.load(args_in[0])] * args.long_copies))
            long_s = speech_s * args.long_copies
            print(f"\nlong input: the features {args.long_copies} times back to back ({long_s:.1f} s of "
                  f"speech, no audio), cold process; the targets are stated for the example above")
            for name in ("no video", "video 640x480"):
                rep = run_once([str(long_in)], RUNS[name], args.network, work)
                wall_rtf = long_s / rep["wall_clock_s"]
                print(f"    {name:<16}{wall_rtf:6.2f} x real time (wall clock {rep['wall_clock_s']:.2f} s; "
                      f"CPU time {rep['cpu_s']:.2f} s); "
                      + ", ".join(f"{k} {v:.2f} s" for k, v in rep["stage_s"].items() if v >= 0.05))
        ours, stock = render_baseline(Path(best["no video"]["out"]))
        print(f"\nmachine speed probe at the end: {machine_speed_s():.3f} s")
        print(f"\nrendering 640x480 (two 320x480 views, 4x MSAA), CPU time per frame: "
              f"{ours * 1e3:.1f} ms vs stock pyrender shading {stock * 1e3:.1f} ms: "
              f"{stock / ours:.2f} x less; {1 / ours:.1f} frames per CPU second = "
              f"{1 / ours / 30:.2f} x real time at 30 fps")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

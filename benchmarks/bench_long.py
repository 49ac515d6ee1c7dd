"""Long input: wall time, real-time factor and peak memory of ``sim-animate`` on 1-, 10- and
60-minute recordings, in blocks (the default, 30 s) against the whole input at once.

The inputs are made by concatenating the speech of a corpus folder (``corpora/*/wav``,
VocalTractLab utterances, when one is there) or else the bundled example, back to back, as
16 kHz PCM16 WAVs under ``--work`` (default /tmp/artic_long; never in the repository). Each
run is a fresh ``sim-animate`` process started under ``nice -n 15`` by a small launcher
that reports ``resource.getrusage(RUSAGE_CHILDREN)`` after it ends: the peak resident
set of the largest process of the run (the main one, or the video worker, its rendering
helper, ffmpeg). This script also samples the whole process tree's resident memory every
0.2 s ("tree peak": every process of the run together) and each process's own ("sampled
peaks": MB, depth below the launcher (1: sim-animate, 2: its workers, 3: the video worker's
helper and ffmpeg), command), to tell which process sets the peak. Runs:

    blocks, no video      --no-video                          target >= 5 x real time (10 min,
                                                              2 cores), peak <= 1 GB
    whole, no video       --no-video --block-seconds 0        the unchunked path (skipped above
                                                              ``--whole-max`` minutes: it needs
                                                              about 5 MB per second of speech)
    blocks, video         --size 640x480 [--fps F]            target >= 1 x real time (at the
                                                              default 30 fps; a lower
                                                              ``--video-fps`` measures the
                                                              memory of a long video cheaply)
    whole, video          --size 640x480 --block-seconds 0    (up to ``--whole-video-max``)

The load average is printed before every run (the machine may be shared: the figures are
only comparable within one invocation).

    python3 benchmarks/bench_long.py [--minutes 1 10 60] [--video-minutes 1 10]
        [--whole-max 10] [--whole-video-max 1] [--work /tmp/artic_long] [--json FILE]
        [--network DIR] [--articulator XML] [--block-seconds 30] [--video-fps 30]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAUNCHER = (
    "import json, resource, subprocess, sys, time\n"
    "t0 = time.perf_counter()\n"
    "rc = subprocess.run(sys.argv[1:]).returncode\n"
    "wall = time.perf_counter() - t0\n"
    "r = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
    "print('LAUNCHER ' + json.dumps({'rc': rc, 'wall_s': wall, 'max_rss_mb': r.ru_maxrss / 1024,"
    " 'cpu_s': r.ru_utime + r.ru_stime}))\n"
)


def make_input(minutes: float, work: Path) -> Path:
    """A ``minutes`` long 16 kHz PCM16 WAV of corpus (or example) speech, back to back."""
    import numpy as np
    import soundfile as sf

    from artic_sim.io.audio import read_audio, resample
    from artic_sim.resources import examples_dir

    path = work / f"speech_{minutes:g}min.wav"
    if path.is_file():
        return path
    sources = sorted(ROOT.glob("corpora/*/wav/*.wav")) or [examples_dir() / "example.wav"]
    need, done, i = int(minutes * 60 * 16000), 0, 0
    tmp = path.with_suffix(".tmp.wav")
    with sf.SoundFile(tmp, "w", 16000, 1, "PCM_16") as out:
        while done < need:
            x, rate = read_audio(sources[i % len(sources)])
            if rate != 16000:
                x = resample(x, rate, 16000)
            x = x[: need - done]
            out.write(np.clip(x, -1.0, 1.0))
            done += len(x)
            i += 1
    os.replace(tmp, path)
    return path


def _tree_rss_mb(root_pid: int) -> dict:
    """{pid: (resident MB, depth below ``root_pid``, the command's first words)} of
    ``root_pid`` and all its descendants, from /proc."""
    children: dict = {}
    rss: dict = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            children.setdefault(int(fields[1]), []).append(int(d))
            rss[int(d)] = int(fields[21]) * os.sysconf("SC_PAGE_SIZE") / 2**20
        except (OSError, IndexError, ValueError):
            continue
    out, todo = {}, [(root_pid, 0)]
    while todo:
        p, depth = todo.pop()
        if p in rss:
            out[p] = (rss[p], depth, _command(p))
        todo += [(c, depth + 1) for c in children.get(p, [])]
    return out


def _command(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            words = [w.decode(errors="replace") for w in fh.read().split(b"\0") if w]
    except OSError:
        return "?"
    return " ".join(Path(words[0]).name if i == 0 else w for i, w in enumerate(words[:2]))


def run_one(in_path: Path, out: Path, extra: list, args) -> dict:
    """One sim-animate run in a fresh process (see the module): its figures."""
    cmd = [sys.executable, "-c", LAUNCHER, "nice", "-n", "15", str(ROOT / ".venv/bin/sim-animate")
           if (ROOT / ".venv/bin/sim-animate").exists() else "sim-animate", str(in_path),
           "--out", str(out), "--force", "--quiet", *extra]
    if args.network:
        cmd += ["--network", args.network]
    if args.articulator:
        cmd += ["--articulator", args.articulator]
    load = os.getloadavg()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peak = [0.0]
    each: dict = {}  # pid -> [peak MB, depth, command]: which process peaks where
    stop = threading.Event()

    def sample():
        while not stop.wait(0.2):
            tree = _tree_rss_mb(proc.pid)
            peak[0] = max(peak[0], sum(v[0] for v in tree.values()))
            for pid, (mb, depth, cmd) in tree.items():
                if mb > each.get(pid, [0.0])[0]:
                    each[pid] = [mb, depth, cmd]

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    stdout, stderr = proc.communicate()
    stop.set()
    sampler.join()
    line = [ln for ln in stdout.splitlines() if ln.startswith("LAUNCHER ")]
    fig = json.loads(line[-1][len("LAUNCHER "):]) if line else {"rc": proc.returncode}
    fig.update(tree_peak_mb=peak[0], load=load, command=" ".join(cmd[3:]),
               process_peaks_mb=sorted(([round(v[0], 1), v[1], v[2]] for v in each.values()),
                                       reverse=True)[:6])
    if fig.get("rc") != 0:
        fig["error"] = stderr.strip().splitlines()[-1:] if stderr.strip() else ["(no message)"]
        return fig
    report = json.loads((out / "report.json").read_text())
    fig.update(duration_s=report["duration_s"], compute_s=report["compute_s"],
               rtf=report["duration_s"] / fig["wall_s"], stage_s=report["stage_s"])
    return fig


def _line(name: str, minutes: float, f: dict) -> str:
    if "error" in f or f.get("rc"):
        return f"{name:<18}{minutes:>5g} min   FAILED: {f.get('error')}"
    return (f"{name:<18}{minutes:>5g} min  wall {f['wall_s']:8.1f} s  {f['rtf']:5.2f} x real time"
            f"  peak {f['max_rss_mb']:7.0f} MB (tree {f['tree_peak_mb']:6.0f} MB)"
            f"  cpu {f['cpu_s']:7.1f} s  load {f['load'][0]:.2f}\n{'':<18}  sampled peaks (MB, depth, "
            f"process): {'; '.join(f'{mb:.0f} {d} {c}' for mb, d, c in f['process_peaks_mb'][:4])}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, nargs="+", default=[1, 10, 60])
    p.add_argument("--video-minutes", type=float, nargs="*", default=[1, 10])
    p.add_argument("--whole-max", type=float, default=10,
                   help="run the whole-input (unchunked) path up to this many minutes")
    p.add_argument("--whole-video-max", type=float, default=1)
    p.add_argument("--work", type=Path, default=Path("/tmp/artic_long"))
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--network", default=None)
    p.add_argument("--articulator", default=None)
    p.add_argument("--block-seconds", type=float, default=30.0)
    p.add_argument("--video-fps", type=float, default=None,
                   help="the videos' frame rate (default: sim-animate's, 30)")
    args = p.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    print(f"cpus: {os.cpu_count()}")
    results = []
    block = ["--block-seconds", f"{args.block_seconds:g}"]
    video = ["--size", "640x480"] + ([] if args.video_fps is None else ["--fps", f"{args.video_fps:g}"])
    for minutes in args.minutes:
        wav = make_input(minutes, args.work)
        plan = [("blocks, no video", ["--no-video", *block])]
        if minutes in args.video_minutes:
            plan.append(("blocks, video", [*video, *block]))
        if minutes <= args.whole_max:
            plan.append(("whole, no video", ["--no-video", "--block-seconds", "0"]))
        if minutes in args.video_minutes and minutes <= args.whole_video_max:
            plan.append(("whole, video", [*video, "--block-seconds", "0"]))
        figs = {}
        for name, extra in plan:
            out = args.work / f"out_{minutes:g}min_{name.replace(', ', '_').replace(' ', '')}"
            figs[name] = f = run_one(wav, out, extra, args)
            print(_line(name, minutes, f), flush=True)
            results.append({"minutes": minutes, "run": name, **f})
            if args.json:  # after every run: a long invocation cut short keeps its figures
                args.json.write_text(json.dumps(results, indent=1) + "\n")
        for kind in ("no video", "video"):
            a, b = figs.get(f"blocks, {kind}"), figs.get(f"whole, {kind}")
            if a and b and "rtf" in a and "rtf" in b:
                print(f"{'':<18}{minutes:>5g} min  {kind}: blocks / whole: speed "
                      f"{a['rtf'] / b['rtf']:.2f} x, peak memory {a['max_rss_mb'] / b['max_rss_mb']:.2f} x")
        skipped = [k for k in ("whole, no video", "whole, video") if k not in figs]
        if skipped:
            print(f"{'':<18}{minutes:>5g} min  not run: {', '.join(skipped)} (the whole-input path "
                  f"above --whole-max / --whole-video-max minutes: memory grows about 5 MB per "
                  f"second of speech, and the run time)")
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())

"""The speech strip of a long recording alone: its peak memory and time in a fresh process.

``sim-animate``'s video worker and its rendering helper each build the strip of the whole
recording (``artic_sim.render.strip.speech_strip``) and draw the part of it every frame
shows. This builds it for the strip box of a 640x480 video (the layout's, 640 x 96) and
draws it at every ``--step`` seconds (default 1 s; every frame at 30 fps: 1/30), then
prints the process's peak resident memory before and after and the times (wall and CPU):

    python3 benchmarks/bench_strip.py /tmp/artic_long/speech_10min.wav [--step 0.0333]

(the inputs of ``bench_long.py``).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("audio", type=Path)
    p.add_argument("--step", type=float, default=1.0, help="seconds between the strips drawn")
    args = p.parse_args(argv)
    import soundfile as sf

    from artic_sim.render.layout import frame_layout
    from artic_sim.render.strip import speech_strip
    from artic_sim.run.pipeline import panel_layout

    duration_s = sf.info(str(args.audio)).duration
    pw, ph = panel_layout((640, 480), 1, 2)
    box = frame_layout(2 * pw, ph, ("midsagittal", "three_quarter"), ("physics",), strip=True).strip
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0, c0 = time.perf_counter(), time.process_time()
    strip = speech_strip(args.audio, duration_s, box.w, box.h)
    t1, c1 = time.perf_counter(), time.process_time()
    n = int(duration_s / args.step) + 1
    for k in range(n):
        strip.at(k * args.step)
    t2, c2 = time.perf_counter(), time.process_time()
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{args.audio.name}: {duration_s:.0f} s, strip {box.w}x{box.h}: peak {before:.0f} MB "
          f"before, {after:.0f} MB after; built in {t1 - t0:.1f} s ({c1 - c0:.1f} s CPU), {n} "
          f"strips drawn in {t2 - t1:.1f} s ({1000 * (c2 - c1) / n:.2f} ms CPU each)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())

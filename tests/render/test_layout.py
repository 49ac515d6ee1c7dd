"""The video's layout (artic_sim.render.layout) and its speech strip (artic_sim.render.strip)."""

import numpy as np
import pytest

from artic_sim.errors import RenderError
from artic_sim.render.layout import CUTAWAY_WEIGHT, Box, frame_layout
from artic_sim.render.strip import CURSOR_RGB, SpeechStrip


def _cover(layout):
    cover = np.zeros((layout.height, layout.width), int)
    boxes = list(layout.panels.values()) + ([layout.strip] if layout.strip else [])
    for b in boxes:
        cover[b.y:b.y + b.h, b.x:b.x + b.w] += 1
    return cover


def test_layout_tiles_the_frame_with_a_large_cutaway_and_the_strip_below():
    lay = frame_layout(960, 480, ("midsagittal", "three_quarter"), ("physics",), strip=True)
    cover = _cover(lay)
    assert cover.max() == 1 and cover.min() == 1  # no overlap, nothing left over
    cut, face = lay.panels[(0, 0)], lay.panels[(0, 1)]
    assert cut.w / face.w == pytest.approx(CUTAWAY_WEIGHT, rel=0.02)
    assert lay.strip.y == cut.h and lay.strip.w == 960 and 80 <= lay.strip.h <= 110
    both = frame_layout(960, 720, ("midsagittal", "three_quarter"), ("physics", "analytic"),
                        strip=True)
    assert both.panels[(1, 0)].y == both.panels[(0, 0)].h  # the rows stacked, side by side
    assert _cover(both).max() == 1
    plain = frame_layout(640, 480, ("front",), ("qpos",), strip=False)
    assert plain.strip is None and plain.panels[(0, 0)] == Box(0, 0, 640, 480)
    with pytest.raises(RenderError):
        frame_layout(40, 30, ("midsagittal", "three_quarter"), ("a", "b"), strip=True)


def _cursor_cols(img):
    return np.flatnonzero(np.all(img[-1] == CURSOR_RGB, axis=1))


def test_strip_cursor_moves_and_a_tone_lights_its_frequency_row():
    rate = 16000
    t = np.arange(2 * rate) / rate
    tone = 0.5 * np.sin(2 * np.pi * 2000.0 * t)  # 2 kHz: a quarter of 0-8 kHz
    s = SpeechStrip(tone, rate, 2.0, 400, 100)
    a, b = s.at(0.5), s.at(1.5)
    assert abs(_cursor_cols(a).mean() - 100) <= 1.5 and abs(_cursor_cols(b).mean() - 300) <= 1.5
    spec = s.at(0.0)[31:, 50:350].astype(float).sum(axis=(1, 2))  # below the waveform
    row = int(np.argmax(spec))
    expect = (1 - 2000.0 / 8000.0) * (100 - 30)  # rows from the spectrogram's top
    assert abs(row - expect) <= 2, (row, expect)
    long = SpeechStrip(np.tile(tone, 5), rate, 10.0, 400, 100)  # longer than the window
    assert long.scrolls and np.all(_cursor_cols(long.at(2.0)) == _cursor_cols(long.at(7.0)))
    assert not np.array_equal(long.at(0.5)[:30], long.at(9.0)[:30])  # it scrolled


@pytest.mark.gl
def test_scale_bar_is_one_centimetre_in_the_midsagittal_plane():
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.render.layout import BAR_RGB, Panels

    art = ArticulatorModel.load()
    lay = frame_layout(320, 160, ("midsagittal", "three_quarter"), ("physics",), strip=False)
    panels = Panels(art, lay, msaa_samples=0)
    try:
        frame = panels.draw([art.home_qpos], None)
        r, k = panels._renderer_of(0)
        cam = r.cameras[k]
        f_px = 0.5 * r.height / np.tan(cam.yfov_rad / 2)
        expect = f_px * 0.01 / abs(cam.pose[1, 3])  # pinhole: the plane y = 0 at distance
        assert panels.bar_px[0] == pytest.approx(expect, rel=1e-6)
        cut = frame[:, :lay.panels[(0, 0)].w]
        bar = np.all(cut == BAR_RGB, axis=2)
        longest = max(np.ptp(np.flatnonzero(row)) + 1 if row.any() else 0 for row in bar)
        assert abs(longest - expect) <= 1.5
    finally:
        panels.close()

"""Tongue coils by arc length from the apex (artic_sim/corpora/coil_placement.py): the
geometry against hand-computed references, and on VocalTractLab against its own EMA export."""

from __future__ import annotations

import numpy as np
import pytest

from artic_sim.corpora import coil_placement as cp
from artic_sim.errors import DataError


def test_rest_arc_is_measured_from_the_apex_along_the_dorsum():
    r = 3.0
    theta = np.linspace(np.pi, 0.0, 31)  # root at the back, over the top, to the apex
    under = np.linspace(0.0, -np.pi / 3, 11)[1:]
    pts = r * np.stack([np.cos(np.r_[theta, under]), np.sin(np.r_[theta, under])], axis=1)
    arc, apex = cp.rest_arc_from_apex(pts)
    assert apex == 30
    chord = 2 * r * np.sin(np.pi / 30 / 2)  # the polyline's segment on the top
    np.testing.assert_allclose(arc[:31], chord * np.arange(30, -1, -1), rtol=1e-12)
    assert np.all(arc[31:] < 0)


def test_the_apex_is_where_the_dorsum_stops_moving_forward():
    # JD3's rest tongue comes forward over the top, then x falls and rises again underneath
    rows = np.array([[-2.0, -1.0], [-1.0, 0.3], [1.0, 0.3], [3.7, -1.0], [3.7, -1.2], [3.3, -1.6], [3.8, -2.5]])
    arc, apex = cp.rest_arc_from_apex(rows)
    assert apex == 4 and arc[4] == 0.0 and arc[5] < 0 and arc[3] == pytest.approx(0.2)


def test_points_at_arc_interpolates_between_material_rows():
    rows = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]], [[0.0, 1.0], [2.0, 1.0], [2.0, 5.0]]])  # (T=2, R=3)
    arc = np.array([3.0, 2.0, 0.0])  # root -> apex: decreasing
    got = cp.points_at_arc(rows, arc, np.array([0.0, 1.0, 2.5, 3.0]))
    want = np.array([[[1.0, 2.0], [1.0, 1.0], [0.5, 0.0], [0.0, 0.0]],
                     [[2.0, 5.0], [2.0, 3.0], [1.0, 1.0], [0.0, 1.0]]])
    np.testing.assert_allclose(got, want, atol=1e-12)
    with pytest.raises(DataError, match="outside the tongue rows"):
        cp.points_at_arc(rows, arc, np.array([3.5]))
    with pytest.raises(ValueError, match="monotonic"):
        cp.points_at_arc(rows, np.array([3.0, 3.0, 0.0]), np.array([1.0]))
    with pytest.raises(ValueError, match="rows must be"):
        cp.points_at_arc(rows[:, :2], arc, np.array([1.0]))


def test_placements_stay_in_the_lab_ranges_and_follow_the_seed():
    draws = np.array([cp.sample_arc_cm(np.random.default_rng([5, i, cp.PLACEMENT_STREAM])) for i in range(2000)])
    tip, steps = draws[:, 0], np.diff(draws, axis=1)
    assert tip.min() >= 0.8 and tip.max() <= 1.2 and steps.min() >= 1.5 and steps.max() <= 2.5
    assert tip.max() - tip.min() > 0.35 and steps.max() - steps.min() > 0.9  # the whole ranges are used
    assert draws[:, 2].max() <= cp.MAX_ARC_CM
    again = cp.sample_arc_cm(np.random.default_rng([5, 7, cp.PLACEMENT_STREAM]))
    np.testing.assert_array_equal(again, draws[7])


def test_dorsal_rows_bracket_every_placement():
    arc = np.linspace(10.0, -1.0, 23)  # 0.5 cm apart, the apex at index 20
    keep = cp.dorsal_rows(arc)
    assert keep[-1] == 20 and arc[keep[0]] > cp.MAX_ARC_CM >= arc[keep[1]]


# ------------------------------------------------------------------ on VocalTractLab (JD3)


@pytest.fixture(scope="module")
def jd3_utterance():
    pytest.importorskip("vocaltractlab_cython")
    from artic_sim.corpora import vtl

    vtl.use_speaker(None)
    return vtl.synthesise([("", 0.1), ("d", 0.08), ("a", 0.12), ("k", 0.08), ("i:", 0.12), ("", 0.1)])


@pytest.mark.slow
def test_vtl_vertex_coils_are_where_the_arc_lengths_say(jd3_utterance):
    """At the rest arc length of TONGUE row 30 (VTL's tip vertex 335) the placement gives
    VTL's own exported tip coil (< 0.05 mm every frame); rows 20 and 10 (its T2 and T3) lie
    4-5 and 7.5-8.5 cm from the apex, far behind a lab's coils."""
    from artic_sim.corpora import vtl

    u = jd3_utterance
    arc, apex = cp.rest_arc_from_apex(vtl.rest_tongue_rows())
    assert apex == 33 and 0.8 < arc[30] < 1.0 and 4.0 < arc[20] < 5.0 and 7.5 < arc[10] < 8.5
    placed, rows, row_arc = vtl.lab_placed_coils(u.coils_cm, u.tract_states, [arc[30], arc[20], 5.0])
    err_mm = 10 * np.abs(placed[:, 3:5, :2] - u.coils_cm[:, 3:5, :2]).max()
    assert err_mm < 0.05
    assert rows.dtype == np.float32 and rows.shape[1] == len(row_arc) and row_arc[-1] == 0.0


@pytest.mark.slow
def test_vtl_placed_coils_are_on_the_surface_and_in_order(jd3_utterance):
    from artic_sim.corpora import vtl

    u = jd3_utterance
    placed, _, _ = vtl.lab_placed_coils(u.coils_cm, u.tract_states, cp.NOMINAL_ARC_CM)
    t1, t2, t3 = placed[:, 3, :2], placed[:, 4, :2], placed[:, 5, :2]
    assert np.all(t1[:, 0] > t2[:, 0]) and np.all(t2[:, 0] > t3[:, 0])
    gap = np.linalg.norm(t1 - t2, axis=1)
    assert 1.5 < gap.min() and gap.max() < 2.1  # 2 cm of surface, a chord a little shorter
    behind_ul = placed[:, 0, 0] - t3[:, 0]
    assert 5.0 < behind_ul.mean() < 6.0  # real corpora: 5.3-5.8 cm behind the upper lip


@pytest.mark.slow
def test_placed_shape_coils_read_each_shape_once(monkeypatch):
    """vtl_multi.shape_coils with placed coils reads each shape's TONGUE surface once (the
    coils and the tongue rows from one read) and gives what coils_by_lookup and tongue_rows,
    read apart, give."""
    pytest.importorskip("vocaltractlab_cython")
    from artic_sim.corpora import vtl, vtl_multi

    vtl.use_speaker(None)
    lib, names = vtl._vtl(), ["a", "i", "u"]
    states = np.array([np.asarray(lib.get_shape(n, "tract"), dtype=np.float64) for n in names])
    arc, _ = cp.rest_arc_from_apex(vtl.rest_tongue_rows())
    apart = vtl.place_tongue_coils(vtl.coils_by_lookup(states), vtl.tongue_rows(states), arc, cp.NOMINAL_ARC_CM)
    read, surface_vertices = [], lib.get_surface_vertices
    monkeypatch.setattr(lib, "get_surface_vertices", lambda s, k: read.append(k) or surface_vertices(s, k))
    placed = vtl_multi.shape_coils(names, cp.NOMINAL_ARC_CM)
    assert read.count(vtl.TONGUE) == len(names)
    np.testing.assert_array_equal(placed, apart)

"""VocalTractLab (``vocaltractlab-cython``, VTL 2.4, speaker JD3): one script -> audio and
six virtual EMA coils.

Pipeline for one utterance (a list of German-SAMPA segments, see ``vtl_script``):

1. segments -> gestural score (``vtlSegmentSequenceToGesturalScore``);
2. gestural score -> tract and glottis states (every 110 samples at 44.1 kHz, about
   400.9 Hz) -> audio at 44.1 kHz from every second state (``vtlSynthBlock`` with states
   220 samples = 4.99 ms apart), resampled to 16 kHz;
3. gestural score -> coils at exactly 200 Hz (frame k at t = k * 5 ms).

Coils (VTL's predefined EMA vertices, design.md): T3 = tongue back, TONGUE (16) vertex 115;
T2 = tongue middle, TONGUE vertex 225; T1 = tongue tip, TONGUE vertex 335; UL = UPPER_LIP
(4) vertex 89; LL = LOWER_LIP (5) vertex 89; LI = the front-most midsagittal vertex of
LOWER_TEETH (1), vertex 122 for JD3 (:func:`lower_incisor_vertex` finds it).

VTL's axes: x anterior (lips at x ~ +7 cm, tongue back at ~ -2 cm), y superior, z lateral
(0 in the midsagittal plane), all in cm. So EMA x = VTL x and EMA y = VTL y, no sign flip
and no offset (the EMA origin here is VTL's, not the upper incisor); VTL z is dropped.

How the coils are read cheaply
------------------------------
The naive way reads four surfaces with ``get_surface_vertices`` per 200 Hz frame: each
call rebuilds the whole 3-D tract (about 12 ms here, more under load), so about 50 ms
per frame, about 10 s of compute per second of speech (:func:`coils_by_lookup`, kept as
the reference).
Instead:

* the five soft-tissue coils come from VTL's own EMA export, ``vtlGesturalScoreToEma``
  (in ``libVocalTractLabApi.so`` but not wrapped by the Cython module; called through
  ``ctypes`` on the same, already initialised library). It evaluates the gestural score
  at exactly t = k * 5 ms and builds the tract once per frame for all points (about
  6 ms per frame). Its TB/TM/TT/UL/LL points are the vertices above: identical to
  ``get_surface_vertices`` to float32 precision (< 1e-5 mm) at t = 0.
* the lower incisor is not among the exported points, but LOWER_TEETH moves as one rigid
  body with the exported JAW point (a vertex of the same jaw): it rotates by the jaw
  angle JA (degrees, tract parameter 3) about the jaw. So LI(t) = JAW(t) + R(JA(t) -
  JA(0)) (LI(0) - JAW(0)), with one ``get_surface_vertices`` look-up at t = 0 and JA(t)
  interpolated linearly from the 400.9 Hz tract states of the gestural score.

Error this costs, against full-rate look-ups (``benchmarks/bench_corpus.py`` measures it
every run; tests/test_vtl.py checks it): the exported coils differ from look-ups on the
tract states only by the look-ups' own linear interpolation of the 2.5 ms tract states;
LI from the rigid rotation differs by under 0.006 mm. Measured on a 1.08 s utterance
(bench_corpus.py, seed 3), max over all 214 frames: UL 0.008, LL 0.007, LI 0.006,
T1 0.013, T2 0.015, T3 0.029 mm, well under the 0.1 mm budget (the rigid-jaw model alone:
0.002 mm on another utterance).

Audio shortcut: ``vtlGesturalScoreToAudio`` rebuilds the tract geometry for every state
(every 110 samples), about 70 % of its time. Synthesising from every second state
(``vtlSynthBlock`` with 220-sample steps, VTL interpolating linearly in between) costs
about 40 % less; the acoustic features of the two audios differ by 0.006 rad mean
absolute LSF difference and 0.03 in log gain (bench_corpus.py).

Compute (bench_corpus.py, CPU time, same run, a 1.08 s utterance): naive 12-15 s of
compute per second of speech, ours about 4 s (3-3.9 x less): about 1.6 s per second
for the audio, 1.2 s for the coils, plus the gestural score (0 to 0.4 s per consonant).
"""

from __future__ import annotations

import ctypes
import functools
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from artic_sim.conventions import AUDIO_RATE_HZ, COILS, FRAME_SHIFT_S
from artic_sim.corpora.coil_placement import dorsal_rows, points_at_arc, rest_arc_from_apex
from artic_sim.corpora.vtl_script import Segment, write_segment_file
from artic_sim.errors import DataError

VTL_AUDIO_RATE_HZ = 44100
SAMPLES_PER_STATE = 110  # VTL tract states every 110 audio samples (~400.9 Hz)
AUDIO_STATE_STEP = 2  # synthesise from every 2nd state: 220 samples (4.99 ms) apart

UPPER_LIP, LOWER_LIP, LOWER_TEETH, TONGUE = 4, 5, 1, 16
# coil -> (VTL surface, vertex, name of the point in VTL's EMA export)
COIL_VERTICES: dict[str, tuple[int, int, str]] = {
    "UL": (UPPER_LIP, 89, "UL"),
    "LL": (LOWER_LIP, 89, "LL"),
    "T1": (TONGUE, 335, "TT"),
    "T2": (TONGUE, 225, "TM"),
    "T3": (TONGUE, 115, "TB"),
}
JAW_EXPORT_POINT = "JAW"
JAW_ANGLE_PARAM = 3  # index of JA (jaw angle, degrees) in the 19 tract parameters


def _vtl():
    """The ``vocaltractlab_cython`` module (imports and initialises VTL with JD3)."""
    import vocaltractlab_cython

    return vocaltractlab_cython


@functools.lru_cache(maxsize=1)
def _library() -> ctypes.CDLL:
    """The VTL C library already loaded (and initialised) by ``vocaltractlab_cython``."""
    vtl = _vtl()
    lib = ctypes.CDLL(os.path.join(os.path.dirname(vtl.__file__), "libVocalTractLabApi.so"))
    lib.vtlGesturalScoreToEma.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
    lib.vtlGesturalScoreToEma.restype = ctypes.c_int
    return lib


def vtl_version() -> str:
    """VTL's version string (e.g. ``API 2.4.2 ...``)."""
    return str(_vtl().get_version())


def active_speaker() -> str:
    """Path of the speaker file VTL is initialised with (JD3's unless :func:`use_speaker`)."""
    return str(_vtl().active_speaker())


def use_speaker(path: Optional[os.PathLike | str] = None) -> None:
    """Make the speaker file ``path`` (None: the installed JD3) VTL's active speaker.

    VTL has one global speaker: it is closed and initialised again with the new file (only
    when it changes). Synthesis, gestural scores and coils then use that speaker.
    """
    vtl = _vtl()
    want = os.fspath(path) if path is not None else vtl.speaker_path()
    if os.path.abspath(want) == os.path.abspath(str(vtl.active_speaker())):
        return
    if not os.path.isfile(want):
        raise DataError("speaker file does not exist", want)
    vtl.VocalTractLabApi._close()
    try:
        vtl.VocalTractLabApi._initialize(want)
    except Exception as exc:
        vtl.VocalTractLabApi._initialize(vtl.speaker_path())  # never leave VTL without a speaker
        raise DataError(f"VocalTractLab could not load the speaker ({exc})", want) from exc


_INCISOR_VERTEX: dict[str, int] = {}


def lower_incisor_vertex() -> int:
    """Index of the front-most (largest x) midsagittal (z = 0) vertex of LOWER_TEETH,
    found on the active speaker's standard (rest) tract parameters (122 for JD3)."""
    key = os.path.abspath(active_speaker())
    if key not in _INCISOR_VERTEX:
        vtl = _vtl()
        neutral = np.array([float(p["standard"]) for p in vtl.get_param_info("tract")])
        v = vtl.get_surface_vertices(neutral, LOWER_TEETH).reshape(-1, 3)
        mid = np.flatnonzero(np.abs(v[:, 2]) < 1e-9)
        _INCISOR_VERTEX[key] = int(mid[np.argmax(v[mid, 0])])
    return _INCISOR_VERTEX[key]


@dataclass
class VtlUtterance:
    """One synthesised utterance.

    ``audio_16k``: (N,) float32 in [-1, 1] at 16 kHz. ``coils_cm``: (T, 6, 3) float64, VTL
    axes (x anterior, y superior, z lateral), coils in :data:`COILS` order, frame k at
    t = k * 5 ms. ``tract_states``: (S, 19) tract parameters every 110 samples at 44.1 kHz.
    """

    script: list[Segment]
    audio_16k: np.ndarray
    coils_cm: np.ndarray
    tract_states: np.ndarray

    @property
    def duration_s(self) -> float:
        return len(self.audio_16k) / AUDIO_RATE_HZ

    def ema_cm(self) -> np.ndarray:
        """(T, 12) float32 midsagittal coils in cm, shared channel order, x anterior, y up."""
        return ema_from_coils(self.coils_cm)


def ema_from_coils(coils_cm: np.ndarray) -> np.ndarray:
    """(T, 6, 3) VTL coordinates (cm) -> (T, 12) float32 EMA (x = VTL x, y = VTL y)."""
    c = np.asarray(coils_cm)
    if c.ndim != 3 or c.shape[1:] != (len(COILS), 3):
        raise ValueError(f"coils must be (T, {len(COILS)}, 3), got {c.shape}")
    return c[:, :, :2].reshape(len(c), 2 * len(COILS)).astype(np.float32)


def read_tract_sequence(path: os.PathLike | str) -> tuple[np.ndarray, np.ndarray]:
    """VTL tract sequence ("motor") file -> (tract (S, 19), glottis (S, G)) float64."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    try:
        n = int(lines[1])
        rows = lines[2 : 2 + 2 * n]
        glottis = np.array([[float(x) for x in rows[2 * i].split()] for i in range(n)])
        tract = np.array([[float(x) for x in rows[2 * i + 1].split()] for i in range(n)])
    except (IndexError, ValueError) as exc:
        raise DataError(f"malformed VTL tract sequence file ({exc})", path) from exc
    if tract.ndim != 2 or len(tract) != n or n == 0:
        raise DataError("VTL tract sequence file has no states", path)
    return tract, glottis


def read_ema_export(path: os.PathLike | str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """VTL's EMA export (``time[s] TB-x[cm] TB-y[cm] TB-z[cm] ...``) -> (times (T,) s,
    {point name: (T, 3) cm})."""
    lines = Path(path).read_text().splitlines()
    header_at = next((i for i, ln in enumerate(lines) if ln.startswith("time")), None)
    if header_at is None:
        raise DataError("VTL EMA export has no header line", path)
    names = lines[header_at].split()
    data = np.array([[float(x) for x in ln.split()] for ln in lines[header_at + 1 :] if ln.strip()])
    if data.ndim != 2 or data.shape[1] != len(names) or len(data) == 0:
        raise DataError(f"VTL EMA export body does not match its {len(names)} columns", path)
    points: dict[str, np.ndarray] = {}
    for j, name in enumerate(names[1:], start=1):
        point, axis = name.split("[")[0].rsplit("-", 1)
        points.setdefault(point, np.zeros((len(data), 3)))[:, "xyz".index(axis)] = data[:, j]
    return data[:, 0], points


def state_times_s(n_states: int) -> np.ndarray:
    """Times (s) of VTL's tract states: one every 110 samples at 44.1 kHz."""
    return np.arange(n_states) * (SAMPLES_PER_STATE / VTL_AUDIO_RATE_HZ)


def states_at(tract: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """Tract states (S, 19) linearly interpolated to ``times_s`` (F,) -> (F, 19)."""
    ts = state_times_s(len(tract))
    return np.stack([np.interp(times_s, ts, tract[:, p]) for p in range(tract.shape[1])], axis=1)


def coils_by_lookup(tract_states_at_frames: np.ndarray) -> np.ndarray:
    """The naive reference: (F, 19) tract states -> (F, 6, 3) coils (cm) from
    ``get_surface_vertices`` on four surfaces per frame (about 4 x 12-30 ms per frame)."""
    return coils_and_tongue_rows(tract_states_at_frames)[0]


TONGUE_ROWS, TONGUE_COLUMNS, TONGUE_MIDLINE_COLUMN = 37, 11, 5  # TONGUE vertex = row * 11 + column


def coils_and_tongue_rows(tract_states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F, 19) tract states -> (:func:`coils_by_lookup`'s coils (F, 6, 3), :func:`tongue_rows`
    (F, 37, 2)), cm: each state's surfaces read once (the TONGUE surface holds T1-T3 and the
    rows alike, and each read rebuilds the whole tract)."""
    wanted = {c: (s, v) for c, (s, v, _) in COIL_VERTICES.items()}
    wanted["LI"] = (LOWER_TEETH, lower_incisor_vertex())
    surfaces = sorted({s for s, _ in wanted.values()})
    states = np.asarray(tract_states, dtype=np.float64)
    coils, rows = np.zeros((len(states), len(COILS), 3)), np.empty((len(states), TONGUE_ROWS, 2))
    for f, state in enumerate(states):
        verts = _surface_vertices(state, surfaces)
        coils[f] = [verts[s][v] for s, v in (wanted[c] for c in COILS)]
        rows[f] = _midline_rows(verts[TONGUE])
    return coils, rows


def tongue_rows(tract_states: np.ndarray) -> np.ndarray:
    """(F, 19) tract states -> (F, 37, 2) the tongue's midline rows (cm, VTL x and y), root ->
    tip -> underside: the midline column of the TONGUE surface, whose rows 30, 20 and 10 are
    VTL's own EMA vertices 335, 225 and 115. The surface, not VTL's tongue ribs: where the tip
    touches the palate the surface is pushed out of it (up to 3 mm), the ribs are not."""
    out = np.empty((len(tract_states), TONGUE_ROWS, 2))
    for f, s in enumerate(np.asarray(tract_states, dtype=np.float64)):
        out[f] = _midline_rows(_surface_vertices(s, (TONGUE,))[TONGUE])
    return out


def _surface_vertices(state: np.ndarray, surfaces) -> dict:
    """{surface: (V, 3) vertices (cm)} of one tract state (19,) for VTL's ``surfaces``."""
    vtl, s = _vtl(), np.ascontiguousarray(state, dtype=np.float64)
    return {k: vtl.get_surface_vertices(s, k).reshape(-1, 3) for k in surfaces}


def _midline_rows(tongue_vertices: np.ndarray) -> np.ndarray:
    """The TONGUE surface's vertices (V, 3) -> its midline column (37, 2) (VTL x and y)."""
    return tongue_vertices.reshape(TONGUE_ROWS, TONGUE_COLUMNS, 3)[:, TONGUE_MIDLINE_COLUMN, :2]


def tongue_rows_at_frames(tract: np.ndarray, n_frames: int) -> np.ndarray:
    """Tract states (S, 19) every 110 samples -> (n_frames, R, 2) tongue rows (cm) on the
    200 Hz frame grid, read every frame (every second frame and linear in between errs by
    up to 0.6 mm on fast tongue movements)."""
    return tongue_rows(states_at(tract, np.arange(int(n_frames)) * FRAME_SHIFT_S))


_REST_ROWS: dict[str, np.ndarray] = {}


def rest_tongue_rows() -> np.ndarray:
    """(R, 2) tongue rows (cm) of the active speaker's rest shape (standard tract parameters)."""
    key = os.path.abspath(active_speaker())
    if key not in _REST_ROWS:
        neutral = np.array([float(p["standard"]) for p in _vtl().get_param_info("tract")])
        _REST_ROWS[key] = tongue_rows(neutral[None])[0]
    return _REST_ROWS[key]


def place_tongue_coils(coils_cm: np.ndarray, rows_cm: np.ndarray, row_arc_cm: np.ndarray,
                       arc_cm: Sequence[float]) -> np.ndarray:
    """Coils (T, 6, 3) -> a copy with T1, T2, T3 at arc lengths ``arc_cm`` (3,) from the
    apex (:mod:`coil_placement`), from the tongue rows (T, R, 2) and their rest arc lengths
    (R,); z = 0 (the midline)."""
    tongue = points_at_arc(rows_cm, row_arc_cm, np.asarray(arc_cm, dtype=np.float64))
    out = np.array(coils_cm, dtype=np.float64, copy=True)
    for k, coil in enumerate(("T1", "T2", "T3")):
        out[:, COILS.index(coil), :2] = tongue[:, k]
        out[:, COILS.index(coil), 2] = 0.0
    return out


def lab_placed_coils(coils_cm: np.ndarray, tract: np.ndarray,
                     arc_cm: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """VTL's coils (T, 6, 3) of an utterance and its tract states (S, 19) -> (coils with the
    tongue coils placed by arc length (T, 6, 3), the dorsal tongue rows (T, R', 2) float32
    cm, their rest arc lengths from the apex (R',) cm), for the active speaker."""
    arc, _ = rest_arc_from_apex(rest_tongue_rows())
    keep = dorsal_rows(arc)
    rows = tongue_rows_at_frames(tract, len(coils_cm))[:, keep]
    return place_tongue_coils(coils_cm, rows, arc[keep], arc_cm), rows.astype(np.float32), arc[keep]


def lower_incisor_from_jaw(jaw_cm: np.ndarray, jaw_angle_deg: np.ndarray, li0_cm: np.ndarray) -> np.ndarray:
    """Rigid jaw: (T, 3) jaw point, (T,) jaw angle JA (deg), LI at frame 0 (3,) -> (T, 3).

    LI(t) = JAW(t) + R(JA(t) - JA(0)) (LI(0) - JAW(0)), R a rotation in the x-y plane.
    """
    d0 = np.asarray(li0_cm[:2]) - jaw_cm[0, :2]
    th = np.radians(np.asarray(jaw_angle_deg) - jaw_angle_deg[0])
    c, s = np.cos(th), np.sin(th)
    out = np.zeros_like(jaw_cm)
    out[:, 0] = jaw_cm[:, 0] + c * d0[0] - s * d0[1]
    out[:, 1] = jaw_cm[:, 1] + s * d0[0] + c * d0[1]
    out[:, 2] = li0_cm[2]
    return out


def audio_from_states(tract: np.ndarray, glottis: np.ndarray, step: int = AUDIO_STATE_STEP) -> np.ndarray:
    """Tract (S, 19) and glottis (S, G) states every 110 samples -> audio (N,) float64 at
    44.1 kHz, synthesised from every ``step``-th state (``vtlSynthBlock``, states
    ``step`` x 110 samples apart, linearly interpolated by VTL in between)."""
    t = np.ascontiguousarray(tract[::step], dtype=np.float64)
    g = np.ascontiguousarray(glottis[::step], dtype=np.float64)
    return np.asarray(_vtl().synth_block(t, g, state_samples=SAMPLES_PER_STATE * step), dtype=np.float64)


def _check(rc: int, function: str, path: Path) -> None:
    if rc != 0:
        raise DataError(f"VocalTractLab {function} failed with code {rc}", path)


def gestural_score(script: Sequence[Segment], workdir: Path) -> Path:
    """Write ``script`` as a segment file in ``workdir`` and make its gestural score."""
    seg = write_segment_file(workdir / "utterance.seg", script)
    ges = workdir / "utterance.ges"
    try:
        _vtl().phoneme_file_to_gesture_file(str(seg), str(ges))
    except Exception as exc:  # VtlApiError and friends
        raise DataError(f"VocalTractLab could not make a gestural score ({exc})", seg) from exc
    return ges


def coils_from_gestural_score(ges: Path, tract: np.ndarray) -> np.ndarray:
    """Gestural score + its tract states (S, 19) -> (T, 6, 3) coils (cm), 200 Hz, the cheap
    way (VTL's EMA export + rigid-jaw lower incisor)."""
    ema_file = ges.with_suffix(".ema.txt")
    _check(_library().vtlGesturalScoreToEma(str(ges).encode(), str(ema_file).encode()), "vtlGesturalScoreToEma", ges)
    times, points = read_ema_export(ema_file)
    if not np.allclose(times, np.arange(len(times)) * FRAME_SHIFT_S, atol=1e-6):
        raise DataError("VTL EMA export is not on the 5 ms frame grid", ema_file)
    jaw_angle = np.interp(times, state_times_s(len(tract)), tract[:, JAW_ANGLE_PARAM])
    li0 = _vtl().get_surface_vertices(states_at(tract, times[:1])[0], LOWER_TEETH).reshape(-1, 3)[lower_incisor_vertex()]
    coils = np.zeros((len(times), len(COILS), 3))
    for k, coil in enumerate(COILS):
        if coil == "LI":
            coils[:, k] = lower_incisor_from_jaw(points[JAW_EXPORT_POINT], jaw_angle, li0)
        else:
            coils[:, k] = points[COIL_VERTICES[coil][2]]
    return coils


def synthesise(
    script: Sequence[Segment],
    workdir: Optional[os.PathLike | str] = None,
    edit_score: Optional[Callable[[Path], None]] = None,
) -> VtlUtterance:
    """Segments -> :class:`VtlUtterance` (16 kHz audio, 200 Hz coils, tract states), with
    the active speaker (:func:`use_speaker`).

    ``edit_score(ges_path)``, if given, rewrites the gestural score in place before
    anything is synthesised from it (the multi-speaker corpus sets F0 and lung pressure
    there, :mod:`artic_sim.corpora.vtl_prosody`). VTL's own files go to a private temporary
    folder (inside ``workdir`` if given), removed afterwards. Deterministic: the same
    script gives bit-identical audio and coils.
    """
    from artic_sim.io.audio import resample

    tmp = Path(tempfile.mkdtemp(prefix="vtl-", dir=None if workdir is None else os.fspath(workdir)))
    try:
        ges = gestural_score(script, tmp)
        if edit_score is not None:
            edit_score(ges)
        vtl = _vtl()
        motor = tmp / "utterance.tract"
        vtl.gesture_file_to_motor_file(str(ges), str(motor))
        tract, glottis = read_tract_sequence(motor)
        audio_44k = audio_from_states(tract, glottis)
        if audio_44k.size == 0 or not np.all(np.isfinite(audio_44k)):
            raise DataError("VocalTractLab produced empty or non-finite audio", ges)
        coils = coils_from_gestural_score(ges, tract)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    audio = resample(audio_44k, VTL_AUDIO_RATE_HZ, AUDIO_RATE_HZ)
    return VtlUtterance(script=list(script), audio_16k=audio, coils_cm=coils, tract_states=tract)

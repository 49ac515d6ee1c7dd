"""The multi-speaker VocalTractLab corpus: which speaker, script generator and speaking
rate each utterance gets, the derived speaker files, the canonical (JD3) coil frame.

Utterance ``index`` of a corpus with ``seed`` (all from (seed, index) only, never from
the number of jobs):

* speaker ``speakers[index % n_speakers]``; its split is the speaker's (train,
  validation or test speakers, :data:`vtl_speakers.SPEAKERS`), so a test speaker is never
  seen in training;
* generator: the utterance's ``(index // n_speakers)``-th in turn among the generators
  its speaker may use (held-out generators only for validation and test speakers);
* rate: log-uniform in ``rate_range`` (x faster than the generator's durations); the
  script is made ``rate`` times longer, then every duration divided by ``rate``, so all
  utterances are about ``target_duration_s`` long;
* script and F0: :func:`vtl_script.random_script` + :func:`vtl_prosody.random_prosody`
  ("random"), :func:`vtl_sentences.sentence_script` ("sentence") or
  :func:`vtl_vcv.vcv_script` ("vcv": VCV items in a carrier, not in the default set: a
  generator for held-out tests), from
  ``default_rng([seed, index])``; F0 register/range, voice and lung pressure are the
  speaker's.

Canonical frame (docs/interfaces.md, "Multi-speaker corpus"): for every named tract shape
of VTL's shape list (vowels and consonant targets; a derived speaker's shapes are VTL's
transformation of JD3's), the six coils are computed on JD3 and on the speaker (tongue coils
at the nominal arc lengths from the apex, :data:`coil_placement.NOMINAL_ARC_CM`); per coil a
2-D affine map (speaker -> JD3, least squares) is fitted and stored in ``speakers.json``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from artic_sim.conventions import COILS
from artic_sim.corpora import vtl_speakers
from artic_sim.corpora.coil_placement import NOMINAL_ARC_CM, rest_arc_from_apex
from artic_sim.corpora.vtl_speakers import SpeakerSpec
from artic_sim.errors import DataError, PathLike

GENERATORS = ("random", "sentence", "vcv")
DEFAULT_GENERATORS = ("random", "sentence")
RATE_RANGE = (0.7, 1.4)
SPEAKER_DIR = "speakers"
SPEAKERS_JSON = "speakers.json"


@dataclass(frozen=True)
class MultiPlan:
    """What a multi-speaker corpus is made of (stored in corpus.json, checked on resume)."""

    speakers: tuple[str, ...]
    generators: tuple[str, ...] = DEFAULT_GENERATORS
    held_out_generators: tuple[str, ...] = ()
    rate_range: tuple[float, float] = RATE_RANGE

    def __post_init__(self):
        vtl_speakers.speaker_set(list(self.speakers))  # raises on unknown names
        bad = [g for g in self.generators + self.held_out_generators if g not in GENERATORS]
        if bad or not self.generators:
            raise ValueError(f"unknown generators {bad} (known: {', '.join(GENERATORS)})")
        lo, hi = self.rate_range
        if not 0.2 <= lo <= hi <= 3.0:
            raise ValueError(f"rate range must satisfy 0.2 <= lo <= hi <= 3, got {lo}, {hi}")

    @property
    def specs(self) -> list[SpeakerSpec]:
        return vtl_speakers.speaker_set(list(self.speakers))

    def as_json(self) -> dict:
        return {k: list(v) for k, v in asdict(self).items()}


@dataclass
class UtterancePlan:
    index: int
    speaker: SpeakerSpec
    generator: str
    rate: float
    script: list
    prosody: list

    @property
    def split(self) -> str:
        return self.speaker.split


def speaker_of(plan: MultiPlan, index: int) -> SpeakerSpec:
    specs = plan.specs
    return specs[int(index) % len(specs)]


def generators_for(plan: MultiPlan, spec: SpeakerSpec) -> tuple[str, ...]:
    """Training speakers never get a held-out generator."""
    if spec.split == "train":
        return plan.generators
    return plan.generators + tuple(g for g in plan.held_out_generators if g not in plan.generators)


def plan_utterance(plan: MultiPlan, seed: int, index: int, target_duration_s: float = 2.0) -> UtterancePlan:
    """Speaker, generator, rate, script and F0 of utterance ``index`` (deterministic)."""
    from artic_sim.corpora import vtl_prosody, vtl_script, vtl_sentences, vtl_vcv

    spec = speaker_of(plan, index)
    gens = generators_for(plan, spec)
    generator = gens[(int(index) // len(plan.speakers)) % len(gens)]
    lo, hi = plan.rate_range
    rate = float(np.exp(np.random.default_rng([int(seed), int(index), 7]).uniform(np.log(lo), np.log(hi))))
    rng = np.random.default_rng([int(seed), int(index)])
    if generator == "random":
        script = vtl_script.random_script(rng, target_duration_s * rate)
        prosody = vtl_prosody.random_prosody(rng, vtl_script.script_duration_s(script))
    elif generator == "sentence":
        script, prosody = vtl_sentences.sentence_script(rng, target_duration_s * rate)
    else:
        script, prosody = vtl_vcv.vcv_script(rng, target_duration_s * rate)
    script, prosody = vtl_prosody.scale_rate(script, prosody, rate)
    return UtterancePlan(int(index), spec, generator, round(rate, 4), script, prosody)


# ----------------------------------------------------------------------------- speakers on disk


def speaker_file(root: PathLike, name: str) -> Path:
    return Path(root) / SPEAKER_DIR / f"{name}.speaker"


def _shape_names(speaker_xml: str) -> list[str]:
    import re

    tract = speaker_xml.split("</vocal_tract_model>")[0]
    return [n for n in re.findall(r'<shape name="([^"]+)">', tract) if not n.endswith("-raw")]


def shape_coils(names: Sequence[str], tongue_arc_cm: Sequence[float] | None = None) -> np.ndarray:
    """(S, 6, 3) coils (cm) of the active speaker's shapes ``names``: tongue coils at
    ``tongue_arc_cm`` from the apex (:mod:`coil_placement`; None: VTL's own vertices)."""
    from artic_sim.corpora import vtl

    lib = vtl._vtl()
    states = np.array([np.asarray(lib.get_shape(n, "tract"), dtype=np.float64) for n in names])
    coils, rows = vtl.coils_and_tongue_rows(states)  # the TONGUE surface read once per shape
    if tongue_arc_cm is None:
        return coils
    arc, _ = rest_arc_from_apex(vtl.rest_tongue_rows())
    return vtl.place_tongue_coils(coils, rows, arc, tongue_arc_cm)


def canonical_map_of(path: PathLike, tongue_arc_cm: Sequence[float] | None, jd3_cache: dict) -> dict:
    """The canonical map (speaker -> JD3) of the speaker file ``path``, fitted on the coils
    of its named shapes (:func:`shape_coils`: tongue coils at ``tongue_arc_cm``, None for
    VTL's own vertices); ``jd3_cache`` keeps JD3's coils per shape list between calls. VTL's
    active speaker is JD3 again afterwards."""
    from artic_sim.corpora import vtl

    names = _shape_names(Path(path).read_text(encoding="utf-8"))
    key = (tuple(names), None if tongue_arc_cm is None else tuple(tongue_arc_cm))
    if key not in jd3_cache:
        vtl.use_speaker(None)
        jd3_cache[key] = shape_coils(names, tongue_arc_cm)
    vtl.use_speaker(path)
    try:
        return fit_canonical_map(jd3_cache[key], shape_coils(names, tongue_arc_cm))
    finally:
        vtl.use_speaker(None)


def fit_affine(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares 2-D affine ``dst ~ src @ A.T + b`` -> ((2, 3) [A | b], RMS residual)."""
    x = np.hstack([src, np.ones((len(src), 1))])
    m, *_ = np.linalg.lstsq(x, dst, rcond=None)
    resid = dst - x @ m
    return m.T, float(np.sqrt(np.mean(np.sum(resid**2, axis=1))))


def fit_canonical_map(jd3_coils: np.ndarray, spk_coils: np.ndarray) -> dict:
    """Per coil, the affine map from the speaker's (x, y) to JD3's for the same shapes."""
    out = {}
    for k, c in enumerate(COILS):
        m, rms = fit_affine(spk_coils[:, k, :2], jd3_coils[:, k, :2])
        out[c] = {"matrix": np.round(m, 6).tolist(), "rms_cm": round(rms, 5), "det": round(float(np.linalg.det(m[:, :2])), 5)}
    return out


def apply_canonical_map(ema_cm: np.ndarray, cmap: dict) -> np.ndarray:
    """(T, 12) EMA (shared order) in the speaker's frame -> (T, 12) in JD3's frame."""
    e = np.asarray(ema_cm, dtype=np.float64)
    out = np.empty_like(e)
    for k, c in enumerate(COILS):
        m = np.asarray(cmap[c]["matrix"])
        out[:, 2 * k : 2 * k + 2] = e[:, 2 * k : 2 * k + 2] @ m[:, :2].T + m[:, 2]
    return out.astype(np.float32)


def invert_canonical_map(cmap: dict) -> dict:
    """The inverse maps (JD3 frame -> the speaker's), for checks and for an avatar of
    that speaker."""
    out = {}
    for c, v in cmap.items():
        m = np.asarray(v["matrix"])
        ai = np.linalg.inv(m[:, :2])
        out[c] = {"matrix": np.hstack([ai, (-ai @ m[:, 2])[:, None]]).tolist()}
    return out


def identity_map() -> dict:
    return {c: {"matrix": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], "rms_cm": 0.0, "det": 1.0} for c in COILS}


def read_speakers(root: PathLike) -> dict:
    """speakers.json -> {name: record (spec, anatomy, canonical_map, ...)}."""
    p = Path(root) / SPEAKERS_JSON
    try:
        return {s["name"]: s for s in json.loads(p.read_text())["speakers"]}
    except Exception as exc:
        raise DataError(f"unreadable speakers.json ({exc})", p) from exc


def prepare_speakers(root: PathLike, plan: MultiPlan, progress: bool = True) -> dict:
    """Derive missing speaker files into ``ROOT/speakers/`` and fit their canonical maps;
    write ``speakers.json`` and ``speakers.tsv``. Returns :func:`read_speakers`."""
    from artic_sim.corpora.vtl_corpus import _write_text

    root = Path(root)
    existing = {}
    if (root / SPEAKERS_JSON).exists():
        try:
            existing = read_speakers(root)
        except DataError:
            existing = {}
    records = []
    jd3_coils: dict = {}
    for spec in plan.specs:
        path = speaker_file(root, spec.name)
        rec = existing.get(spec.name)
        if rec is not None and path.exists() and rec.get("spec") == asdict(spec):
            records.append(rec)
            continue
        if progress:
            print(f"speaker {spec.name}: deriving from JD3 (age {spec.age_months} months, {spec.sex})", flush=True)
        info = vtl_speakers.derive_speaker_file(spec, path)
        cmap = identity_map() if spec.is_reference else canonical_map_of(path, NOMINAL_ARC_CM, jd3_coils)
        records.append({"name": spec.name, "spec": asdict(spec), "anatomy": info["anatomy"],
                        "file": str(path.relative_to(root)), "canonical_map": cmap})
    _write_text(root / SPEAKERS_JSON, json.dumps({"reference": vtl_speakers.REFERENCE, "speakers": records}, indent=1) + "\n")
    cols = ["name", "split", "sex", "age_months", "f0_hz", "f0_range_st", "voice", "breathiness", "lung_pressure_dpa",
            "pharynx_length_cm", "hard_palate_length_cm", "vocal_fold_length_cm"]
    lines = ["\t".join(cols)]
    for r in records:
        a = r["anatomy"] or {}
        vals = [r["spec"].get(c, a.get(c, "")) if c in r["spec"] else a.get(c, "jd3") for c in cols]
        lines.append("\t".join("" if v is None else str(v) for v in vals))
    _write_text(root / "speakers.tsv", "\n".join(lines) + "\n")
    return read_speakers(root)

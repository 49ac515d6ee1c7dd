"""Recorded-voice diphone renditions of a VocalTractLab utterance (issue 21: real voices in training).

Festival's diphone voices (Debian's ``festvox-*`` packages) concatenate diphones cut from real
speakers' recordings. Driven on a VocalTractLab utterance's own phones and durations (an
``Utterance Segments`` input: festival keeps each segment's duration), they say the same phone
string on the same time grid in a real person's voice, so the utterance's coils stay the
articulation to learn while the glottal source, noise and spectra are a recorded speaker's.

VocalTractLab's phones are German SAMPA; each voice has its own phone set. A phone maps to one
or two of the voice's phones (affricates and diphthongs split their duration), or to ``None``
(merged into the next phone: /h/ in a voice without it). F0 follows a declining contour around
the voice's own mean with a drawn accent per vowel, so renditions differ in prosody too.

Festival is a program, not a Python package: :func:`festival_binary` names what to install.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from artic_sim.corpora import vtl_script
from artic_sim.errors import ArticError

SILENCE = ""
VOWELS = frozenset(vtl_script.SHORT_VOWELS + vtl_script.LONG_VOWELS + vtl_script.DIPHTHONGS)

# consonants every voice's phone set writes as German SAMPA does
SAME_SYMBOL = {ph: (ph,) for ph in ("p", "b", "t", "d", "k", "g", "f", "v", "s", "z", "m", "n", "l")}

# German SAMPA -> festival "radio" phones (US English diphone voices kal and ked). Front rounded
# vowels keep their rounding (the lips' coils), /x/ its velar place, /C/ its palatal friction.
RADIO = {
    SILENCE: ("pau",), "@": ("ax",), "6": ("ah",), "I": ("ih",), "O": ("ao",), "E": ("eh",), "U": ("uh",),
    "a": ("aa",), "Y": ("uh",), "u:": ("uw",), "aI": ("aa", "iy"), "E:": ("eh",), "y:": ("uw",),
    "aU": ("aa", "uw"), "a:": ("aa",), "e:": ("ey",), "o:": ("ow",), "OY": ("ao", "iy"), "2:": ("uh",),
    "9": ("ah",), "i:": ("iy",),
    **SAME_SYMBOL, "S": ("sh",), "Z": ("zh",), "C": ("sh",), "x": ("k",), "h": ("hh",), "N": ("ng",),
    "R": ("r",), "j": ("y",),
    "ts": ("t", "s"), "tS": ("ch",), "pf": ("p", "f"),
}
# German SAMPA -> festival's Italian phones (voices lp and pc); /h/ merges into the next phone.
ITALIAN = {
    SILENCE: ("#",), "@": ("e",), "6": ("a",), "I": ("i",), "O": ("O",), "E": ("E",), "U": ("u",),
    "a": ("a",), "Y": ("u",), "u:": ("u",), "aI": ("a", "i"), "E:": ("E",), "y:": ("u",),
    "aU": ("a", "u"), "a:": ("a",), "e:": ("e",), "o:": ("o",), "OY": ("O", "i"), "2:": ("o",),
    "9": ("O",), "i:": ("i",),
    **SAME_SYMBOL, "S": ("S",), "Z": ("Z",), "C": ("S",), "x": ("k",), "h": None, "N": ("n",),
    "R": ("r",), "j": ("j",),
    "ts": ("ts",), "tS": ("tS",), "pf": ("p", "f"),
}
# German SAMPA -> festival's Czech phones (voices dita and machac): Czech has /x/ and /h/.
CZECH = {
    SILENCE: ("#",), "@": ("e",), "6": ("a",), "I": ("i",), "O": ("o",), "E": ("e",), "U": ("u",),
    "a": ("a",), "Y": ("u",), "u:": ("u:",), "aI": ("a", "j"), "E:": ("e:",), "y:": ("u:",),
    "aU": ("a", "u"), "a:": ("a:",), "e:": ("e:",), "o:": ("o:",), "OY": ("o", "j"), "2:": ("o:",),
    "9": ("o",), "i:": ("i:",),
    **SAME_SYMBOL, "S": ("s~",), "Z": ("z~",), "C": ("s~",), "x": ("ch",), "h": ("h",), "N": ("n",),
    "R": ("r",), "j": ("j",),
    "ts": ("c",), "tS": ("c~",), "pf": ("p", "f"),
}
# the first part's share of a phone split in two (a stop before its release's friction; a diphthong)
SPLIT_FIRST = {"ts": 0.45, "pf": 0.45}


@dataclass(frozen=True)
class Voice:
    """A festival diphone voice: its select command, phone map, sex and mean F0."""

    name: str
    command: str
    package: str
    phones: dict
    sex: str
    f0_hz: float


VOICES = {v.name: v for v in (
    Voice("kal", "voice_kal_diphone", "festvox-kallpc16k", RADIO, "m", 110.0),
    Voice("ked", "voice_ked_diphone", "festvox-kdlpc16k", RADIO, "m", 105.0),
    Voice("pc", "voice_pc_diphone", "festvox-itapc16k", ITALIAN, "m", 115.0),
    Voice("lp", "voice_lp_diphone", "festvox-italp16k", ITALIAN, "f", 200.0),
    Voice("machac", "voice_czech_machac", "festvox-czech-machac", CZECH, "m", 110.0),
    Voice("dita", "voice_czech_dita", "festvox-czech-dita", CZECH, "f", 205.0),
)}


def voice(name: str) -> Voice:
    if name not in VOICES:
        raise ArticError(f"unknown diphone voice {name!r} (expected one of {', '.join(VOICES)})")
    return VOICES[name]


def festival_binary() -> str:
    """Path of the festival program, or an error naming the packages to install."""
    path = shutil.which("festival")
    if path is None:
        pkgs = " ".join(["festival"] + [v.package for v in VOICES.values()])
        raise ArticError(f"festival is not installed (Debian: apt-get install {pkgs})")
    return path


def voice_segments(phones: Sequence[str], durations_s: Sequence[float], v: Voice,
                   rng: np.random.Generator) -> list[tuple[str, float, Optional[float]]]:
    """(voice phone, duration s, F0 Hz at its middle or None) for a VocalTractLab phone string;
    durations sum to the utterance's."""
    total = float(np.sum(durations_s))
    out: list = []
    carry = 0.0
    start = 0.0
    for ph, dur in zip(phones, durations_s):
        if ph not in v.phones:
            raise ArticError(f"phone {ph!r} has no mapping for voice {v.name}")
        dur = float(dur) + carry
        mapped = v.phones[ph]
        if mapped is None:
            carry = dur
            continue
        carry = 0.0
        parts = [SPLIT_FIRST.get(ph, 0.5), 1.0 - SPLIT_FIRST.get(ph, 0.5)] if len(mapped) == 2 else [1.0]
        for name, share in zip(mapped, parts):
            f0 = _f0_at(start + 0.5 * dur * share, total, v, rng) if ph in VOWELS else None
            out.append((name, dur * share, f0))
            start += dur * share
    if carry:  # a merged phone at the very end joins the last one
        name, d, f0 = out[-1]
        out[-1] = (name, d + carry, f0)
    return out


def _f0_at(t_s: float, total_s: float, v: Voice, rng: np.random.Generator) -> float:
    """A declining line (3 semitones over the utterance) with a drawn accent of +-2 semitones."""
    semitones = 1.5 - 3.0 * t_s / max(total_s, 1e-6) + rng.uniform(-2.0, 2.0)
    return float(v.f0_hz * 2.0 ** (semitones / 12.0))


def segments_scheme(segments) -> str:
    """Festival's ``Utterance Segments`` list for (phone, duration, F0) triples."""
    items = []
    for name, dur, f0 in segments:
        target = "" if f0 is None else f" ({0.5 * dur:.4f} {f0:.1f})"
        items.append(f"({name} {dur:.5f}{target})")
    return "(" + " ".join(items) + ")"


_END = re.compile(r"^SEGEND (\S+) ([0-9.eE+-]+)$")


def synthesise(jobs: list[tuple[list, Path]], v: Voice, timeout_s: float = 600.0) -> list[np.ndarray]:
    """Synthesise each (segments, wav path) job in one festival process with voice ``v``;
    returns each job's segment end times (s) as festival placed them."""
    lines = [f"({v.command})"]
    for segments, wav in jobs:
        lines.append(f"(set! utt (utt.synth (Utterance Segments {segments_scheme(segments)})))")
        lines.append(f'(utt.save.wave utt "{wav}" \'riff)')
        lines.append("(mapcar (lambda (s) (format t \"SEGEND %s %f\\n\" (item.name s) (item.feat s \"end\")))"
                     " (utt.relation.items utt 'Segment))")
        lines.append('(format t "UTTEND\\n")')
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "jobs.scm"
        script.write_text("\n".join(lines) + "\n")
        r = subprocess.run([festival_binary(), "-b", str(script)], capture_output=True, text=True,
                           timeout=timeout_s, env={**os.environ, "LC_ALL": "C"})
    if r.returncode != 0:
        raise ArticError(f"festival failed with voice {v.name}: {r.stderr.strip()[-300:]}")
    ends: list = [[]]
    for line in r.stdout.splitlines():
        if line == "UTTEND":
            ends.append([])
        elif (m := _END.match(line.strip())):
            ends[-1].append(float(m.group(2)))
    ends = [np.array(e) for e in ends[:-1]]
    if len(ends) != len(jobs):
        raise ArticError(f"festival with voice {v.name} finished {len(ends)} of {len(jobs)} utterances: "
                         f"{r.stderr.strip()[-300:]}")
    return ends

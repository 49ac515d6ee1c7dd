"""VCV nonsense items in a carrier, the third script generator of the multi-speaker corpus.

EMA corpora are often read as isolated ``V1 C V2`` items (``a p i``) in a short carrier.
This generator's statistics differ from both :mod:`vtl_script` (random syllables) and
:mod:`vtl_sentences` on purpose, so a model that never heard it can be tested on it:

* phonotactics: strictly open ``V C V`` items, the outer vowels from the corner and
  cardinal vowels only, the consonant from every onset consonant and a few clusters;
  every item starts from a neutral ``@`` carrier syllable;
* durations: vowels of an item long and nearly level (120-260 ms), the consonant held
  (plosive closures 80-140 ms), so tongue and lips reach their targets and dwell; a pause
  of 80-220 ms between items;
* prosody: one accent on the second vowel of each item, a falling end.

Every phone is in :data:`vtl_script.PHONES`. Pure numpy: no VTL import.
"""

from __future__ import annotations

import numpy as np

from artic_sim.corpora.vtl_prosody import F0Gesture
from artic_sim.corpora.vtl_script import LONG_VOWELS, ONSET_CONSONANTS, PLOSIVES, Segment
from artic_sim.corpora.vtl_script import _uniform as _u
from artic_sim.corpora.vtl_sentences import _pick

OUTER_VOWELS: tuple[str, ...] = ("a:", "i:", "u:", "e:", "o:", "a", "I", "U", "E", "O")
CLUSTERS: tuple[tuple[str, str], ...] = (("p", "l"), ("k", "R"), ("S", "t"), ("t", "R"), ("g", "l"))
CARRIER_S = (0.05, 0.09)
VOWEL_S = (0.12, 0.26)
PLOSIVE_HOLD_S = (0.08, 0.14)
CONSONANT_HOLD_S = (0.07, 0.13)
ITEM_PAUSE_S = (0.08, 0.22)
EDGE_PAUSE_S = (0.10, 0.15)


def vcv_item(rng: np.random.Generator) -> list[Segment]:
    """``@ V1 C V2`` with held vowels and consonant (durations in s)."""
    v1, v2 = str(_pick(rng, OUTER_VOWELS)), str(_pick(rng, OUTER_VOWELS))
    long = set(LONG_VOWELS)
    item: list[Segment] = [("@", _u(rng, CARRIER_S)), (v1, _u(rng, VOWEL_S) * (1.0 if v1 in long else 0.8))]
    if rng.random() < 0.15:
        item += [(c, _u(rng, CONSONANT_HOLD_S) * 0.7) for c in _pick(rng, CLUSTERS)]
    else:
        c = str(_pick(rng, ONSET_CONSONANTS))
        item.append((c, _u(rng, PLOSIVE_HOLD_S if c in PLOSIVES else CONSONANT_HOLD_S)))
    item.append((v2, _u(rng, VOWEL_S) * (1.0 if v2 in long else 0.8)))
    return [(p, round(d, 4)) for p, d in item]


def vcv_script(rng: np.random.Generator, target_duration_s: float = 2.0) -> tuple[list[Segment], list[F0Gesture]]:
    """Items until ``target_duration_s`` (s) is reached, framed by silence -> (segments,
    F0 gestures covering exactly the same time: per item a low start and an accent on V2)."""
    if not target_duration_s > 0:
        raise ValueError(f"target duration must be positive, got {target_duration_s}")
    lead, tail = _u(rng, EDGE_PAUSE_S), _u(rng, EDGE_PAUSE_S)
    script: list[Segment] = [("", lead)]
    f0: list[F0Gesture] = [(lead, 0.0, 0.0)]
    while True:
        item = vcv_item(rng)
        head = round(sum(d for _, d in item[:-1]), 5)
        script += item
        f0 += [(head, -0.1, 0.0), (item[-1][1], round(0.6 + 0.2 * float(rng.standard_normal()), 3), 0.0)]
        if sum(d for _, d in script) + tail >= target_duration_s:
            break
        pause = _u(rng, ITEM_PAUSE_S)
        script.append(("", pause))
        f0.append((pause, -0.3, 0.0))
    f0[-1] = (f0[-1][0], -0.9, 0.0)
    script.append(("", tail))
    f0.append((tail, -0.9, 0.0))
    return script, f0

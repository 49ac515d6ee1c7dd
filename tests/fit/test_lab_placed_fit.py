"""The fit on the bundled example with its tongue coils placed as a lab places them.

``tests/data/lab_placed_example_ema.npy`` (407, 12) cm, float32: the bundled example's
script (scripts/make_examples.py: seed 2, index 0) synthesised again with VocalTractLab and
its tongue coils placed by arc length from the apex as the corpus places them
(docs/coils.md; this utterance's draw: T1 0.94, T2 2.86, T3 4.57 cm), lips and incisor
VocalTractLab's. Made with (the ``[corpus]`` extra)::

    from artic_sim.corpora import vtl
    from artic_sim.corpora.vtl_corpus import script_for
    from artic_sim.corpora.coil_placement import PLACEMENT_STREAM, sample_arc_cm
    u = vtl.synthesise(script_for(2, 0))
    arc = sample_arc_cm(np.random.default_rng([2, 0, PLACEMENT_STREAM]))
    ema = vtl.ema_from_coils(vtl.lab_placed_coils(u.coils_cm, u.tract_states, arc)[0])[:407]

The bounds hold model 0.7.0 (coil sites at 10 / 30 / 50 mm of dorsal arc from the apex and
the soft palate where VocalTractLab's JD3 has it, models_xml/articulators/README.md, "Coil
sites" and "Dimensions"), measured 37 unreachable frames and mean T1 T2 T3 residuals
1.01 1.16 1.58 mm (0.6.0: 48, 1.51 1.64 2.45), and 0.8.0 (the alveolar ridge lowered to
JD3's), measured 37 and 1.07 1.20 1.65 mm (the tip now meets the ridge in 42 frames, was 17;
the length ranges rewritten). Nearly every unreachable
frame is the /o:/ (frames 244-290), where JD3's tongue retracts about 2 cm: no bounded
activation holds that (docs/physics.md, "Lab-placed tongue coils"); the bounds are a
regression guard, not a target.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

LAB_EMA = Path(__file__).parents[1] / "data" / "lab_placed_example_ema.npy"
MAX_UNREACHABLE = 39  # of 407 (measured 37; 0.6.0: 48)
MAX_MEAN_MM = {"T1": 1.1, "T2": 1.3, "T3": 1.75}  # measured 1.07 1.20 1.65 (0.7.0 with the tied weights: 1.04 1.18 1.61)
MAX_MEAN_LIPS_JAW_MM = 0.6  # UL LL LI, measured 0.19 0.18 0.46


def test_lab_placed_example_residuals_hold():
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.conventions import COILS
    from artic_sim.fit import fit_ema

    ema = np.load(LAB_EMA).astype(np.float64)
    assert ema.shape == (407, 12)
    _, _, fit = fit_ema(ArticulatorModel.load(), ema, None)
    mean = fit.residual_mm.mean(axis=0)
    unreachable = int(np.sum(fit.unreachable))
    assert unreachable <= MAX_UNREACHABLE, (unreachable, mean.round(2))
    for coil, bound in MAX_MEAN_MM.items():
        assert mean[COILS.index(coil)] <= bound, (coil, mean.round(2))
    assert np.all(mean[:3] <= MAX_MEAN_LIPS_JAW_MM), mean.round(2)
    # what is left is the /o:/ (frames 244-290): outside it at most two frames
    far = np.flatnonzero(fit.unreachable)
    assert np.sum((far < 240) | (far > 295)) <= 2, far

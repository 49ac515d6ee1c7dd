"""A corpus whose EMA is an offline model's prediction, for training a model to agree with it.

The stream model's target on real speech is agreement with the offline default (issue 21: r
against offline on speech from other voices). VocalTractLab's coils teach it that only on
VocalTractLab's voice; on any other audio the offline model's own prediction is the target that
says what "agree" means. :func:`write_teacher_view` makes a sibling folder of a project-layout
corpus (e.g. the voices view, ``artic_sim.corpora.voices_view``) whose ``ema/`` holds the
teacher's prediction from each utterance's clean audio (its own MLPG setting, as sim-animate
uses it) and links everything else; training augments the audio as usual, so the student
learns to give the teacher's clean-speech answer from degraded speech too.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from artic_sim.errors import DataError, OutputError, PathLike

LINKED = ("wav", "features", "filesets", "vtl", "speakers", "speakers.tsv", "speakers.json", "utterances.tsv")


def write_teacher_view(root: PathLike, out: PathLike, teacher_dir: PathLike) -> Path:
    """Write the teacher view of the complete corpus at ``root`` into the new folder ``out``
    (whole or not at all): EMA = the model at ``teacher_dir``'s prediction per utterance."""
    from artic_sim.corpora.corpus import SPLITS, open_corpus
    from artic_sim.corpora.vtl_corpus import write_ema
    from artic_sim.inversion.predict import load_model
    from artic_sim.io.atomic import atomic_dir

    root, out = Path(root).resolve(), Path(out)
    if not (root / "corpus.json").is_file():
        raise DataError("not a complete corpus (no corpus.json)", root)
    if out.exists():
        raise OutputError("already exists", out)
    corpus = open_corpus(root)
    teacher = load_model(teacher_dir)
    names = [u for s in SPLITS for u in corpus.utterances(s)]
    with atomic_dir(out) as tmp:
        for name in LINKED:
            if (root / name).exists():
                os.symlink(root / name, tmp / name)
        (tmp / "ema").mkdir()
        for u in names:
            write_ema(tmp / "ema" / f"{u}.ema", None, ema_cm=teacher.predict_ema_cm(corpus.features(u)))
        manifest = json.loads((root / "corpus.json").read_text())
        view = dict(manifest, teacher_view_of=str(root), teacher=str(Path(teacher_dir).resolve()),
                    ema=f"ema/: the teacher's prediction from each utterance's clean audio ({teacher_dir})")
        (tmp / "corpus.json").write_text(json.dumps(view, indent=2) + "\n")
    return out

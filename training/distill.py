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
from typing import Optional

from artic_sim.errors import DataError, OutputError, PathLike

LINKED = ("wav", "features", "filesets", "vtl", "speakers", "speakers.tsv", "speakers.json", "utterances.tsv")
EXTRA_SPEAKER = "unlabelled"


def write_teacher_view(root: PathLike, out: PathLike, teacher_dir: PathLike, extra: Optional[PathLike] = None) -> Path:
    """Write the teacher view of the complete corpus at ``root`` into the new folder ``out``
    (whole or not at all): EMA = the model at ``teacher_dir``'s prediction per utterance.
    ``extra``: a folder of speech without articulation (``wav/`` and ``utterances.tsv``, as
    ``artic_sim.corpora.voices_view.write_phone_string_renditions`` writes), added to the
    training split as speaker "unlabelled"; train on the file lists then, not by speaker."""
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
        extra_rows = _extra_rows(Path(extra)) if extra is not None else []
        for name in LINKED:
            if (root / name).exists() and not (extra_rows and name in EXTRA_TOUCHES):
                os.symlink(root / name, tmp / name)
        (tmp / "ema").mkdir()
        for u in names:
            write_ema(tmp / "ema" / f"{u}.ema", None, ema_cm=teacher.predict_ema_cm(corpus.features(u)))
        if extra_rows:
            _add_extra(root, Path(extra), tmp, extra_rows, teacher)
        manifest = json.loads((root / "corpus.json").read_text())
        view = dict(manifest, teacher_view_of=str(root), teacher=str(Path(teacher_dir).resolve()),
                    ema=f"ema/: the teacher's prediction from each utterance's clean audio ({teacher_dir})")
        (tmp / "corpus.json").write_text(json.dumps(view, indent=2) + "\n")
    return out


EXTRA_TOUCHES = ("wav", "features", "filesets", "utterances.tsv")


def _extra_rows(extra: Path) -> list[dict]:
    p = extra / "utterances.tsv"
    if not p.is_file():
        raise DataError("no utterances.tsv", extra)
    lines = p.read_text().splitlines()
    head = lines[0].split("\t")
    return [dict(zip(head, line.split("\t"))) for line in lines[1:] if line.strip()]


def _add_extra(root: Path, extra: Path, tmp: Path, rows: list[dict], teacher) -> None:
    """The extra speech beside the corpus's own: wav and features linked or computed, the
    teacher's EMA, rows in utterances.tsv and the training list."""
    from artic_sim.corpora.corpus import FILESET_NAMES, SPLITS
    from artic_sim.corpora.vtl_corpus import write_ema
    from artic_sim.io.audio import read_audio
    from artic_sim.speech.features import extract, save_features

    for folder in ("wav", "features"):
        (tmp / folder).mkdir()
        for f in sorted((root / folder).resolve().glob("*")):
            os.symlink(f.resolve(), tmp / folder / f.name)
    for r in rows:
        wav = (extra / "wav" / f"{r['utt']}.wav").resolve()
        os.symlink(wav, tmp / "wav" / wav.name)
        x, rate = read_audio(wav)
        feats = extract(x, rate, source=wav)
        save_features(tmp / "features" / f"{r['utt']}.npy", feats)
        write_ema(tmp / "ema" / f"{r['utt']}.ema", None, ema_cm=teacher.predict_ema_cm(feats))
    table = [line for line in (root / "utterances.tsv").read_text().splitlines() if line.strip()]
    head = table[0].split("\t")
    more = [c for c in rows[0] if c not in head]  # the extra's own columns (voice, ...) the corpus lacks
    own = ["\t".join(table[0].split("\t") + more)] + [line + "\t" * len(more) for line in table[1:]]
    new = ["\t".join({"utt": r["utt"], "speaker": EXTRA_SPEAKER, "split": "train"}.get(c, r.get(c, ""))
                     for c in head + more) for r in rows]
    (tmp / "utterances.tsv").write_text("\n".join(own + new) + "\n")
    (tmp / "filesets").mkdir()
    for split in SPLITS:
        own = (root / "filesets" / FILESET_NAMES[split]).read_text()
        more = "".join(r["utt"] + "\n" for r in rows) if split == "train" else ""
        (tmp / "filesets" / FILESET_NAMES[split]).write_text(own + more)

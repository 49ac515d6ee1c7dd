"""A multi-speaker VocalTractLab corpus with recorded-voice renditions of its utterances.

:func:`write_voices_view` makes a sibling folder holding the corpus's own utterances (linked)
and, for each, festival diphone renditions (:mod:`artic_sim.corpora.diphone_voices`) named
``<utt>_<voice>``: the same phones on the same time grid in a real speaker's voice, with the
utterance's EMA (linked). A rendition keeps its utterance's VocalTractLab speaker, so a split
by speaker keeps every rendition beside its articulation. Training utterances are said by the
``train_voices``; validation and test utterances by the ``heldout_voices`` only, so their
figures are for voices training never heard.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from artic_sim.conventions import AUDIO_RATE_HZ
from artic_sim.errors import DataError, OutputError, PathLike

LINKED = ("vtl", "speakers", "speakers.tsv", "speakers.json")
FOLDERS = ("wav", "ema", "ema_raw", "features")
DEFAULT_TRAIN_VOICES = ("kal", "pc", "machac", "dita")
DEFAULT_HELDOUT_VOICES = ("ked", "lp")


def rendition_id(utt: str, voice_name: str) -> str:
    return f"{utt}_{voice_name}"


def _fit_length(x: np.ndarray, n: int) -> np.ndarray:
    """Audio cut or zero-padded at its end to ``n`` samples (festival's last pause runs a few
    ms past the requested durations)."""
    return x[:n] if len(x) >= n else np.concatenate([x, np.zeros(n - len(x), x.dtype)])


def say_at_16k(v, jobs: list[tuple[list, Path, Optional[int]]]) -> None:
    """Each (segments, wav path, samples) job said by voice ``v`` and written as a 16-kHz wav at
    its path, cut or zero-padded to ``samples`` where given (festival writes its voice's own rate
    and runs its last pause a few ms past the requested durations)."""
    from artic_sim.corpora.diphone_voices import synthesise
    from artic_sim.io.audio import read_audio, resample, write_wav

    raws = [wav.with_name(wav.stem + ".raw.wav") for _, wav, _ in jobs]
    synthesise([(segs, raw) for (segs, _, _), raw in zip(jobs, raws)], v)
    for (_, wav, n), raw in zip(jobs, raws):
        x, rate = read_audio(raw)
        x = np.asarray(resample(np.asarray(x, np.float32), rate, AUDIO_RATE_HZ) if rate != AUDIO_RATE_HZ else x,
                       np.float32)
        write_wav(wav, x if n is None else _fit_length(x, n), AUDIO_RATE_HZ)
        raw.unlink()


def _render_voice(root: Path, tmp: Path, utts: list, voice_name: str, seed: int) -> list[str]:
    """Every utterance of ``utts`` said by one voice into ``tmp/wav``, as long as its own wav;
    returns the new ids."""
    import soundfile as sf

    from artic_sim.corpora.diphone_voices import voice, voice_segments
    from artic_sim.corpora.vtl_corpus import read_raw

    v = voice(voice_name)
    jobs, ids = [], []
    for u in utts:
        rec = read_raw(root / "vtl" / f"{u}.npz")
        rng = np.random.default_rng([seed, int(u[3:]), sum(map(ord, voice_name))])
        ids.append(rendition_id(u, voice_name))
        jobs.append((voice_segments(rec["phones"], rec["durations_s"], v, rng), tmp / "wav" / f"{ids[-1]}.wav",
                     sf.info(str(root / "wav" / f"{u}.wav")).frames))
    say_at_16k(v, jobs)
    return ids


def _festival_version() -> str:
    from artic_sim.corpora.diphone_voices import festival_binary

    r = subprocess.run([festival_binary(), "--version"], capture_output=True, text=True, timeout=60)
    return (r.stdout or r.stderr).strip().splitlines()[0] if (r.stdout or r.stderr).strip() else "festival"


def _link_originals(root: Path, tmp: Path, utts: list) -> None:
    for u in utts:
        for folder, ext in (("wav", "wav"), ("ema", "ema"), ("ema_raw", "ema"), ("features", "npy")):
            src = (root / folder / f"{u}.{ext}").resolve()
            if src.is_file():
                os.symlink(src, tmp / folder / f"{u}.{ext}")


def _link_rendition_ema(root: Path, tmp: Path, utt: str, new: str) -> None:
    for folder in ("ema", "ema_raw"):
        os.symlink((root / folder / f"{utt}.ema").resolve(), tmp / folder / f"{new}.ema")


def voices_of_training_utterances(utts: Sequence[str], voices: Sequence[str], per_utterance: Optional[int],
                                  seed: int) -> dict[str, list[str]]:
    """voice -> the training utterances it says: every one, or with ``per_utterance`` = k each
    utterance by k voices drawn without replacement (``default_rng([seed, 9151])``)."""
    if per_utterance is None:
        return {v: list(utts) for v in voices}
    if not 1 <= per_utterance <= len(voices):
        raise DataError(f"voices per utterance must be 1 to {len(voices)}, got {per_utterance}")
    rng = np.random.default_rng([seed, 9151])
    drawn = [set(rng.choice(len(voices), per_utterance, replace=False).tolist()) for _ in utts]
    return {v: [u for u, d in zip(utts, drawn) if i in d] for i, v in enumerate(voices)}


def write_voices_view(root: PathLike, out: PathLike, train_voices: Sequence[str] = DEFAULT_TRAIN_VOICES,
                      heldout_voices: Sequence[str] = DEFAULT_HELDOUT_VOICES, seed: int = 0,
                      per_utterance: Optional[int] = None) -> Path:
    """Write the voices view of the complete multi-speaker corpus at ``root`` into the new
    folder ``out`` (whole or not at all). ``per_utterance``: how many training voices say each
    training utterance (None: all of them); validation and test utterances are said by every
    held-out voice."""
    from artic_sim.corpora.diphone_voices import voice
    from artic_sim.corpora.vtl_multi_files import read_utterances
    from artic_sim.io.atomic import atomic_dir

    root, out = Path(root).resolve(), Path(out)
    manifest_path = root / "corpus.json"
    if not manifest_path.is_file():
        raise DataError("not a complete VocalTractLab corpus (no corpus.json)", root)
    manifest = json.loads(manifest_path.read_text())
    if not manifest.get("multi"):
        raise DataError("not a multi-speaker VocalTractLab corpus", manifest_path)
    if set(train_voices) & set(heldout_voices):
        raise DataError(f"voices both trained and held out: {sorted(set(train_voices) & set(heldout_voices))}", root)
    for name in (*train_voices, *heldout_voices):
        voice(name)
    if out.exists():
        raise OutputError("already exists", out)
    rows = read_utterances(root)
    with atomic_dir(out) as tmp:
        for name in LINKED:
            os.symlink(root / name, tmp / name)
        for folder in (*FOLDERS, "filesets"):
            (tmp / folder).mkdir()
        _link_originals(root, tmp, [r["utt"] for r in rows])
        by_utt = {r["utt"]: r for r in rows}
        said = voices_of_training_utterances([r["utt"] for r in rows if r["split"] == "train"], train_voices,
                                             per_utterance, seed)
        said.update({v: [r["utt"] for r in rows if r["split"] in ("validation", "test")] for v in heldout_voices})
        renditions = []
        for name, utts in said.items():
            for u, new in zip(utts, _render_voice(root, tmp, utts, name, seed)):
                _link_rendition_ema(root, tmp, u, new)
                renditions.append(dict(by_utt[u], utt=new, voice=name))
        table = [dict(r, voice="vocaltractlab") for r in rows] + renditions
        _write_tables(tmp, table)
        view = dict(manifest, voices_view_of=str(root), voices={
            "synthesiser": _festival_version(), "train": list(train_voices), "heldout": list(heldout_voices),
            "seed": seed, "renditions": len(renditions), "training_voices_per_utterance": per_utterance or len(train_voices),
            "rule": "festival diphone voices on each utterance's phones and durations (artic_sim.corpora.diphone_voices)"})
        (tmp / "corpus.json").write_text(json.dumps(view, indent=2) + "\n")
    return out


def _write_tables(tmp: Path, table: list[dict]) -> None:
    """utterances.tsv (with a voice column) and the split file lists."""
    from artic_sim.corpora.corpus import FILESET_NAMES, SPLITS

    cols = ("utt", "speaker", "split", "generator", "rate", "duration_s", "voice")
    lines = ["\t".join(cols)] + ["\t".join(str(r[c]) for c in cols) for r in table]
    (tmp / "utterances.tsv").write_text("\n".join(lines) + "\n")
    for split in SPLITS:
        (tmp / "filesets" / FILESET_NAMES[split]).write_text("".join(r["utt"] + "\n" for r in table if r["split"] == split))


def write_phone_string_renditions(out: PathLike, n: int, voices: Sequence[str] = DEFAULT_TRAIN_VOICES,
                                  seed: int = 0, target_duration_s: float = 2.5) -> Path:
    """``n`` new phone strings (half random syllables, half sentence-like: the corpus's own script
    generators) each said by one drawn voice, as ``out/wav/pstr<i>_<voice>.wav`` with
    ``out/utterances.tsv`` (utt, generator, voice). No articulation: speech for training a model
    to agree with another (``artic_sim.training.distill``). Whole folder or none."""
    from artic_sim.corpora.diphone_voices import voice, voice_segments
    from artic_sim.corpora.vtl_script import random_script
    from artic_sim.corpora.vtl_sentences import sentence_script
    from artic_sim.io.atomic import atomic_dir

    out = Path(out)
    if out.exists():
        raise OutputError("already exists", out)
    rng = np.random.default_rng([seed, 4417])
    picks = rng.integers(len(voices), size=n)
    with atomic_dir(out) as tmp:
        (tmp / "wav").mkdir()
        rows = []
        for k, name in enumerate(voices):
            v, jobs = voice(name), []
            for i in np.flatnonzero(picks == k):
                gen = "random" if i % 2 == 0 else "sentence"
                r = np.random.default_rng([seed, int(i), 4418])
                script = random_script(r, target_duration_s) if gen == "random" else sentence_script(r, target_duration_s)[0]
                utt = f"pstr{int(i):05d}_{name}"
                segs = voice_segments([p for p, _ in script], [d for _, d in script], v, r)
                jobs.append((segs, tmp / "wav" / f"{utt}.wav", None))
                rows.append((int(i), utt, gen, name))
            say_at_16k(v, jobs)
        lines = ["utt\tgenerator\tvoice"] + [f"{u}\t{g}\t{v}" for _, u, g, v in sorted(rows)]
        (tmp / "utterances.tsv").write_text("\n".join(lines) + "\n")
    return out

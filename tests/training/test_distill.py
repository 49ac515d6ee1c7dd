"""The teacher view (training.distill): every utterance's EMA is the teacher's prediction from
its clean audio, everything else is the corpus's own, and the folder is whole or absent."""

import json

import numpy as np
import pytest

from artic_sim.errors import DataError, OutputError


def test_teacher_view_holds_the_teachers_prediction_for_every_utterance(tmp_path, tiny_multi_corpus):
    from artic_sim.corpora.corpus import open_corpus
    from artic_sim.inversion.predict import load_model
    from artic_sim.training.distill import write_teacher_view

    root = tiny_multi_corpus(tmp_path / "corpus")
    view = write_teacher_view(root, tmp_path / "view", "artic_sim/assets/default_model")
    c, orig, teacher = open_corpus(view), open_corpus(root), load_model("artic_sim/assets/default_model")
    for split in ("train", "validation", "test"):
        assert c.utterances(split) == orig.utterances(split)
    for u in ("vtl00000", "vtl00002"):
        np.testing.assert_allclose(c.ema_cm(u), teacher.predict_ema_cm(orig.features(u)), atol=1e-4)
        assert not np.allclose(c.ema_cm(u)[: len(orig.ema_cm(u))], orig.ema_cm(u), atol=0.1)
        assert c.wav_path(u).read_bytes() == orig.wav_path(u).read_bytes() and c.speaker(u) == orig.speaker(u)
    assert json.loads((view / "corpus.json").read_text())["teacher"].endswith("default_model")
    with pytest.raises(OutputError, match="already exists"):
        write_teacher_view(root, view, "artic_sim/assets/default_model")


def test_teacher_view_of_an_incomplete_corpus_is_refused_and_leaves_nothing(tmp_path, tiny_multi_corpus):
    from artic_sim.training.distill import write_teacher_view

    root = tiny_multi_corpus(tmp_path / "corpus")
    (root / "corpus.json").unlink()
    with pytest.raises(DataError, match="no corpus.json"):
        write_teacher_view(root, tmp_path / "view", "artic_sim/assets/default_model")
    assert not (tmp_path / "view").exists()


def test_extra_speech_joins_the_training_list_with_the_teachers_ema(tmp_path, tiny_multi_corpus):
    from artic_sim.corpora.corpus import open_corpus
    from artic_sim.inversion.predict import load_model
    from artic_sim.io.audio import write_wav
    from artic_sim.speech.features import extract
    from artic_sim.training.distill import EXTRA_SPEAKER, write_teacher_view

    root = tiny_multi_corpus(tmp_path / "corpus")
    extra = tmp_path / "extra"
    (extra / "wav").mkdir(parents=True)
    x = 0.1 * np.random.default_rng(5).standard_normal(8000)
    write_wav(extra / "wav" / "pstr00000_kal.wav", x, 16000)
    (extra / "utterances.tsv").write_text("utt\tgenerator\tvoice\npstr00000_kal\trandom\tkal\n")
    view = write_teacher_view(root, tmp_path / "view", "artic_sim/assets/default_model", extra=extra)
    c = open_corpus(view)
    assert c.utterances("train") == ["vtl00000", "pstr00000_kal"]
    assert c.utterances("test") == ["vtl00002"]
    assert c.speaker("pstr00000_kal") == EXTRA_SPEAKER and c.metadata("pstr00000_kal")["voice"] == "kal"
    teacher = load_model("artic_sim/assets/default_model")
    np.testing.assert_allclose(c.ema_cm("pstr00000_kal"), teacher.predict_ema_cm(extract(x.astype(np.float32), 16000)),
                               atol=1e-3)
    assert (root / "filesets" / "trainfiles.txt").read_text() == "vtl00000\n"  # the source corpus is untouched

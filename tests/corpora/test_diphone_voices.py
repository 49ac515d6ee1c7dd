"""Recorded-voice diphone renditions (artic_sim.corpora.diphone_voices, voices_view): every
VocalTractLab phone maps into every voice's own phone set, durations are kept, festival places
the segments where asked, and the view keeps each rendition beside its articulation."""

import json
import shutil

import numpy as np
import pytest

from artic_sim.corpora import vtl_script
from artic_sim.corpora.diphone_voices import VOICES, segments_scheme, synthesise, voice, voice_segments
from artic_sim.errors import ArticError, DataError, OutputError

needs_festival = pytest.mark.skipif(shutil.which("festival") is None,
                                    reason="festival is not installed (scripts/setup.sh installs it on Debian)")

# each voice's phone set as festival prints it: (PhoneSet.description '(phones))
PHONESETS = {
    "radio": "aa ae ah ao aw ax axr ay b ch d dh dx eh el em en er ey f g hh hv ih iy jh k l m n nx ng ow oy p r s "
             "sh t th uh uw v w y z zh pau h# brth",
    "italian": "i e E a o O u i1 e1 E1 a1 o1 O1 u1 j w p t k b d g f s S v z Z ts tS dz dZ m n J ng nf l L r #",
    "czech": "# _ a a: b c c~ ch d d~ dz dz~ e e: f g h i i: j k l m n n* n~ o o: p r r~ r~* s s~ t t~ u u: v z z~",
}
PHONESET_OF = {"kal": "radio", "ked": "radio", "pc": "italian", "lp": "italian", "machac": "czech", "dita": "czech"}


@pytest.mark.parametrize("name", sorted(VOICES))
def test_every_vocaltractlab_phone_maps_into_the_voices_phone_set(name):
    v = VOICES[name]
    assert set(vtl_script.PHONES) | {""} == set(v.phones)
    allowed = set(PHONESETS[PHONESET_OF[name]].split())
    for ph, mapped in v.phones.items():
        assert mapped is None or (1 <= len(mapped) <= 2 and set(mapped) <= allowed), (ph, mapped)


@pytest.mark.parametrize("name", sorted(VOICES))
def test_segments_keep_the_utterances_duration_and_draw_f0_around_the_voices_mean(name):
    phones = ["", "h", "aI", "ts", "@", "n", ""]
    durations = [0.12, 0.07, 0.2, 0.11, 0.08, 0.09, 0.13]
    v = VOICES[name]
    segs = voice_segments(phones, durations, v, np.random.default_rng(3))
    assert sum(d for _, d, _ in segs) == pytest.approx(sum(durations), abs=1e-12)
    f0 = [f for _, _, f in segs if f is not None]
    assert f0 and all(v.f0_hz * 2 ** (-3.6 / 12) <= f <= v.f0_hz * 2 ** (3.6 / 12) for f in f0)
    again = voice_segments(phones, durations, v, np.random.default_rng(3))
    assert again == segs  # deterministic for a seed
    if v.phones["h"] is None:  # /h/ joins the diphthong, whose halves share the sum
        assert segs[1][0] == v.phones["aI"][0] and segs[1][1] == pytest.approx((0.07 + 0.2) / 2)


def test_unknown_voice_and_phone_are_refused():
    with pytest.raises(ArticError, match="unknown diphone voice 'xx'"):
        voice("xx")
    with pytest.raises(ArticError, match="phone 'Q' has no mapping for voice kal"):
        voice_segments(["Q"], [0.1], VOICES["kal"], np.random.default_rng(0))


def test_scheme_gives_festival_one_f0_target_in_each_voiced_segment():
    text = segments_scheme([("pau", 0.1, None), ("aa", 0.2, 120.0)])
    assert text == "((pau 0.10000) (aa 0.20000 (0.1000 120.0)))"


@needs_festival
@pytest.mark.parametrize("name", sorted(VOICES))
def test_festival_places_every_segment_where_asked_and_speaks(name, tmp_path):
    from artic_sim.io.audio import read_audio

    phones = ["", "m", "a:", "l", "i:", "z", "u:", ""]
    durations = [0.15, 0.08, 0.2, 0.07, 0.18, 0.1, 0.2, 0.15]
    v = VOICES[name]
    segs = voice_segments(phones, durations, v, np.random.default_rng(0))
    (ends,) = synthesise([(segs, tmp_path / "a.wav")], v)
    np.testing.assert_allclose(ends, np.cumsum([d for _, d, _ in segs]), atol=1e-3)
    x, rate = read_audio(tmp_path / "a.wav")
    x = np.asarray(x, np.float64)
    assert abs(len(x) / rate - sum(durations)) < 0.06
    vowel = x[int(0.3 * rate):int(0.4 * rate)]  # inside /a:/
    pause = x[:int(0.05 * rate)]
    assert np.sqrt(np.mean(vowel ** 2)) > 0.01 and np.sqrt(np.mean(vowel ** 2)) > 10 * np.sqrt(np.mean(pause ** 2))


@needs_festival
def test_voices_view_keeps_each_rendition_beside_its_articulation(tmp_path, tiny_multi_corpus):
    from artic_sim.corpora.corpus import open_corpus
    from artic_sim.corpora.voices_view import write_voices_view
    from artic_sim.io.audio import read_audio

    root = tiny_multi_corpus(tmp_path / "corpus")
    view = write_voices_view(root, tmp_path / "view", train_voices=("kal", "dita"), heldout_voices=("lp",))
    c = open_corpus(view)
    assert c.utterances("train") == ["vtl00000", "vtl00000_kal", "vtl00000_dita"]
    assert c.utterances("validation") == ["vtl00001", "vtl00001_lp"]
    assert c.utterances("test") == ["vtl00002", "vtl00002_lp"]
    for utt in ("vtl00000_kal", "vtl00000_dita", "vtl00002_lp"):
        orig = utt.split("_")[0]
        np.testing.assert_array_equal(c.ema_cm(utt), c.ema_cm(orig))
        x, rate = read_audio(c.wav_path(utt))
        assert rate == 16000 and len(x) == len(read_audio(c.wav_path(orig))[0])
        assert c.speaker(utt) == c.speaker(orig) and c.metadata(utt)["voice"] == utt.split("_")[1]
        assert c.features(utt).shape[0] == c.features(orig).shape[0]
    manifest = json.loads((view / "corpus.json").read_text())
    assert manifest["voices"]["train"] == ["kal", "dita"] and manifest["voices"]["renditions"] == 4
    assert not (view / "raw").exists()
    with pytest.raises(OutputError, match="already exists"):
        write_voices_view(root, view)


def test_voices_view_refuses_a_voice_both_trained_and_held_out_and_leaves_nothing(tmp_path, tiny_multi_corpus):
    from artic_sim.corpora.voices_view import write_voices_view

    root = tiny_multi_corpus(tmp_path / "corpus")
    with pytest.raises(DataError, match="both trained and held out"):
        write_voices_view(root, tmp_path / "view", train_voices=("kal",), heldout_voices=("kal",))
    with pytest.raises(ArticError, match="unknown diphone voice"):
        write_voices_view(root, tmp_path / "view", train_voices=("kal", "nobody"))
    (root / "corpus.json").unlink()
    with pytest.raises(DataError, match="no corpus.json"):
        write_voices_view(root, tmp_path / "view")
    assert not (tmp_path / "view").exists()


def test_drawn_training_voices_give_each_utterance_k_distinct_voices():
    from artic_sim.corpora.voices_view import voices_of_training_utterances

    utts = [f"vtl{i:05d}" for i in range(40)]
    voices = ("kal", "pc", "machac", "dita")
    assert voices_of_training_utterances(utts, voices, None, 0) == {v: utts for v in voices}
    for k in (1, 2):
        said = voices_of_training_utterances(utts, voices, k, 0)
        assert all(sum(u in said[v] for v in voices) == k for u in utts)
        assert all(said[v] for v in voices)  # every voice speaks (40 draws)
        assert said == voices_of_training_utterances(utts, voices, k, 0)
    with pytest.raises(DataError, match="voices per utterance must be 1 to 4"):
        voices_of_training_utterances(utts, voices, 5, 0)


@needs_festival
def test_phone_string_renditions_are_new_speech_by_drawn_voices(tmp_path):
    from artic_sim.corpora.voices_view import write_phone_string_renditions
    from artic_sim.io.audio import read_audio

    out = write_phone_string_renditions(tmp_path / "strings", 4, voices=("kal", "lp"), seed=1, target_duration_s=0.8)
    rows = [line.split("\t") for line in (out / "utterances.tsv").read_text().splitlines()[1:]]
    assert [r[0][:9] for r in rows] == ["pstr00000", "pstr00001", "pstr00002", "pstr00003"]
    assert {r[1] for r in rows} == {"random", "sentence"} and {r[2] for r in rows} <= {"kal", "lp"}
    for utt, _, _ in rows:
        x, rate = read_audio(out / "wav" / f"{utt}.wav")
        assert rate == 16000 and 0.5 < len(x) / rate < 4.0 and np.abs(x).max() > 0.05
    assert sorted(p.name for p in (out / "wav").iterdir()) == sorted(f"{r[0]}.wav" for r in rows)
    with pytest.raises(OutputError, match="already exists"):
        write_phone_string_renditions(out, 1)

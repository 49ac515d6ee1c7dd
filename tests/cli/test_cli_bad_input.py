"""sim-animate on bad input: a one-line error naming the file and the problem, exit status 2,
and nothing written (no output folder, no temporary folder)."""

import numpy as np
import pytest

from artic_sim.cli.main import sim_animate

ONE_LINE = "error: "


@pytest.fixture
def good_features(tmp_path):
    path = tmp_path / "good.npy"
    rng = np.random.default_rng(0)
    np.save(path, np.sort(rng.uniform(0.1, 3.0, (20, 41)), axis=1).astype(np.float32))
    return path


def _fails(args, tmp_path, capsys, *expect):
    before = sorted(p.name for p in tmp_path.iterdir())
    status = sim_animate([str(a) for a in args] + ["--quiet"])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert err.startswith(ONE_LINE) and "\n" not in err, err
    for e in expect:
        assert e in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing left behind
    return err


def test_features_of_the_wrong_width(tmp_path, capsys):
    bad = tmp_path / "wide.npy"
    np.save(bad, np.zeros((20, 40), np.float32))
    _fails([bad, "--out", tmp_path / "out"], tmp_path, capsys, str(bad), "(T, 41)", "(20, 40)")


def test_features_with_nan(tmp_path, capsys):
    bad = tmp_path / "nan.npy"
    x = np.ones((20, 41), np.float32)
    x[7, 3] = np.nan
    np.save(bad, x)
    _fails([bad, "--out", tmp_path / "out"], tmp_path, capsys, str(bad), "NaN", "frame 7")


def test_features_with_zero_frames(tmp_path, capsys):
    bad = tmp_path / "empty.npy"
    np.save(bad, np.zeros((0, 41), np.float32))
    _fails([bad, "--out", tmp_path / "out"], tmp_path, capsys, str(bad), "no frames")


def test_truncated_npy(tmp_path, capsys, good_features):
    bad = tmp_path / "cut.npy"
    bad.write_bytes(good_features.read_bytes()[:100])
    _fails([bad, "--out", tmp_path / "out"], tmp_path, capsys, str(bad))


def test_a_wav_that_is_not_audio(tmp_path, capsys):
    bad = tmp_path / "speech.wav"
    bad.write_text("this is not a RIFF file\n" * 20)
    _fails([bad, "--out", tmp_path / "out"], tmp_path, capsys, str(bad))


def test_audio_option_that_is_not_audio(tmp_path, capsys, good_features):
    bad = tmp_path / "noise.wav"
    bad.write_bytes(b"\x00\x01" * 100)
    _fails([good_features, "--audio", bad, "--out", tmp_path / "out"], tmp_path, capsys,
           str(bad))


def test_missing_input(tmp_path, capsys):
    _fails([tmp_path / "nope.npy", "--out", tmp_path / "out"], tmp_path, capsys,
           str(tmp_path / "nope.npy"), "not found")


def test_unwritable_output_folder(tmp_path, capsys, good_features):
    # a regular file where the output's parent folder should be: nothing can be created
    # there, whoever runs the test (root ignores permission bits)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    _fails([good_features, "--out", blocker / "out"], tmp_path, capsys, str(blocker),
           "a file is in the way")
    _fails([good_features, "--out", blocker / "deeper" / "out"], tmp_path, capsys,
           str(blocker), "a file is in the way")
    _fails([good_features, "--out", blocker], tmp_path, capsys, str(blocker), "already exists")


def test_missing_inversion_model(tmp_path, capsys, good_features):
    missing = tmp_path / "no_model"
    _fails([good_features, "--network", missing, "--out", tmp_path / "out"], tmp_path, capsys,
           str(missing), "model folder does not exist")


def test_broken_inversion_model(tmp_path, capsys, good_features):
    broken = tmp_path / "broken_model"
    broken.mkdir()
    (broken / "config.json").write_text("{not json")
    _fails([good_features, "--network", broken, "--out", tmp_path / "out"], tmp_path, capsys,
           "config.json")


def test_missing_articulator_model(tmp_path, capsys, good_features):
    from artic_sim.training.networks import save_model
    from artic_sim.training import networks

    arch = networks.architecture("linear", 1)
    model = save_model(tmp_path / "inv", networks.build_network(arch), {
        "architecture": arch, "input_norm": {"mean": [0.0] * 41, "std": [1.0] * 41},
        "output_norm": {"mean": [0.0] * 36, "std": [1.0] * 36}})
    missing = tmp_path / "scene.xml"
    _fails([good_features, "--articulator", missing, "--network", model, "--out",
            tmp_path / "out"], tmp_path, capsys, str(missing))


def test_bad_reference_ema(tmp_path, capsys, good_features):
    ref = tmp_path / "ref.npy"
    np.save(ref, np.zeros((20, 11)))
    _fails([good_features, "--reference", ref, "--out", tmp_path / "out"], tmp_path, capsys,
           str(ref), "(T, 12)")


def test_bad_size_and_fps(tmp_path, capsys, good_features):
    _fails([good_features, "--size", "big", "--out", tmp_path / "out"], tmp_path, capsys,
           "640x480")
    _fails([good_features, "--fps", "0", "--out", tmp_path / "out"], tmp_path, capsys, "--fps")


def test_sigterm_leaves_no_half_written_output(tmp_path):
    """A run stopped by SIGTERM (a batch system's kill, `timeout`) exits 143 with a one-line
    message and removes its temporary folder, as an error or Ctrl-C does."""
    import signal
    import subprocess
    import sys
    import time

    from artic_sim.resources import examples_dir

    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "artic_sim.cli.main", "animate", str(examples_dir() / "example.wav"),
                             "--out", str(out), "--quiet"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".out.tmp-*")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before its temporary folder was seen"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err.strip() == "error: terminated", err
    assert sorted(p.name for p in tmp_path.iterdir()) == []

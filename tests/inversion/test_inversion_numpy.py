"""The numpy forward pass (artic_sim.inversion.numpy_networks) against the torch networks it mirrors
(artic_sim.training.networks): the bundled models and random-initialised ones of every kind, outputs
in cm within 1e-5; loading and predicting import no torch."""

import subprocess
import sys

import numpy as np
import pytest
import torch

from artic_sim.inversion.predict import load_model
from artic_sim.training.networks import save_model
from artic_sim.inversion.numpy_networks import KINDS, is_sequence, state_shapes
from artic_sim.resources import examples_dir
from artic_sim.training import networks

torch.set_num_threads(1)

TOL_CM = 1e-5


def _torch_targets_cm(model, features) -> np.ndarray:
    """The reference: the float32 torch module's forward, de-normalised to cm."""
    x = torch.from_numpy(model.network_inputs(features))
    with torch.no_grad():
        net = networks.torch_network(model)
        y = net(x[None])[0] if is_sequence(model.config["architecture"]) else net(x)
    return np.asarray(model.output_norm.invert(y.numpy().astype(np.float64)))


def _features(model, n, seed):
    rng = np.random.default_rng(seed)
    mean = np.asarray(model.input_norm.mean, dtype=np.float64)
    std = np.asarray(model.input_norm.std, dtype=np.float64)
    return (mean + std * rng.standard_normal((n, model.feature_spec.width))).astype(np.float32)


def test_kinds_match_the_training_networks():
    assert set(KINDS) == set(networks.KINDS)
    for arch in (networks.architecture("dnn", 3, [7, 5]), networks.architecture("ann", 1, [4]),
                 networks.architecture("linear", 2),
                 networks.architecture("bigru", 1, hidden_size=6, num_layers=3),
                 networks.architecture("conv_bigru", 1, hidden_size=6, num_layers=2, n_features=20,
                                       conv_channels=5, conv_kernel=3, conv_strides=[2]),
                 networks.architecture("conv_bigru", 1, hidden_size=4, num_layers=1, conv_strides=[]),
                 networks.architecture("tcn", 1, n_features=20, conv_channels=5, conv_strides=[2], tcn_dilations=[1, 4])):
        net = networks.build_network(arch)
        assert state_shapes(arch) == {k: tuple(v.shape) for k, v in net.state_dict().items()}


def _bundled_dirs():
    from artic_sim.resources import default_model_dir

    root = default_model_dir()
    return [root] + sorted(q.parent for q in root.glob("*/*/config.json"))


@pytest.mark.parametrize("model_dir", _bundled_dirs(), ids=lambda d: d.name)
def test_bundled_models_match_torch(model_dir):
    model = load_model(model_dir)
    feats_sets = [_features(model, 60, seed=3)]
    if model.feature_spec.width == 41:
        feats_sets.append(np.load(examples_dir() / "example_features.npy")[:150])
    for feats in feats_sets:
        got = model.predict_targets_cm(feats)
        ref = _torch_targets_cm(model, feats)
        assert got.shape == ref.shape == (len(feats), 36)
        assert np.max(np.abs(got - ref)) < TOL_CM


@pytest.mark.parametrize("arch", [
    networks.architecture("bigru", 1, hidden_size=16, num_layers=2),
    networks.architecture("bigru", 3, hidden_size=8, num_layers=1),
    networks.architecture("dnn", 5, [32, 24, 16]),
    networks.architecture("ann", 1, [20]),
    networks.architecture("linear", 3),
    networks.architecture("conv_bigru", 1, hidden_size=12, num_layers=2, n_features=40, conv_channels=16,
                          conv_kernel=5, conv_strides=[1, 2]),
    networks.architecture("conv_bigru", 1, hidden_size=8, num_layers=1, n_features=20, conv_channels=8,
                          conv_kernel=3, conv_strides=[1]),
    networks.architecture("dnn", 3, [16], n_features=20),
    networks.architecture("tcn", 1, n_features=40, conv_channels=12, conv_kernel=5, conv_strides=[1, 2],
                          tcn_dilations=[1, 2, 4, 8, 1, 3], tcn_kernel=3),
    networks.architecture("tcn", 1, n_features=20, conv_channels=8, conv_kernel=3, conv_strides=[1],
                          tcn_dilations=[2, 5], tcn_kernel=5),
], ids=lambda a: f"{a['kind']}-w{a['window_frames']}-d{a['n_features']}-{a.get('conv_strides')}")
def test_random_init_models_match_torch(arch, tmp_path):
    torch.manual_seed(7)
    net = networks.build_network(arch)
    with torch.no_grad():  # larger than the default init, so the gates saturate somewhere
        for p in net.parameters():  # (the TCN has no gates: its residual sums would only grow)
            p.mul_(3.0 if arch["kind"] != "tcn" else 1.0)
    rng = np.random.default_rng(1)
    d = arch["n_features"]
    spec = {41: None, 40: {"kind": "logmel", "n_bands": 40, "utterance_norm": True},
            20: {"kind": "mfcc", "n_bands": 40, "n_ceps": 20, "utterance_norm": False}}[d]
    cfg = {"architecture": arch, "features": spec,
           "input_norm": {"mean": rng.normal(size=d).tolist(),
                          "std": (0.5 + rng.random(d)).tolist()},
           "output_norm": {"mean": rng.normal(size=36).tolist(),
                           "std": (0.1 + rng.random(36)).tolist()}}
    save_model(tmp_path / "m", net, cfg)
    model = load_model(tmp_path / "m")
    for n in (1, 2, 3, 37, 90):
        feats = _features(model, n, seed=n)
        got = model.predict_targets_cm(feats)
        ref = _torch_targets_cm(model, feats)
        assert np.max(np.abs(got - ref)) < TOL_CM, n
    ema = model.predict_ema_cm(_features(model, 30, seed=5), use_mlpg=False)
    assert ema.shape == (30, 12) and ema.dtype == np.float32


def test_invert_command_imports_no_torch(tmp_path):
    """``artic invert`` on the bundled default model in a fresh interpreter: the EMA is
    written and neither torch nor the training package was imported."""
    feats = _features(load_model(), 80, seed=4)
    np.save(tmp_path / "f.npy", feats)
    code = ("import sys; from artic_sim.cli.main import main; rc = main(['invert', sys.argv[1], "
            "'--out', sys.argv[2]]); bad = [m for m in ('torch', 'training', 'pyrender', "
            "'matplotlib') if m in sys.modules]; print('IMPORTED', bad); sys.exit(rc)")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "f.npy"),
                           str(tmp_path / "ema.npy")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "IMPORTED []" in proc.stdout
    ema = np.load(tmp_path / "ema.npy")
    ref = load_model().predict_ema_cm(feats)
    assert ema.shape == (80, 12) and np.allclose(ema, ref, atol=1e-6)


def _tcn_ensemble(dilations_per_member, n_features=20, seed=0):
    """An InversionModel of kind ensemble over random-initialised TCNs (identity normalisation)."""
    from artic_sim.inversion.predict import InversionModel
    from artic_sim.speech.windows import Normaliser

    members = [networks.architecture("tcn", 1, n_features=n_features, conv_channels=6, conv_strides=[1, 2],
                                     tcn_dilations=d) for d in dilations_per_member]
    arch = {"kind": "ensemble", **{k: members[0][k] for k in ("window_frames", "n_features", "n_inputs", "n_outputs")},
            "members": members}
    torch.manual_seed(seed)
    net = networks.build_network(arch)
    state = {k: v.detach().numpy().copy() for k, v in net.state_dict().items()}
    assert state_shapes(arch) == {k: v.shape for k, v in state.items()}
    config = {"architecture": arch, "features": {"kind": "logmel", "n_bands": n_features}}
    ident = Normaliser(np.zeros(n_features), np.full(n_features, 0.25))
    out = Normaliser(np.zeros(36), np.full(36, 0.25))
    return InversionModel(config, state, ident, out), net


def test_ensemble_forward_is_the_mean_of_members_and_matches_torch():
    from artic_sim.inversion.numpy_networks import build_numpy_network

    model, net = _tcn_ensemble([[1, 2], [1, 4, 8]])
    x = np.random.default_rng(3).standard_normal((157, 20)).astype(np.float32)
    members = [build_numpy_network(m, {k.split(".", 2)[2]: v for k, v in model.state.items()
                                       if k.startswith(f"members.{i}.")})
               for i, m in enumerate(model.config["architecture"]["members"])]
    np.testing.assert_allclose(model.predict_normalised(x), 0.5 * (members[0](x) + members[1](x)), atol=1e-6)
    with torch.no_grad():
        ref = net(torch.from_numpy(x)[None])[0].numpy()
    np.testing.assert_allclose(model.predict_normalised(x), ref, atol=1e-5)
    with pytest.raises(ValueError, match="one trained kind"):
        state_shapes({**model.config["architecture"], "members": [model.config["architecture"]["members"][0],
                                                                  networks.architecture("linear", 1, n_features=20)]})


def test_ensemble_blocks_equal_the_whole_input():
    """The long-input path reads the widest member's receptive field around each block."""
    from artic_sim.inversion.chunked import context_frames, predict_ema_blocks, receptive_field_frames

    model, _ = _tcn_ensemble([[1, 2], [1, 4, 16]])
    members = model.config["architecture"]["members"]
    assert context_frames(model) == max(receptive_field_frames(m) for m in members) > receptive_field_frames(members[0])
    x = np.random.default_rng(4).standard_normal((1000, 20)).astype(np.float32)
    whole = model.predict_ema_cm(x)
    blocks = np.concatenate([e for _, e in predict_ema_blocks(model, lambda lo, hi: x[lo:hi], len(x), 173)])
    np.testing.assert_allclose(blocks, whole, atol=1e-5)

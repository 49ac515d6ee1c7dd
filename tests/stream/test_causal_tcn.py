"""The causal TCN (causal=True, lookahead_frames L): torch and its numpy twin agree; frame t
depends on inputs up to t + L and no further; a zero-padded batch gives each sequence its
output alone; a model folder of it trains, saves and loads."""

import numpy as np
import pytest
import torch

from artic_sim.inversion.numpy_networks import build_numpy_network, state_shapes
from artic_sim.inversion.predict import load_model
from artic_sim.training import networks
from artic_sim.training.synthetic import synthetic_utterances
from artic_sim.training.train import train_on

torch.set_num_threads(1)

ARCHS = [
    networks.architecture("tcn", 1, n_features=10, conv_channels=6, conv_strides=[1, 2], tcn_dilations=[1, 2, 4],
                          causal=True, lookahead_frames=5),
    networks.architecture("tcn", 1, n_features=10, conv_channels=6, conv_strides=[1, 2], tcn_dilations=[1, 3],
                          causal=True, lookahead_frames=0),
    networks.architecture("tcn", 1, n_features=10, conv_channels=6, conv_kernel=3, conv_strides=[1],
                          tcn_dilations=[2, 5], tcn_kernel=5, causal=True, lookahead_frames=4),
]
IDS = ["stride2-L5", "stride2-L0", "stride1-L4"]


def _net(arch, seed=0):
    torch.manual_seed(seed)
    return networks.build_network(arch).eval()


@pytest.mark.parametrize("arch", ARCHS, ids=IDS)
def test_numpy_equals_torch(arch):
    net = _net(arch)
    state = {k: v.numpy() for k, v in net.state_dict().items()}
    assert {k: tuple(v.shape) for k, v in state.items()} == state_shapes(arch)
    np_net = build_numpy_network(arch, state)
    for n in (1, 2, 7, 40, 41):
        x = np.random.default_rng(n).standard_normal((n, 10)).astype(np.float32)
        with torch.no_grad():
            ref = net(torch.from_numpy(x)[None])[0].numpy()
        got = np_net(x)
        assert got.shape == (n, 36)
        np.testing.assert_allclose(got, ref, atol=1e-5, rtol=0)


@pytest.mark.parametrize("arch", ARCHS, ids=IDS)
def test_output_sees_inputs_up_to_lookahead_only(arch):
    """Changing input frame t0 leaves outputs 0..t0 - L - 1 bit-identical and changes t0 - L
    or (stride 2: an output step's second frame sees the step's inputs only) t0 - L + 1."""
    net, la = _net(arch), arch["lookahead_frames"]
    x = torch.randn(1, 60, 10)
    with torch.no_grad():
        base = net(x)[0]
        for t0 in (20, 31, 50):
            x2 = x.clone()
            x2[0, t0] += 3.0
            out = net(x2)[0]
            assert torch.equal(out[: t0 - la], base[: t0 - la])
            assert not torch.allclose(out[t0 - la : t0 - la + 2], base[t0 - la : t0 - la + 2])


@pytest.mark.parametrize("arch", ARCHS[:1], ids=IDS[:1])
def test_padded_batch_equals_each_sequence_alone(arch):
    net = _net(arch)
    xs = [torch.randn(n, 10) for n in (13, 30, 7, 8)]
    batch = torch.nn.utils.rnn.pad_sequence(xs, batch_first=True)
    with torch.no_grad():
        out = net(batch, torch.tensor([len(x) for x in xs]))
        for i, x in enumerate(xs):
            assert torch.allclose(out[i, : len(x)], net(x[None])[0], atol=1e-6)


def test_causal_is_a_tcn_option_only():
    with pytest.raises(ValueError):
        networks.architecture("conv_bigru", 1, causal=True)
    with pytest.raises(ValueError):
        networks.architecture("tcn", 1, causal=True, lookahead_frames=-1)
    assert "causal" not in networks.architecture("tcn", 1)  # non-causal configs unchanged


def test_causal_tcn_trains_and_loads(tmp_path):
    train, valid = synthetic_utterances(8, 120, seed=1), synthetic_utterances(2, 120, seed=2)
    cfg = {"kind": "tcn", "conv_channels": 12, "conv_strides": [1, 2], "tcn_dilations": [1, 2, 4],
           "causal": True, "lookahead_frames": 6, "seed": 0,
           "finetune": {"epochs": 4, "learning_rate": 0.01, "batch_size": 4, "chunk_frames": 60}}
    out = train_on(cfg, train, valid, tmp_path / "m", device="cpu", log=lambda m: None)
    assert out["architecture"]["causal"] is True and out["architecture"]["lookahead_frames"] == 6
    hist = out["training"]["history"]
    assert hist[-1]["loss"] < hist[0]["loss"]
    model = load_model(tmp_path / "m")
    feats = valid[0].features
    net = networks.torch_network(model)
    with torch.no_grad():
        ref = net(torch.from_numpy(model.network_inputs(feats))[None])[0].numpy()
    np.testing.assert_allclose(model.predict_normalised(model.network_inputs(feats)), ref, atol=1e-5)

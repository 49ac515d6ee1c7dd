"""The inversion networks (architecture only; no training loop here).

Every network maps normalised acoustic input to normalised 36-dim targets
[static 12 | delta 12 | delta-delta 12] and is described by a JSON-ready
``architecture`` dict, from which :func:`build_network` rebuilds it (used by
``artic_sim.inversion.predict`` to load a model folder).

- ``MLP`` (kind "dnn" or "ann"): sigmoid hidden layers + a linear output layer on a
  context window of ``window_frames`` x 41 inputs, one output frame per window (the paper).
- ``BiGRU`` (kind "bigru"): a bidirectional GRU over the whole utterance on per-frame
  features (optionally a small context window), a linear layer per frame.
- ``ConvBiGRU`` (kind "conv_bigru"): a convolutional front end (1-D convolutions over time,
  ReLU, the last ones optionally with stride 2: the recurrent part runs at 100 Hz), a
  bidirectional GRU, and a linear layer giving ``stride`` output frames per recurrent step
  (so the output is back at 200 Hz, cropped to T).
- ``TCN`` (kind "tcn"): the same convolutional front end, then residual blocks of dilated
  1-D convolutions (h + ReLU(conv_d(h)), non-causal, dilations doubling) and the same
  ``stride`` frames per step output; no recurrence, so it trains several times faster than a
  GRU on a CPU. With ``causal`` (architecture keys ``causal``, ``lookahead_frames`` L) every
  convolution is left-padded (k - 1) d, so the core's frame t depends on inputs 0..t only,
  and the output is that core delayed by L frames: the input gets L zero frames (the
  normalised mean) appended and output frame t is the core's frame t + L, so frame t sees
  inputs up to t + L and no further (with stride 2 the second frame of a step sees only its
  step's inputs: up to t + L - 1 for odd t + L) (the streaming model, ``artic_sim.stream``).
- ``Linear`` (kind "linear"): the linear-regression baseline on the same windows.
- ``Ensemble`` (kind "ensemble"): the mean of trained members' outputs, all of one kind
  (built by ``artic_sim.training.ensemble`` from trained models, never trained as a whole
  except by an adaptation fine-tune); it takes its members' input shapes.

Shapes: MLP/Linear take (N, window_frames * D) -> (N, 36); BiGRU and ConvBiGRU take
(B, T, D) -> (B, T, 36). D is the feature width (41 LSFs + gain, or the log-mel / MFCC
width; ``artic_sim.speech.spectral.FeatureSpec.width``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from artic_sim.conventions import N_FEATURES, N_TARGET
from artic_sim.errors import PathLike
from artic_sim.inversion.numpy_networks import ENSEMBLE_KIND, is_sequence
from artic_sim.inversion.predict import CONFIG_NAME, FORMAT, VERSION, WEIGHTS_NAME, write_json_atomic
from artic_sim.io.atomic import atomic_file

FRAME_KINDS = ("dnn", "ann", "linear")  # one output frame per context window
SEQUENCE_KINDS = ("bigru", "conv_bigru", "tcn")
KINDS = FRAME_KINDS + SEQUENCE_KINDS  # the kinds `artic train` trains


class MLP(nn.Module):
    """Sigmoid MLP: inputs -> hidden[0] -> ... -> hidden[-1] -> linear n_outputs."""

    def __init__(self, n_inputs: int, hidden: list[int], n_outputs: int = N_TARGET):
        super().__init__()
        sizes = [n_inputs] + list(hidden)
        self.hidden_layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        self.output_layer = nn.Linear(sizes[-1], n_outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self.hidden_layers:
            x = torch.sigmoid(layer(x))
        return self.output_layer(x)

    @torch.no_grad()
    def load_rbm_weights(self, rbms) -> None:
        """Initialise the hidden layers from a pre-trained RBM stack (bottom first):
        layer i gets W_i^T and the hidden biases c_i (the DBN initialisation)."""
        if len(rbms) != len(self.hidden_layers):
            raise ValueError(f"{len(rbms)} RBMs for {len(self.hidden_layers)} hidden layers")
        for layer, rbm in zip(self.hidden_layers, rbms):
            if tuple(layer.weight.shape) != tuple(rbm.W.T.shape):
                raise ValueError(f"RBM shape {tuple(rbm.W.shape)} does not fit layer {tuple(layer.weight.shape)}")
            layer.weight.copy_(rbm.W.T)
            layer.bias.copy_(rbm.c_hidden)


@torch.no_grad()
def init_random(net: MLP, generator: torch.Generator, scheme: str = "xavier") -> None:
    """Random initialisation of an MLP (the ANN baseline; the DNN's hidden layers are then
    overwritten by the RBMs): "xavier" = Glorot uniform weights, zero biases; "torch" = the
    torch default (kept as is)."""
    if scheme == "torch":
        return
    if scheme != "xavier":
        raise ValueError(f"unknown init scheme {scheme!r}")
    for layer in list(net.hidden_layers) + [net.output_layer]:
        fan_in, fan_out = layer.weight.shape[1], layer.weight.shape[0]
        bound = (6.0 / (fan_in + fan_out)) ** 0.5
        layer.weight.copy_(torch.rand(layer.weight.shape, generator=generator) * 2 * bound - bound)
        layer.bias.zero_()


class BiGRU(nn.Module):
    """Bidirectional GRU over an utterance, then a per-frame linear layer to n_outputs."""

    def __init__(self, n_inputs: int, hidden_size: int, num_layers: int, n_outputs: int = N_TARGET,
                 dropout: float = 0.0):
        super().__init__()
        self.gru = nn.GRU(n_inputs, hidden_size, num_layers=num_layers, batch_first=True,
                          bidirectional=True, dropout=dropout if num_layers > 1 else 0.0)
        self.output_layer = nn.Linear(2 * hidden_size, n_outputs)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """x (B, T, n_inputs) -> (B, T, n_outputs); lengths (B,) for padded batches."""
        if lengths is None:
            y, _ = self.gru(x)
        else:
            packed = nn.utils.rnn.pack_padded_sequence(x, lengths.cpu(), batch_first=True,
                                                       enforce_sorted=False)
            y, _ = self.gru(packed)
            y, _ = nn.utils.rnn.pad_packed_sequence(y, batch_first=True, total_length=x.shape[1])
        return self.output_layer(y)


def _add_front_end(net: nn.Module, n_inputs: int, conv_channels: int, conv_kernel: int,
                   conv_strides: list[int], causal: bool = False) -> int:
    """The conv front end of :class:`ConvBiGRU` and :class:`TCN` on ``net`` (``strides``,
    ``stride``, ``convs``: the state_dict names the numpy forward pass reads); returns its
    output width. ``causal``: no built-in padding (the causal forward left-pads itself)."""
    net.strides = [int(s) for s in conv_strides]
    net.stride = int(np.prod(net.strides)) if net.strides else 1
    widths = [n_inputs] + [conv_channels] * len(net.strides)
    pad = 0 if causal else conv_kernel // 2
    net.convs = nn.ModuleList(nn.Conv1d(a, b, conv_kernel, stride=s, padding=pad)
                              for a, b, s in zip(widths[:-1], widths[1:], net.strides))
    return widths[-1]


def _causal_conv(conv: nn.Conv1d, h: torch.Tensor) -> torch.Tensor:
    """conv on h (B, C, T) left-padded with dilation (k - 1) zeros: output step j sees
    inputs up to j * stride (ceil(T / stride) steps)."""
    left = conv.dilation[0] * (conv.kernel_size[0] - 1)
    return conv(nn.functional.pad(h, (left, 0)))


def _front_end_forward(net: nn.Module, x: torch.Tensor, lengths: torch.Tensor | None):
    """x (B, T, n_inputs) through the front end -> (h (B, C, T'), lens (B,), mask (B, 1, T')
    or None without ``lengths``). In a padded batch each convolution's output is zeroed
    beyond its sequence's length."""
    b, t, _ = x.shape
    h = x.transpose(1, 2)
    lens = lengths.cpu() if lengths is not None else torch.full((b,), t)
    mask = None
    for conv, s in zip(net.convs, net.strides):
        h = torch.relu(conv(h))
        lens = (lens + s - 1) // s  # odd kernel, padding k // 2: ceil(len / s)
        if lengths is not None:
            mask = (torch.arange(h.shape[2])[None, :] < lens[:, None])[:, None, :].to(h.device, h.dtype)
            h = h * mask
    return h, lens, mask


class ConvBiGRU(nn.Module):
    """Conv front end -> BiGRU -> linear to ``stride`` x n_outputs per recurrent step.

    Convolution i: Conv1d(kernel k, padding k // 2, stride s_i) + ReLU; the total stride S is
    the product of the s_i (1 or 2). In a padded batch each convolution's output is zeroed
    beyond its sequence's length, so every sequence is computed exactly as alone (zero
    padding at both ends, as at inference)."""

    def __init__(self, n_inputs: int, conv_channels: int, conv_kernel: int, conv_strides: list[int],
                 hidden_size: int, num_layers: int, n_outputs: int = N_TARGET):
        super().__init__()
        width = _add_front_end(self, n_inputs, conv_channels, conv_kernel, conv_strides)
        self.gru = nn.GRU(width, hidden_size, num_layers=num_layers, batch_first=True, bidirectional=True)
        self.output_layer = nn.Linear(2 * hidden_size, self.stride * n_outputs)
        self.n_outputs = n_outputs

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        """x (B, T, n_inputs) -> (B, T, n_outputs); lengths (B,) for padded batches."""
        b, t, _ = x.shape
        h, lens, _ = _front_end_forward(self, x, lengths)
        h = h.transpose(1, 2)
        if lengths is None:
            y, _ = self.gru(h)
        else:
            packed = nn.utils.rnn.pack_padded_sequence(h, lens, batch_first=True, enforce_sorted=False)
            y, _ = self.gru(packed)
            y, _ = nn.utils.rnn.pad_packed_sequence(y, batch_first=True, total_length=h.shape[1])
        y = self.output_layer(y).reshape(b, -1, self.n_outputs)  # step j -> frames S j .. S j + S - 1
        return y[:, :t]


class TCN(nn.Module):
    """Conv front end (as :class:`ConvBiGRU`) -> residual dilated convolutions -> linear to
    ``stride`` x n_outputs per step. Padded batches are masked after every convolution.

    ``causal``: left-padded convolutions and the output delayed by ``lookahead_frames`` (see
    the module docstring); no masking is needed then, since a sequence's zero padding in a
    batch is exactly the zero frames appended to it alone, and later frames never reach
    earlier outputs."""

    def __init__(self, n_inputs: int, conv_channels: int, conv_kernel: int, conv_strides: list[int],
                 dilations: list[int], block_kernel: int = 3, n_outputs: int = N_TARGET,
                 causal: bool = False, lookahead_frames: int = 0):
        super().__init__()
        self.causal, self.lookahead_frames = bool(causal), int(lookahead_frames)
        width = _add_front_end(self, n_inputs, conv_channels, conv_kernel, conv_strides, self.causal)
        pad = (lambda d: 0) if self.causal else (lambda d: int(d) * (block_kernel // 2))
        self.blocks = nn.ModuleList(nn.Conv1d(width, width, block_kernel, dilation=int(d), padding=pad(d))
                                    for d in dilations)
        self.output_layer = nn.Linear(width, self.stride * n_outputs)
        self.n_outputs = n_outputs

    def _causal_forward(self, x: torch.Tensor) -> torch.Tensor:
        b, t, _ = x.shape
        h = nn.functional.pad(x.transpose(1, 2), (0, self.lookahead_frames))
        for conv in self.convs:
            h = torch.relu(_causal_conv(conv, h))
        for block in self.blocks:
            h = h + torch.relu(_causal_conv(block, h))
        y = self.output_layer(h.transpose(1, 2)).reshape(b, -1, self.n_outputs)
        return y[:, self.lookahead_frames : self.lookahead_frames + t]

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        if self.causal:
            return self._causal_forward(x)
        b, t, _ = x.shape
        h, _, mask = _front_end_forward(self, x, lengths)
        for block in self.blocks:
            h = h + torch.relu(block(h))
            if mask is not None:
                h = h * mask
        y = self.output_layer(h.transpose(1, 2)).reshape(b, -1, self.n_outputs)
        return y[:, :t]


class Linear(nn.Module):
    """Linear regression from a context window to the targets."""

    def __init__(self, n_inputs: int, n_outputs: int = N_TARGET):
        super().__init__()
        self.output_layer = nn.Linear(n_inputs, n_outputs)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.output_layer(x)


class Ensemble(nn.Module):
    """The mean of the members' outputs; sequence members get the batch's ``lengths``."""

    def __init__(self, members: list[nn.Module], sequence: bool):
        super().__init__()
        self.members = nn.ModuleList(members)
        self.sequence = bool(sequence)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        if self.sequence:
            outs = [m(x, lengths) for m in self.members]
        else:
            outs = [m(x) for m in self.members]
        return torch.stack(outs).mean(dim=0)


def architecture(kind: str, window_frames: int, hidden: list[int] | None = None,
                 hidden_size: int = 128, num_layers: int = 2, n_features: int = N_FEATURES,
                 conv_channels: int = 128, conv_kernel: int = 5, conv_strides: list[int] | None = None,
                 tcn_dilations: list[int] | None = None, tcn_kernel: int = 3, causal: bool = False,
                 lookahead_frames: int = 0) -> dict:
    """The JSON-ready architecture dict of a network kind (n_features: the input width;
    ``causal`` and ``lookahead_frames`` for the TCN only, recorded only when causal)."""
    if kind not in KINDS:
        raise ValueError(f"unknown network kind {kind!r} (expected one of {', '.join(KINDS)})")
    arch = {"kind": kind, "window_frames": int(window_frames), "n_features": int(n_features),
            "n_inputs": int(window_frames) * int(n_features), "n_outputs": N_TARGET}
    if kind in ("dnn", "ann"):
        arch.update(hidden=[int(h) for h in (hidden or [])], activation="sigmoid")
    elif kind == "bigru":
        arch.update(hidden_size=int(hidden_size), num_layers=int(num_layers))
    elif kind in ("conv_bigru", "tcn"):
        strides = [1, 2] if conv_strides is None else [int(s) for s in conv_strides]
        if int(conv_kernel) % 2 != 1 or any(s not in (1, 2) for s in strides) or int(np.prod(strides or [1])) > 2:
            raise ValueError(f"conv_bigru needs an odd kernel and strides of 1 or 2 with product <= 2, "
                             f"got kernel {conv_kernel}, strides {strides}")
        arch.update(conv_channels=int(conv_channels), conv_kernel=int(conv_kernel), conv_strides=strides)
        if kind == "conv_bigru":
            arch.update(hidden_size=int(hidden_size), num_layers=int(num_layers))
        else:
            dil = [1, 2, 4, 8, 16, 1, 2, 4, 8, 16] if tcn_dilations is None else [int(d) for d in tcn_dilations]
            if int(tcn_kernel) % 2 != 1 or not strides or any(d < 1 for d in dil):
                raise ValueError(f"tcn needs an odd block kernel, a front end and dilations >= 1, got "
                                 f"{tcn_kernel}, {strides}, {dil}")
            arch.update(tcn_dilations=dil, tcn_kernel=int(tcn_kernel))
            if causal:
                if int(lookahead_frames) < 0:
                    raise ValueError(f"lookahead_frames must be >= 0, got {lookahead_frames}")
                arch.update(causal=True, lookahead_frames=int(lookahead_frames))
    if causal and kind != "tcn":
        raise ValueError(f"causal is a tcn option, not one of {kind!r}")
    return arch


def build_network(arch: dict) -> nn.Module:
    """Rebuild the (untrained) network described by an architecture dict."""
    kind = arch["kind"]
    n_in, n_out = int(arch["n_inputs"]), int(arch["n_outputs"])
    if kind == ENSEMBLE_KIND:

        return Ensemble([build_network(m) for m in arch["members"]], is_sequence(arch))
    if kind in ("dnn", "ann"):
        return MLP(n_in, [int(h) for h in arch["hidden"]], n_out)
    if kind == "bigru":
        return BiGRU(n_in, int(arch["hidden_size"]), int(arch["num_layers"]), n_out)
    if kind == "conv_bigru":
        return ConvBiGRU(n_in, int(arch["conv_channels"]), int(arch["conv_kernel"]),
                         [int(x) for x in arch["conv_strides"]], int(arch["hidden_size"]),
                         int(arch["num_layers"]), n_out)
    if kind == "tcn":
        return TCN(n_in, int(arch["conv_channels"]), int(arch["conv_kernel"]), [int(x) for x in arch["conv_strides"]],
                   [int(d) for d in arch["tcn_dilations"]], int(arch["tcn_kernel"]), n_out,
                   bool(arch.get("causal", False)), int(arch.get("lookahead_frames", 0)))
    if kind == "linear":
        return Linear(n_in, n_out)
    raise ValueError(f"unknown network kind {kind!r}")


def torch_network(model) -> nn.Module:
    """The torch module (eval mode, CPU) of a loaded ``InversionModel``: the reference for
    its numpy forward pass, and the start of a fine-tune."""
    net = build_network(model.config["architecture"])
    net.load_state_dict({k: torch.from_numpy(np.array(v, dtype=np.float32))
                         for k, v in model.state.items()})
    net.eval()
    return net


def save_model(model_dir: PathLike, network, config: dict) -> Path:
    """Write ``model.safetensors`` and ``config.json`` into model_dir, each atomically
    (temporary file, then rename; weights first, so a config never names absent weights).

    network: a torch module whose state_dict matches ``config["architecture"]``."""
    from safetensors.torch import save_file

    root = Path(model_dir)
    root.mkdir(parents=True, exist_ok=True)
    config = dict(config, format=FORMAT, version=VERSION)
    state = {k: v.detach().to("cpu", dtype=torch.float32).contiguous()
             for k, v in network.state_dict().items()}

    with atomic_file(root / WEIGHTS_NAME, suffix=".safetensors") as tmp:
        save_file(state, str(tmp))
    write_json_atomic(root / CONFIG_NAME, config)
    return root

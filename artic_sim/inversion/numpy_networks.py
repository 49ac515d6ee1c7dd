"""The inversion networks' forward pass in numpy (inference without torch).

The same networks as ``artic_sim.training.networks`` (which defines and trains them in torch), run
from the same ``model.safetensors`` state (the torch ``state_dict`` names and shapes), so
``sim-animate`` and ``artic invert`` never import torch:

- kind "dnn" / "ann" (``MLP``): sigmoid hidden layers, then a linear output layer;
  (N, window_frames * 41) -> (N, 36).
- kind "linear": one linear layer; (N, window_frames * 41) -> (N, 36).
- kind "bigru" (``BiGRU``): a bidirectional GRU (torch's gate equations and gate order
  r, z, n) over the utterance, then a per-frame linear layer; (T, n_inputs) -> (T, 36).
- kind "conv_bigru" (``ConvBiGRU``): 1-D convolutions over time (zero padding k // 2,
  stride 1 or 2, ReLU), the BiGRU above at the reduced rate, a linear layer giving
  ``stride`` frames per step, cropped to T; (T, n_inputs) -> (T, 36).
- kind "tcn" (``TCN``): the same front end, residual blocks h + ReLU(conv_d(h)) of dilated
  convolutions (zero padding d (k // 2)), the same output layer; (T, n_inputs) -> (T, 36).
  A causal TCN (architecture ``causal``, ``lookahead_frames`` L) left-pads every convolution
  by d (k - 1) zeros and reads its input with L zero frames appended, output frame t being
  the core's frame t + L (``artic_sim.stream`` runs the same network frame by frame).
- kind "ensemble" (``Ensemble``): members of one trained kind (architecture ``members``, each
  a member's architecture dict) reading the same inputs; the output is the mean of the
  members' normalised outputs. Their weights are stored under ``members.<i>.``
  (``artic_sim.training.ensemble`` builds one from trained models with the same
  normalisation, so the mean in normalised units is the mean in cm).

Computed in float32 like torch (float64 would cost 3x per GRU step): the outputs agree
with the torch forward to float32 rounding, ~1e-6 cm on the bundled models
(tests/test_inversion_numpy.py checks < 1e-5 cm).
Inputs and outputs are normalised units (``artic_sim.speech.windows.Normaliser``).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

FRAME_KINDS = ("dnn", "ann", "linear")  # one output frame per context window
SEQUENCE_KINDS = ("bigru", "conv_bigru", "tcn")
KINDS = FRAME_KINDS + SEQUENCE_KINDS  # equal to artic_sim.training.networks.KINDS (tested)
ENSEMBLE_KIND = "ensemble"  # built from trained models, not trained itself
LOADABLE_KINDS = KINDS + (ENSEMBLE_KIND,)
DTYPE = np.float32  # as torch computes


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """Logistic function without overflow: 0.5 (1 + tanh(x / 2))."""
    y = np.tanh(0.5 * x)
    y += 1.0
    y *= 0.5
    return y


def base_kind(arch: Mapping) -> str:
    """The trained kind of a network: its own, or its members' for an ensemble
    (ValueError for an empty ensemble, or one whose members differ in kind)."""
    if arch["kind"] != ENSEMBLE_KIND:
        return arch["kind"]
    kinds = {m["kind"] for m in arch["members"]}
    if len(kinds) != 1 or ENSEMBLE_KIND in kinds:
        raise ValueError(f"an ensemble needs members of one trained kind, got {sorted(kinds) or 'none'}")
    return kinds.pop()


def is_sequence(arch: Mapping) -> bool:
    """Whether the network reads a whole (T, n_inputs) sequence (else one frame per row)."""
    return base_kind(arch) in SEQUENCE_KINDS


def _ensemble_shapes(arch: Mapping) -> dict[str, tuple[int, ...]]:
    """The members' state shapes under ``members.<i>.``, each member reading the ensemble's
    inputs and giving its outputs."""
    base_kind(arch)
    shapes = {}
    for i, member in enumerate(arch["members"]):
        for key in ("window_frames", "n_features", "n_inputs", "n_outputs"):
            if int(member[key]) != int(arch[key]):
                raise ValueError(f"ensemble member {i} has {key} {member[key]}, the ensemble {arch[key]}")
        shapes.update({f"members.{i}.{k}": v for k, v in state_shapes(member).items()})
    return shapes


def state_shapes(arch: Mapping) -> dict[str, tuple[int, ...]]:
    """The torch ``state_dict`` names and shapes of the network an architecture dict
    describes (``artic_sim.training.networks.architecture``); KeyError/ValueError if it is malformed."""
    kind = arch["kind"]
    if kind == ENSEMBLE_KIND:
        return _ensemble_shapes(arch)
    n_in, n_out = int(arch["n_inputs"]), int(arch["n_outputs"])
    if kind in ("dnn", "ann"):
        sizes = [n_in] + [int(h) for h in arch["hidden"]]
        if any(s <= 0 for s in sizes):
            raise ValueError(f"layer sizes must be positive, got {sizes}")
        shapes = {}
        for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
            shapes[f"hidden_layers.{i}.weight"] = (b, a)
            shapes[f"hidden_layers.{i}.bias"] = (b,)
        shapes["output_layer.weight"] = (n_out, sizes[-1])
        shapes["output_layer.bias"] = (n_out,)
        return shapes
    if kind == "linear":
        return {"output_layer.weight": (n_out, n_in), "output_layer.bias": (n_out,)}
    if kind == "tcn":
        c, k, strides = int(arch["conv_channels"]), int(arch["conv_kernel"]), [int(s) for s in arch["conv_strides"]]
        kb, dil = int(arch["tcn_kernel"]), [int(d) for d in arch["tcn_dilations"]]
        if c <= 0 or k % 2 != 1 or kb % 2 != 1 or not strides or any(s not in (1, 2) for s in strides) or any(d < 1 for d in dil):
            raise ValueError(f"bad tcn: channels {c}, kernels {k}/{kb}, strides {strides}, dilations {dil}")
        shapes = {}
        for i in range(len(strides)):
            shapes[f"convs.{i}.weight"] = (c, n_in if i == 0 else c, k)
            shapes[f"convs.{i}.bias"] = (c,)
        for i in range(len(dil)):
            shapes[f"blocks.{i}.weight"] = (c, c, kb)
            shapes[f"blocks.{i}.bias"] = (c,)
        s_out = int(np.prod(strides))
        shapes["output_layer.weight"] = (s_out * n_out, c)
        shapes["output_layer.bias"] = (s_out * n_out,)
        return shapes
    if kind in SEQUENCE_KINDS:
        h, layers = int(arch["hidden_size"]), int(arch["num_layers"])
        if h <= 0 or layers <= 0:
            raise ValueError(f"hidden_size and num_layers must be positive, got {h}, {layers}")
        shapes, gru_in, n_steps_out = {}, n_in, 1
        if kind == "conv_bigru":
            c, k, strides = int(arch["conv_channels"]), int(arch["conv_kernel"]), [int(s) for s in arch["conv_strides"]]
            if c <= 0 or k <= 0 or k % 2 != 1 or any(s not in (1, 2) for s in strides):
                raise ValueError(f"bad conv_bigru front end: channels {c}, kernel {k}, strides {strides}")
            for i in range(len(strides)):
                shapes[f"convs.{i}.weight"] = (c, n_in if i == 0 else c, k)
                shapes[f"convs.{i}.bias"] = (c,)
            gru_in = c if strides else n_in
            n_steps_out = int(np.prod(strides)) if strides else 1
        for layer in range(layers):
            width = gru_in if layer == 0 else 2 * h
            for sfx in ("", "_reverse"):
                shapes[f"gru.weight_ih_l{layer}{sfx}"] = (3 * h, width)
                shapes[f"gru.weight_hh_l{layer}{sfx}"] = (3 * h, h)
                shapes[f"gru.bias_ih_l{layer}{sfx}"] = (3 * h,)
                shapes[f"gru.bias_hh_l{layer}{sfx}"] = (3 * h,)
        shapes["output_layer.weight"] = (n_steps_out * n_out, 2 * h)
        shapes["output_layer.bias"] = (n_steps_out * n_out,)
        return shapes
    raise ValueError(f"unknown network kind {kind!r}")


def _f64(state: Mapping, name: str) -> np.ndarray:
    return np.ascontiguousarray(state[name], dtype=DTYPE)


class NumpyMLP:
    """Sigmoid MLP (kinds "dnn", "ann") or, with no hidden layers, the linear baseline.

    ``forward(x (N, n_inputs)) -> (N, n_outputs)``, normalised units."""

    def __init__(self, state: Mapping, n_hidden: int):
        # transposed once, so each layer is x @ W^T + b as one matmul
        self.hidden = [(_f64(state, f"hidden_layers.{i}.weight").T.copy(),
                        _f64(state, f"hidden_layers.{i}.bias")) for i in range(n_hidden)]
        self.out_weight_t = _f64(state, "output_layer.weight").T.copy()
        self.out_bias = _f64(state, "output_layer.bias")

    def forward(self, x: np.ndarray) -> np.ndarray:
        h = np.asarray(x, dtype=DTYPE)
        for w_t, b in self.hidden:
            h = h @ w_t
            h += b
            h = _sigmoid(h)
        y = h @ self.out_weight_t
        y += self.out_bias
        return y

    __call__ = forward


class NumpyBiGRU:
    """Bidirectional multi-layer GRU with torch's equations (gates r, z, n)::

        r = s(W_ir x + b_ir + W_hr h + b_hr)     z = s(W_iz x + b_iz + W_hz h + b_hz)
        n = tanh(W_in x + b_in + r (W_hn h + b_hn))     h' = (1 - z) n + z h

    from h = 0 at both ends, then a linear layer on [forward | backward] per frame.
    ``forward(x (T, n_inputs)) -> (T, n_outputs)``, normalised units."""

    def __init__(self, state: Mapping, hidden_size: int, num_layers: int):
        self.hidden_size = int(hidden_size)
        self.layers = []
        for layer in range(int(num_layers)):
            names = [f"l{layer}", f"l{layer}_reverse"]  # direction 0 forward, 1 backward
            w_ih_t = np.stack([_f64(state, f"gru.weight_ih_{n}").T for n in names])  # (2, in, 3H)
            b_ih = np.stack([_f64(state, f"gru.bias_ih_{n}") for n in names])  # (2, 3H)
            w_hh_t = np.stack([_f64(state, f"gru.weight_hh_{n}").T for n in names])  # (2, H, 3H)
            b_hh = np.stack([_f64(state, f"gru.bias_hh_{n}") for n in names])  # (2, 3H)
            self.layers.append((w_ih_t, b_ih, np.ascontiguousarray(w_hh_t), b_hh))
        self.out_weight_t = _f64(state, "output_layer.weight").T.copy()
        self.out_bias = _f64(state, "output_layer.bias")

    def _layer(self, x: np.ndarray, w_ih_t, b_ih, w_hh_t, b_hh) -> np.ndarray:
        """One bidirectional layer: x (T, in) -> (T, 2H) = [forward | backward]."""
        n_t, H = len(x), self.hidden_size
        gi = np.matmul(x[None], w_ih_t) + b_ih[:, None, :]  # (2, T, 3H)
        gi[1] = gi[1][::-1].copy()  # the backward direction reads the utterance reversed
        h = np.zeros((2, 1, H), dtype=DTYPE)
        out = np.empty((2, n_t, H), dtype=DTYPE)
        for t in range(n_t):
            gh = np.matmul(h, w_hh_t)  # (2, 1, 3H)
            gh += b_hh[:, None, :]
            g = gi[:, t : t + 1, :]
            rz = _sigmoid(g[..., : 2 * H] + gh[..., : 2 * H])
            n = np.tanh(g[..., 2 * H :] + rz[..., :H] * gh[..., 2 * H :])
            h = n + rz[..., H:] * (h - n)
            out[:, t] = h[:, 0]
        return np.concatenate([out[0], out[1][::-1]], axis=1)

    def forward(self, x: np.ndarray) -> np.ndarray:
        h = np.asarray(x, dtype=DTYPE)
        if h.ndim != 2:
            raise ValueError(f"BiGRU input must be (T, n_inputs), got {h.shape}")
        if len(h) == 0:
            return np.zeros((0, len(self.out_bias)))
        for params in self.layers:
            h = self._layer(h, *params)
        y = h @ self.out_weight_t
        y += self.out_bias
        return y

    __call__ = forward


def conv1d(x: np.ndarray, weight: np.ndarray, bias: np.ndarray, stride: int = 1, dilation: int = 1,
           causal: bool = False) -> np.ndarray:
    """torch.nn.Conv1d with padding dilation (k // 2) on one sequence: x (T, C_in), weight
    (C_out, C_in, k) -> (ceil(T / stride) for odd k, C_out): the sum over taps j of
    x[t stride + (j - k // 2) dilation] @ weight[:, :, j].T (zero outside the sequence).
    ``causal``: left padding dilation (k - 1) only, taps x[t stride + (j - k + 1) dilation]
    (ceil(T / stride) outputs for any k)."""
    k = weight.shape[2]
    pad = dilation * (k // 2)
    xp = np.pad(x, ((dilation * (k - 1), 0) if causal else (pad, pad), (0, 0)))
    n_out = (len(x) - 1) // stride + 1
    last = (n_out - 1) * stride + 1
    y = np.zeros((n_out, weight.shape[0]), dtype=DTYPE)
    for j in range(k):
        y += xp[j * dilation : j * dilation + last : stride] @ weight[:, :, j].T
    y += bias
    return y


class NumpyConvBiGRU:
    """Conv front end (ReLU), :class:`NumpyBiGRU` at the reduced rate, ``stride`` output
    frames per step, cropped to T. ``forward(x (T, n_inputs)) -> (T, n_outputs)``."""

    def __init__(self, state: Mapping, strides: list[int], hidden_size: int, num_layers: int):
        self.strides = [int(s) for s in strides]
        self.convs = [(_f64(state, f"convs.{i}.weight"), _f64(state, f"convs.{i}.bias"))
                      for i in range(len(self.strides))]
        self.gru = NumpyBiGRU(state, hidden_size, num_layers)

    def forward(self, x: np.ndarray) -> np.ndarray:
        h = np.asarray(x, dtype=DTYPE)
        if h.ndim != 2:
            raise ValueError(f"ConvBiGRU input must be (T, n_inputs), got {h.shape}")
        n_t = len(h)
        n_out = len(self.gru.out_bias) // int(np.prod(self.strides or [1]))
        if n_t == 0:
            return np.zeros((0, n_out))
        for (w, b), s in zip(self.convs, self.strides):
            h = np.maximum(conv1d(h, w, b, s), 0.0)
        y = self.gru(h)  # (T / S, S * n_out)
        return y.reshape(-1, n_out)[:n_t]

    __call__ = forward


class NumpyTCN:
    """Conv front end (ReLU), residual dilated blocks h + ReLU(conv_d(h)), ``stride`` output
    frames per step, cropped to T. ``forward(x (T, n_inputs)) -> (T, n_outputs)``.
    ``causal``: left-padded convolutions, output delayed by ``lookahead_frames``."""

    def __init__(self, state: Mapping, strides: list[int], dilations: list[int], causal: bool = False,
                 lookahead_frames: int = 0):
        self.strides = [int(s) for s in strides]
        self.dilations = [int(d) for d in dilations]
        self.causal, self.lookahead_frames = bool(causal), int(lookahead_frames) if causal else 0
        self.convs = [(_f64(state, f"convs.{i}.weight"), _f64(state, f"convs.{i}.bias")) for i in range(len(self.strides))]
        self.blocks = [(_f64(state, f"blocks.{i}.weight"), _f64(state, f"blocks.{i}.bias")) for i in range(len(self.dilations))]
        self.out_weight_t = _f64(state, "output_layer.weight").T.copy()
        self.out_bias = _f64(state, "output_layer.bias")
        self.n_out = len(self.out_bias) // int(np.prod(self.strides))

    def forward(self, x: np.ndarray) -> np.ndarray:
        h = np.asarray(x, dtype=DTYPE)
        if h.ndim != 2:
            raise ValueError(f"TCN input must be (T, n_inputs), got {h.shape}")
        n_t = len(h)
        if n_t == 0:
            return np.zeros((0, self.n_out))
        la = self.lookahead_frames
        if la:
            h = np.concatenate([h, np.zeros((la, h.shape[1]), dtype=DTYPE)])
        for (w, b), s in zip(self.convs, self.strides):
            h = np.maximum(conv1d(h, w, b, s, causal=self.causal), 0.0)
        for (w, b), d in zip(self.blocks, self.dilations):
            h = h + np.maximum(conv1d(h, w, b, 1, d, causal=self.causal), 0.0)
        y = h @ self.out_weight_t
        y += self.out_bias
        return y.reshape(-1, self.n_out)[la : la + n_t]

    __call__ = forward


class NumpyEnsemble:
    """The mean of its members' outputs (each a numpy network of this module).
    ``forward(x) -> (T or N, n_outputs)``, as the members take x."""

    def __init__(self, members: list):
        self.members = list(members)

    def forward(self, x: np.ndarray) -> np.ndarray:
        total = None
        for member in self.members:
            y = np.asarray(member(x), dtype=np.float64)
            total = y if total is None else total + y
        return total / len(self.members)

    __call__ = forward


def build_numpy_network(arch: Mapping, state: Mapping):
    """The numpy network of ``arch`` with the weights ``state`` (torch state_dict names,
    arrays of the shapes :func:`state_shapes` gives; checked by the caller)."""
    kind = arch["kind"]
    if kind == ENSEMBLE_KIND:
        return NumpyEnsemble([
            build_numpy_network(member, {k[len(f"members.{i}."):]: v for k, v in state.items()
                                         if k.startswith(f"members.{i}.")})
            for i, member in enumerate(arch["members"])])
    if kind in ("dnn", "ann"):
        return NumpyMLP(state, len(arch["hidden"]))
    if kind == "linear":
        return NumpyMLP(state, 0)
    if kind == "bigru":
        return NumpyBiGRU(state, int(arch["hidden_size"]), int(arch["num_layers"]))
    if kind == "conv_bigru":
        return NumpyConvBiGRU(state, arch["conv_strides"], int(arch["hidden_size"]), int(arch["num_layers"]))
    if kind == "tcn":
        return NumpyTCN(state, arch["conv_strides"], arch["tcn_dilations"], bool(arch.get("causal", False)),
                        int(arch.get("lookahead_frames", 0)))
    raise ValueError(f"unknown network kind {kind!r}")

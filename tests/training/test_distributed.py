"""Data-parallel training (artic_sim.training.distributed): two CPU processes under torchrun
(gloo), each with batch B, give the loss curve, validation curve and weights of one process
with batch 2 B, same seed (the same global batches; the loss normalised by the global batch's
frame count), to float32 summation order: relative 1e-5 on the curves, 1e-5 on the weights
(seen: 7e-8 and 1e-7; two processes with batch 2 B each, the wrong global batch, differ by 0.12
and 0.09).
Also the shard is DistributedSampler's split of each global batch."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from safetensors.numpy import load_file

from artic_sim.training.distributed import SINGLE, Context, shard

WORKER = textwrap.dedent('''
    import json, sys
    import torch
    torch.set_num_threads(1)
    from artic_sim.training.synthetic import synthetic_utterances
    from artic_sim.training.train import train_on
    from artic_sim.training import distributed
    cfg, out = json.loads(sys.argv[1]), sys.argv[2]
    # 9 whole utterances, global batch 4: batches of 4, 4, 1 (rank 1's last share is empty)
    train = synthetic_utterances(5, 90, seed=1) + synthetic_utterances(4, 70, seed=3)
    train_on(cfg, train, synthetic_utterances(2, 80, seed=2), out, device="cpu", log=lambda m: None)
    distributed.shutdown(distributed.from_environment())
''')

CONFIGS = {
    "tcn": {"kind": "tcn", "conv_channels": 8, "conv_strides": [1, 2], "tcn_dilations": [1, 2], "seed": 5,
            "finetune": {"epochs": 3, "learning_rate": 0.01, "chunk_frames": 0, "patience": 50}},
    "ann": {"kind": "ann", "window_frames": 3, "hidden": [16], "seed": 5,
            "finetune": {"epochs": 3, "learning_rate": 0.1, "patience": 50}},
}


def test_shard_is_distributed_samplers_split():
    items = list(range(9))
    assert shard(items, SINGLE) == items
    parts = [shard(items, Context(r, 3)) for r in range(3)]
    assert parts == [[0, 3, 6], [1, 4, 7], [2, 5, 8]]
    assert sorted(sum(parts, [])) == items


def _run(cmd, cfg, out, tmp_path):
    script = tmp_path / "worker.py"
    script.write_text(WORKER)
    res = subprocess.run(cmd + [str(script), json.dumps(cfg), str(out)], capture_output=True, text=True,
                         timeout=300, env={**__import__("os").environ, "OMP_NUM_THREADS": "1"})
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads((out / "config.json").read_text()), load_file(str(out / "model.safetensors"))


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(CONFIGS))
def test_two_processes_equal_one_with_twice_the_batch(kind, tmp_path):
    base = CONFIGS[kind]
    b = 2 if kind == "tcn" else 64
    one = {**base, "finetune": {**base["finetune"], "batch_size": 2 * b}}
    two = {**base, "finetune": {**base["finetune"], "batch_size": b}}
    cfg1, w1 = _run([sys.executable], one, tmp_path / "one", tmp_path)
    torchrun = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    cfg2, w2 = _run(torchrun, two, tmp_path / "two", tmp_path)
    assert cfg2["training"]["world_size"] == 2 and "world_size" not in cfg1["training"]
    h1, h2 = cfg1["training"]["history"], cfg2["training"]["history"]
    assert len(h1) == len(h2) == 3
    for key in ("loss", "validation_rmse_cm"):
        a, c = np.array([h[key] for h in h1]), np.array([h[key] for h in h2])
        np.testing.assert_allclose(c, a, rtol=1e-5, err_msg=key)
    assert h1[-1]["loss"] < h1[0]["loss"]  # it trained
    assert w1.keys() == w2.keys()
    for k in w1:
        np.testing.assert_allclose(w2[k], w1[k], atol=1e-5, rtol=0, err_msg=k)
    # one rank wrote the folder: no stray files from rank 1
    assert sorted(p.name for p in (tmp_path / "two").iterdir()) == sorted(p.name for p in (tmp_path / "one").iterdir())

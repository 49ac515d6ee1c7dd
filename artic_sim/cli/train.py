"""``artic train``: train an inversion network (DNN, ANN, BiGRU, conv-BiGRU, TCN or linear) on a corpus.

Under ``torchrun --nproc_per_node N`` it trains data-parallel (``artic_sim.training.distributed``;
recipes/ddp/README.md): rank 0 logs, prints and writes OUT."""

from __future__ import annotations

HELP = "train an inversion model (DBN-pretrained DNN, ANN, BiGRU, conv-BiGRU, TCN or linear) on a corpus"


def add_arguments(parser) -> None:
    parser.add_argument("--config", required=True, help="experiment config JSON (recipes/configs/*.json)")
    parser.add_argument("--corpus", required=True, help="corpus folder (MNGU0 or VocalTractLab layout)")
    parser.add_argument("--out", required=True, help="model folder to write (config.json + model.safetensors)")
    parser.add_argument("--device", default="auto", help="auto (GPU if present, else CPU), cpu, cuda")
    parser.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint/")
    parser.add_argument("--partial", action="store_true",
                        help="a VocalTractLab corpus still being written: use its complete utterances")
    parser.add_argument("--seed", type=int, default=None, help="override the config's seed")
    parser.add_argument("--epochs", type=int, default=None, help="override the fine-tuning epochs")
    parser.add_argument("--max-seconds", type=float, default=None,
                        help="override the fine-tuning time budget (seconds of this run)")
    parser.add_argument("--init-from", default=None, metavar="DIR",
                        help="start from this trained model's weights and normalisation (overrides the config's init_from)")
    parser.add_argument("--exclude", action="append", default=[], metavar="KEY=VALUE",
                        help="leave out utterances whose corpus metadata has KEY=VALUE, e.g. generator=random "
                             "(repeatable; added to the config's exclude)")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch CPU threads (default 1: on a shared 2-core machine 2 threads ran 30x slower)")


def run(args) -> int:
    import torch

    from artic_sim.training.train import load_config, train

    torch.set_num_threads(max(1, args.threads))
    cfg = load_config(args.config)
    if args.seed is not None:
        cfg["seed"] = args.seed
    if args.epochs is not None:
        cfg["finetune"]["epochs"] = args.epochs
    if args.max_seconds is not None:
        cfg["finetune"]["max_seconds"] = args.max_seconds
    if args.init_from is not None:
        cfg["init_from"] = args.init_from
    if args.exclude:
        from artic_sim.cli.evaluate import _pairs

        ex = {k: list(v) for k, v in (cfg.get("exclude") or {}).items()}
        for k, v in _pairs(args.exclude, "--exclude").items():
            ex.setdefault(k, []).append(v)
        cfg["exclude"] = ex
    from artic_sim.training import distributed

    config = train(cfg, args.corpus, args.out, device=args.device, resume=args.resume,
                   allow_partial=args.partial)
    ctx = distributed.from_environment()
    distributed.shutdown(ctx)
    if not ctx.is_main:
        return 0
    m = config["metrics"]["validation"]
    print(f"{args.out}: {config['architecture']['kind']}, validation RMSE {m['mean_rmse_cm']:.4f} cm "
          f"(with MLPG {m['mean_rmse_cm_mlpg']:.4f}; MLPG {'on' if config['mlpg']['enabled'] else 'off'})")
    return 0

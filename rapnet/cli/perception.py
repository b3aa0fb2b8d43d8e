"""``rapnet perception fit``: fit the brick detector's colour models to labelled images;
``rapnet perception capture``: labelled captures of the simulated cell to fit them on."""

from __future__ import annotations

import argparse

__all__ = ["register", "run_fit", "run_capture"]


def register(subparsers) -> None:
    p = subparsers.add_parser("perception", help="the classical brick detector's configuration",
                              description="Tools of the perception stage (rapnet.perception).")
    sub = p.add_subparsers(dest="perception_command", metavar="ACTION")
    f = sub.add_parser(
        "fit", help="fit colour models to labelled images",
        description=("Fit one Lab Gaussian per brick colour to the top faces of labelled bricks "
                     "(rendered bin samples: masks.png + objects.json), keep every threshold of --base, "
                     "and write the config YAML atomically."))
    f.add_argument("--data", action="append", required=True, metavar="DIR",
                   help="folder of labelled samples, or one sample (repeatable)")
    f.add_argument("--out", required=True, metavar="bricks.yaml", help="config file to write")
    f.add_argument("--base", metavar="YAML", help="config whose thresholds to keep (default: the shipped bricks.yaml)")
    f.add_argument("--per-brick", type=int, default=200, help="pixels sampled per brick (default 200)")
    f.add_argument("--classifier", action="store_true",
                   help=("fit the colour classifier instead: keep --base's colour models and learn to name each "
                         "face's median colour under its frame's gains, beside its sides' and which channels the sensor clipped "
                         "(written beside --out as .colour.npz)"))
    f.add_argument("--located", metavar="PRESET",
                   help=("with --classifier: also learn from the bricks as the pipeline locates them with this "
                         "matcher preset (e.g. luo-onnx-roi): their tops, sides and gains as it reads them"))
    f.add_argument("--rig", metavar="RIG.yaml",
                   help="with --located: the rig's calibration (default: the rig.yaml beside each sample folder)")
    f.set_defaults(func=run_fit)
    c = sub.add_parser(
        "capture", help="labelled captures of the simulated cell, for fit",
        description=("Capture the simulated cell's stereo pair once per seed (SimCell seeds SEED .. SEED+COUNT-1) "
                     "and write each as a labelled sample folder (left/right/masks.png, objects.json, meta.json) "
                     "with the rig's rig.yaml beside them: what `rapnet perception fit --data` reads, so the "
                     "colours are learnt under the cell's own light and cameras. Samples already written are kept "
                     "(run again to resume)."))
    c.add_argument("--out", required=True, metavar="DIR", help="folder to write the samples into")
    c.add_argument("--seed", type=int, default=0, help="seed of the first cell (default 0)")
    c.add_argument("--count", type=int, default=10, help="captures, one cell each (default 10)")
    c.add_argument("--cell", metavar="CELL.yaml", help="cell config (default: the simulated cell)")
    c.set_defaults(func=run_capture)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def run_fit(args: argparse.Namespace) -> int:
    from rapnet.perception.config import PerceptionConfig, default_config_path, load_perception_config, \
        save_perception_config
    from rapnet.errors import ConfigError
    from rapnet.perception.fit import fit_classifier, fit_config, scene_dirs

    base = load_perception_config(args.base) if args.base else (
        load_perception_config() if default_config_path().is_file() else PerceptionConfig())
    dirs = scene_dirs(args.data)
    if (args.located or args.rig) and not args.classifier:
        raise ConfigError("--located and --rig go with --classifier (they say what the classifier learns from)")
    if args.classifier:
        cfg = fit_classifier(dirs, base, located=args.located, calibration=args.rig, progress=True)
        what = (f"a colour classifier on {cfg.notes['classifier_faces']} faces of {len(dirs)} samples "
                f"(training accuracy {cfg.notes['classifier_train_accuracy']})")
    else:
        cfg = fit_config(dirs, base, args.per_brick)
        what = f"{len(cfg.colours)} colours on {len(dirs)} samples: {', '.join(cfg.colour_names)}"
    header = ("# Brick detector config, fitted by `rapnet perception fit` on labelled samples; lengths in mm,\n"
              "# depths in m (see rapnet.perception.config.PerceptionConfig).")
    save_perception_config(args.out, cfg, header)
    print(f"fitted {what}")
    print(f"wrote {args.out}")
    return 0


def run_capture(args: argparse.Namespace) -> int:
    from rapnet.sim.capture import write_cell_samples

    dirs = write_cell_samples(args.out, args.seed, args.count, args.cell, progress=True)
    print(f"wrote {len(dirs)} labelled captures (SimCell seeds {args.seed}..{args.seed + args.count - 1}) "
          f"and rig.yaml in {args.out}")
    print(f"fit on them: rapnet perception fit --data {args.out} --classifier --out bricks.yaml")
    return 0

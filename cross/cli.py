"""`cross` command line (SPEC section 4): train, eval, experiment, analyze, summarize, report.

Every subcommand validates its inputs before doing work; bad input prints one sentence and
exits 2; a training run stopped by a non-finite loss exits 1.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from simworld.config import ConfigError, check_out_dir, check_out_file, os_error_sentence
from simworld.dataset.errors import DatasetError

from cross.analysis.registry import analyze, check_names, doc_path
from cross.experiments.experiment import run_experiment
from cross.experiments.plan import describe_plan, plan_experiment
from cross.experiments.report import write_report
from cross.experiments.report_browser import check_report, find_chromium
from cross.experiments.reuse import index_finished_runs
from cross.experiments.summary import summarize, summarize_claims
from cross.train.config import load_train_config
from cross.train.run_folder import evaluate_run, run_data
from cross.train.trainer import TrainingError, train

SUBCOMMANDS = {
    "train": "train CROSS: cross train CONFIG --data DATASET --out RUN [--resume] [--max-steps N]",
    "eval": "evaluate a run: cross eval RUN --data DATASET --split SPLIT",
    "experiment": "run a grid of train/eval runs: cross experiment EXPERIMENT --out DIR "
                  "[--dry-run]",
    "analyze": "run analyses on a run: cross analyze RUN --data DATASET --split SPLIT "
               "--what semantics,depth,... [--max-samples N] [--out DIR]",
    "summarize": "one markdown document from experiment folders: cross summarize EXP_DIR "
                 "[EXP_DIR ...] --out docs/results.md",
    "report": "write an HTML report: cross report RUN|DIR --out FILE.html",
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cross", description="CROSS cross-view localization.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    t = sub.add_parser("train", help=SUBCOMMANDS["train"], description=SUBCOMMANDS["train"])
    t.add_argument("config", help="training YAML (scenarios/train/*.yaml)")
    t.add_argument("--data", required=True, help="dataset folder (simworld generate)")
    t.add_argument("--out", required=True, help="run folder")
    t.add_argument("--resume", action="store_true", help="continue RUN from latest.pt")
    t.add_argument("--max-steps", type=int, default=None,
                   help="stop at this step (the schedule stays the config's)")
    t.add_argument("--no-progress", action="store_true")
    e = sub.add_parser("eval", help=SUBCOMMANDS["eval"], description=SUBCOMMANDS["eval"])
    e.add_argument("run", help="run folder")
    e.add_argument("--data", default=None, help="dataset folder (default: the run's)")
    e.add_argument("--split", required=True)
    e.add_argument("--max-samples", type=int, default=None,
                   help="evaluate N samples only (the run's eval.subset: the first N, or N "
                        "spread over the split)")
    e.add_argument("--checkpoint", choices=("best", "latest"), default="best")
    e.add_argument("--search", choices=("exhaustive", "c2f"), default=None,
                   help="only the configured settings with this search")
    e.add_argument("--no-progress", action="store_true")
    x = sub.add_parser("experiment", help=SUBCOMMANDS["experiment"],
                       description=SUBCOMMANDS["experiment"])
    x.add_argument("experiment", help="experiment YAML (scenarios/experiments/*.yaml)")
    x.add_argument("--out", required=True, help="experiment folder")
    x.add_argument("--workers", type=int, default=1, help="dataset generation workers")
    x.add_argument("--no-progress", action="store_true")
    x.add_argument("--datasets", default=None,
                   help="folder of the generated datasets (default DIR/datasets); experiments "
                        "run one after another may share one")
    x.add_argument("--reuse-runs", nargs="+", default=[], metavar="EXP_DIR",
                   help="experiment folders whose finished runs are copied instead of trained "
                        "again where a run here has the same training config and dataset")
    x.add_argument("--dry-run", action="store_true",
                   help="validate every run's config and list the runs; train nothing")
    x.add_argument("--seeds", type=int, nargs="+", default=None, metavar="SEED",
                   help="run only these of the file's seeds (one folder per part; the whole "
                        "experiment then adopts the parts with --reuse-runs)")
    x.add_argument("--settings", nargs="+", default=None, metavar="NAME",
                   help="run only these settings (their run folder names, as --dry-run lists "
                        "them, e.g. supervision=weak_3dof or a variant's name)")
    x.add_argument("--dataset-names", nargs="+", default=None, metavar="NAME",
                   help="run only the runs of these of the file's datasets (their names, "
                        "e.g. kitti-like)")
    x.add_argument("--no-train", action="store_true",
                   help="leave out the runs that would have to train (neither finished in "
                        "--out nor adoptable from --reuse-runs); the others are evaluated and "
                        "summarised, the document names the ones left out")
    x.add_argument("--executor", choices=["local", "ray"], default="local",
                   help="local: one run after another here; ray: every run a Ray task with its "
                        "threads as CPUs (a GPU for cuda runs); --out must be on a filesystem "
                        "every node sees")
    x.add_argument("--ray-address", default=None,
                   help="Ray cluster (e.g. ray://head:10001 or auto; default RAY_ADDRESS, else "
                        "a local Ray instance)")
    a = sub.add_parser("analyze", help=SUBCOMMANDS["analyze"], description=SUBCOMMANDS["analyze"])
    a.add_argument("run", help="run folder")
    a.add_argument("--data", default=None, help="dataset folder (default: the run's)")
    a.add_argument("--split", required=True)
    a.add_argument("--what", required=True,
                   help="comma-separated analyses (cross/analysis/registry.py: semantics, "
                        "depth, geometry, oracle)")
    a.add_argument("--max-samples", type=int, default=None, help="analyse the first N only")
    a.add_argument("--out", default=None,
                   help="folder of NAME-SPLIT.json and NAME-SPLIT/ figures (default: RUN/analysis)")
    a.add_argument("--no-progress", action="store_true")
    m = sub.add_parser("summarize", help=SUBCOMMANDS["summarize"],
                       description=SUBCOMMANDS["summarize"])
    m.add_argument("experiments", nargs="*", metavar="EXP_DIR",
                   help="finished experiment folders, or the snapshots an earlier summary kept "
                        "beside its document (e.g. docs/results/recipe-full); folders holding "
                        "parts of one experiment (--settings / --seeds parts, a snapshot and "
                        "the part trained since) are merged into one section")
    m.add_argument("--out", required=True, help="markdown file (figures go to a folder beside it)")
    m.add_argument("--note", action="append", default=[], metavar="TEXT",
                   help="a caveat printed under the header (repeatable)")
    m.add_argument("--claims", default=None, metavar="CLAIMS_YAML",
                   help="write the claims table of this file (scenarios/claims/cross-paper.yaml) instead: "
                        "each paper claim, the testbed's figures and a verdict")
    r = sub.add_parser("report", help=SUBCOMMANDS["report"], description=SUBCOMMANDS["report"])
    r.add_argument("target", help="run folder or experiment folder")
    r.add_argument("--out", required=True, help="FILE.html (self-contained)")
    r.add_argument("--split", default=None, help="split to show (default: every evaluated one)")
    r.add_argument("--samples", type=int, default=3, help="samples drawn in detail")
    r.add_argument("--check", action="store_true",
                   help="open the page in headless Chromium: every image loads, the metrics "
                        "table is there, no console error; writes FILE.png (a screenshot)")
    return p


def _run(args) -> int:
    if args.command == "train":
        cfg = load_train_config(args.config)
        res = train(cfg, args.data, args.out, resume=args.resume, max_steps=args.max_steps,
                    progress=not args.no_progress)
        best = "n/a" if res.best_val is None else f"{res.best_val:.2f} m"
        if os.environ.get("RANK", "0") == "0":
                print(f"trained {res.run_dir} to step {res.step} ({res.stopped}); best validation "
                  f"median localization error {best}")
        return 0
    if args.command == "eval":
        if args.max_samples is not None and args.max_samples < 1:
            raise ConfigError(f"--max-samples must be at least 1, got {args.max_samples}.")
        doc = evaluate_run(args.run, args.data, args.split, max_samples=args.max_samples,
                           checkpoint=args.checkpoint, progress=not args.no_progress,
                           search=args.search)
        for s in doc["by_setting"]:
            print(f"{s['setting']:>24}: n={s['n']} loc median {s['loc_median_m']:.2f} m, "
                  f"ori median {s['ori_median_deg']:.1f} deg, R@1m {s['loc_recall']['1']:.2f}, "
                  f"{s['fps']:.1f} fps")
        print(f"wrote {args.run}/metrics-{args.split}.json")
        return 0
    if args.command == "experiment" and args.dry_run:
        print(describe_plan(plan_experiment(args.experiment, args.out, args.datasets,
                                            seeds=args.seeds, settings=args.settings,
                                            dataset_names=args.dataset_names),
                            index_finished_runs(args.reuse_runs)))
        return 0
    if args.command == "experiment":
        check_out_dir(args.out)
        out = run_experiment(args.experiment, Path(args.out).resolve(),
                             workers=args.workers, progress=not args.no_progress,
                             datasets_dir=args.datasets and Path(args.datasets).resolve(),
                             reuse_runs=args.reuse_runs,
                             executor=args.executor, ray_address=args.ray_address,
                             seeds=args.seeds, settings=args.settings,
                             no_train=args.no_train, dataset_names=args.dataset_names)
        print(f"wrote {out}/results.json and {out}/results.md")
        return 0
    if args.command == "analyze":
        return _analyze(args)
    if args.command == "summarize":
        check_out_file(args.out)
        if not args.experiments and not args.claims:
            raise ConfigError("summarize needs at least one experiment folder (or --claims).")
        if args.claims:
            path = summarize_claims(args.experiments, args.claims, args.out)
        else:
            path = summarize(args.experiments, args.out, notes=args.note)
        print(f"wrote {path}")
        return 0
    if args.command == "report":
        check_out_file(args.out)
        if args.check and find_chromium() is None:
            raise ConfigError("--check needs Chromium (Debian's 'chromium' package).")
        path = write_report(args.target, args.out, split=args.split, n_samples=args.samples)
        print(f"wrote {path}")
        if args.check:
            c = check_report(path, screenshot=path.with_suffix(".png"))
            print(f"browser check: {c.images} images, {c.metric_tables} metric tables, page "
                  f"{c.width}x{c.height} px, screenshot {c.screenshot}")
            for problem in c.problems:
                print(f"  problem: {problem}")
            return 1 if c.problems else 0
        return 0
    return 2


def _analyze(args) -> int:


    names = [n.strip() for n in args.what.split(",") if n.strip()]
    if not names:
        raise ConfigError("--what names no analysis.")
    check_names(names, "--what")
    if args.max_samples is not None and args.max_samples < 1:
        raise ConfigError(f"--max-samples must be at least 1, got {args.max_samples}.")
    run = Path(args.run)
    if not run.is_dir():
        raise ConfigError(f"{run}: no such run folder.")
    data = args.data or run_data(run)
    if data is None:
        raise ConfigError(f"{run}: no --data given and run.json names no dataset.")
    if not (Path(data) / "dataset.json").is_file():
        raise ConfigError(f"{data}: not a finished simworld dataset (no dataset.json).")
    out = Path(args.out) if args.out else run / "analysis"
    for n in names:
        doc = analyze(n, run, data, args.split, out, max_samples=args.max_samples,
                      progress=not args.no_progress)
        for row, metrics in doc["rows"].items():
            cells = ", ".join(f"{k} {v:.3f}" if v is not None else f"{k} n/a"
                              for k, v in metrics.items())
            print(f"{n} {row}: {cells}")
        print(f"wrote {doc_path(out, n, args.split)} ({len(doc['figures'])} figures)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return _run(args)
    except (ConfigError, DatasetError) as e:
        print(f"cross {args.command}: {e}", file=sys.stderr)
        return 2
    except OSError as e:   # disk full, permissions: the last checkpoint is kept
        print(f"cross {args.command}: " + os_error_sentence(
            e, "the last complete checkpoint is kept; fix it and rerun (train: with --resume)."),
            file=sys.stderr)
        return 2
    except Exception as e:
        if isinstance(e, TrainingError):
            print(f"cross {args.command}: {e}", file=sys.stderr)
            return 1
        raise


if __name__ == "__main__":
    sys.exit(main())

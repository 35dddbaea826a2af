"""`simworld` command line (SPEC section 4): generate, verify, export, preview.

Every subcommand validates its inputs before doing work and exits 2 with one sentence naming
the bad input (no traceback) on user errors.
"""

from __future__ import annotations

import argparse
import sys

from simworld.config import ConfigError, check_out_dir, os_error_sentence
from simworld.dataset.errors import DatasetError
from simworld.dataset.verify import report, verify
from simworld.export.kitti import export_kitti
from simworld.export.vigor import export_vigor
from simworld.generate import generate
from simworld.preview import preview


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="simworld", description="Procedural towns rendered into "
                                "paired ground/satellite views with exact ground truth.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    g = sub.add_parser("generate", help="generate a dataset from a scenario",
                       description="Generate a SPEC dataset from a scenario YAML.")
    g.add_argument("scenario", help="scenario YAML (e.g. scenarios/tiny.yaml)")
    g.add_argument("--out", required=True, help="dataset folder to write")
    g.add_argument("--workers", type=int, default=1, help="worker processes, or Ray actors with --executor ray (bytes do not depend on it)")
    g.add_argument("--resume", action="store_true", help="continue an interrupted dataset in --out")
    g.add_argument("--limit", type=int, default=None,
                   help="write only N of the scenario's samples (each equal to the full run's)")
    g.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    g.add_argument("--quiet", action="store_true", help="no progress bars")
    g.add_argument("--executor", choices=["process", "ray"], default="process",
                   help="process: a local worker pool (default); ray: --workers Ray actors, "
                        "optional extra `pip install -e .[ray]`")
    g.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="Ray cluster to use with --executor ray (default: $RAY_ADDRESS, else a "
                        "local Ray instance); --out must then be on a filesystem shared by all nodes")

    v = sub.add_parser("verify", help="re-hash a dataset against its dataset.json",
                       description="Re-hash every file against dataset.json; non-zero on mismatch.")
    v.add_argument("dataset")

    e = sub.add_parser("export", help="write a public dataset layout (VIGOR or KITTI)",
                       description="Write the layout of a public dataset, readable by its usual loaders.")
    e.add_argument("format", choices=["vigor", "kitti"])
    e.add_argument("dataset")
    e.add_argument("--out", required=True)
    e.add_argument("--workers", type=int, default=1,
                   help="processes writing the images (vigor; the bytes do not depend on it)")
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    e.add_argument("--satmap", choices=["render", "tile"], default="render",
                   help="kitti: satmaps rendered from the dataset's towns at 1280 px, no black "
                        "(default), or the stored tile resampled to 512 px (black beyond it)")

    pv = sub.add_parser("preview", help="town overview and a few sample pairs as PNG",
                        description="Write a town overview with sampled poses and a few "
                                    "ground/satellite pairs with depth and labels as PNG.")
    pv.add_argument("scenario")
    pv.add_argument("--out", required=True)
    pv.add_argument("--samples", type=int, default=4, help="pairs to show")
    pv.add_argument("--seed", type=int, default=None)
    return p


def _generate(a) -> int:
    doc = generate(a.scenario, a.out, workers=a.workers, resume=a.resume, limit=a.limit,
                   seed=a.seed, progress=not a.quiet, executor=a.executor,
                   ray_address=a.ray_address)
    t = doc["_timing"]
    n = sum(len(v) for v in doc["splits"].values())
    print(f"wrote {a.out}: {n} samples ({t['rendered']} rendered, "
          f"{t['samples_per_s']:.1f} samples/s), fingerprint {doc['fingerprint']}")
    return 0


def _verify(a) -> int:
    problems = verify(a.dataset)
    print(report(problems, a.dataset), file=sys.stderr if problems else sys.stdout)
    return 1 if problems else 0


def _export(a) -> int:
    check_out_dir(a.out)
    if a.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {a.workers}.")
    if a.format == "vigor":
        export_vigor(a.dataset, a.out, workers=a.workers, progress=not a.quiet)
    else:
        if a.workers != 1:
            raise ConfigError("--workers applies to the VIGOR export only; the KITTI export "
                              "writes in one process.")
        export_kitti(a.dataset, a.out, satmap=a.satmap, progress=not a.quiet)
    print(f"wrote {a.format} layout to {a.out}")
    return 0


def _preview(a) -> int:
    check_out_dir(a.out)
    written = preview(a.scenario, a.out, samples=a.samples, seed=a.seed)
    for p in written:
        print(p)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    a = parser.parse_args(argv)
    if a.command is None:
        parser.print_help()
        return 0
    try:
        return {"generate": _generate, "verify": _verify, "export": _export,
                "preview": _preview}[a.command](a)
    except (ConfigError, DatasetError) as e:
        msg = str(e)
        print(f"simworld {a.command}: {msg}" if msg.endswith(".") else f"simworld {a.command}: {msg}.",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"simworld {a.command}: interrupted; rerun with --resume to continue.", file=sys.stderr)
        return 130
    except OSError as e:   # disk full, permissions: what is finished stays, --resume goes on
        print(f"simworld {a.command}: " + os_error_sentence(
            e, "nothing finished was damaged; fix it and rerun (generate: with --resume)."),
            file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

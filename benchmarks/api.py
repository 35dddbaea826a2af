"""The library API's speed for unit tests: build a town and render pairs in memory.

    python benchmarks/api.py [--scenario tiny] [--pairs 10] [--repeat 3]

Each repeat runs in a fresh process (the town cache is per process), so the table shows what a
test session pays: import, town build (settling, draping), renderer start and the pairs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import simworld
town = simworld.load_town(sys.argv[1], seed=0)
t1 = time.perf_counter()
poses = town.random_poses(int(sys.argv[2]), seed=0)
first = town.pair(poses[0], (2.0, -1.0))
t2 = time.perf_counter()
rest = [town.pair(p, (2.0, -1.0)) for p in poses[1:]]
t3 = time.perf_counter()
print(json.dumps({"build_s": t1 - t0, "first_pair_s": t2 - t1,
                  "pair_ms": 1000 * (t3 - t2) / max(1, len(rest)), "total_s": t3 - t0}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="tiny")
    ap.add_argument("--pairs", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    rows = []
    for _ in range(a.repeat):
        out = subprocess.run([sys.executable, "-c", CHILD, a.scenario, str(a.pairs)],
                             capture_output=True, text=True, check=True).stdout
        rows.append(json.loads(out.strip().splitlines()[-1]))
    print(f"| scenario | import + town build | first pair (renderer start) | next pairs | "
          f"total for {a.pairs} pairs |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {a.scenario} | {r['build_s']:.2f} s | {r['first_pair_s']:.2f} s | "
              f"{r['pair_ms']:.0f} ms each | {r['total_s']:.2f} s |")


if __name__ == "__main__":
    main()

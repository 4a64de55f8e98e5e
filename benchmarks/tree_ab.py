"""This checkout's step against another commit's, back to back on the same machine.

    python benchmarks/tree_ab.py --against COMMIT [--case cosine-sloshing] [--spacing 0.001]
                                 [--steps 200] [--skip 5] [--rounds 4] [--json PATH]

The other commit is checked out into a temporary git worktree; each round runs the case once
from each tree, alternating, each in a fresh interpreter on one thread
(``numerics.threads = 1``): ``--skip`` steps from rest, then ``--steps`` steps timed one by one
(``wp.synchronize_device`` after each; the adaptive step, the simulation's own ``stable_dt``).
Reported per tree: the minimum and the median over the rounds of the per-round median step
[ms], and a digest of the final positions, velocities and pressures (equal digests: the two
trees step bit for bit alike, so a speed-up there changed no result). On a shared machine the
rounds move with the load; alternating the trees keeps their ratio the steadier figure.
Writes ``benchmarks/results/tree_ab.json`` by default.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.machine import machine_info  # noqa: E402

WORKER = r"""
import hashlib, json, sys, time
import warp as wp
wp.config.quiet = True
from warp_isph.case import Case
from warp_isph.runner import Simulation
case, spacing, skip, steps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
sim = Simulation(Case.load(case, [f"numerics.spacing={spacing}", "numerics.threads=1"]))
ms = []
for k in range(skip + steps):
    dt = sim.stable_dt()
    t = time.perf_counter()
    sim.step(dt)
    wp.synchronize_device(sim.model.device)
    if k >= skip:
        ms.append(1e3 * (time.perf_counter() - t))
st = sim.state
h = hashlib.sha256()
for a in (st.particle_x, st.particle_v, st.particle_p):
    h.update(a.numpy().tobytes())
print(json.dumps({"ms": ms, "digest": h.hexdigest(), "time_s": sim.time, "n": sim.model.n,
                  "n_fluid": sim.model.n_fluid}))
"""


def run_tree(tree: Path, args) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", WORKER, args.case, str(args.spacing), str(args.skip),
                          str(args.steps)], env=env, capture_output=True, text=True, cwd=tempfile.gettempdir())
    if out.returncode != 0:
        raise SystemExit(f"the run from {tree} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def git(*a: str, cwd: Path = ROOT) -> str:
    return subprocess.run(["git", *a], cwd=cwd, capture_output=True, text=True, check=True).stdout.strip()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--against", required=True, help="the commit to compare with (any git revision)")
    p.add_argument("--case", default="cosine-sloshing")
    p.add_argument("--spacing", type=float, default=0.001)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--skip", type=int, default=5)
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "tree_ab.json"))
    args = p.parse_args(argv)
    try:
        other = git("rev-parse", args.against)
    except subprocess.CalledProcessError:
        print(f"error: {args.against!r} is not a commit of this repository", file=sys.stderr)
        return 2
    rows = {"this": [], "against": []}
    digests = {"this": set(), "against": set()}
    with tempfile.TemporaryDirectory() as tmp:
        wt = Path(tmp) / "tree"
        git("worktree", "add", "--detach", str(wt), other)
        try:
            for r in range(args.rounds):
                for name, tree in (("against", wt), ("this", ROOT)):
                    res = run_tree(tree, args)
                    med = statistics.median(res["ms"])
                    rows[name].append(med)
                    digests[name].add(res["digest"])
                    print(f"round {r + 1}: {name:8s} median {med:.2f} ms/step (min {min(res['ms']):.2f})",
                          flush=True)
        finally:
            git("worktree", "remove", "--force", str(wt))
    summary = {name: {"round_medians_ms": v, "min_ms": min(v), "median_ms": statistics.median(v)}
               for name, v in rows.items()}
    ratio = summary["against"]["median_ms"] / summary["this"]["median_ms"]
    identical = len(digests["this"]) == 1 and digests["this"] == digests["against"]
    print(f"{args.case} at {args.spacing:g} m, {args.steps} steps after {args.skip}, {args.rounds} rounds, one thread:")
    print(f"  this tree    min {summary['this']['min_ms']:.2f}  median {summary['this']['median_ms']:.2f} ms/step")
    print(f"  {other[:10]}   min {summary['against']['min_ms']:.2f}  median {summary['against']['median_ms']:.2f} ms/step")
    print(f"  speed-up {ratio:.3f}x (median of round medians); outputs bit-identical: {identical}")
    doc = {"case": args.case, "spacing_m": args.spacing, "steps": args.steps, "skip": args.skip,
           "rounds": args.rounds, "against_commit": other, "summary": summary, "speed_up": ratio,
           "bit_identical": identical, "machine": machine_info()}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

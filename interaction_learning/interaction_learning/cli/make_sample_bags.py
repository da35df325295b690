"""Regenerate the sample bags in bags/: the demonstration generator writes BVH pairs for the
paper's four tasks, and bvh_to_bag turns each pair into a rosbag2 MCAP bag.

    ros2 run interaction_learning make_sample_bags [--out bags] [--trials 4] [--seed 0]

Reproducible: the same seed gives the same bags. The last trial of every behaviour is marked
held_out in manifest.json (train skips those unless told otherwise).
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import json
import os
import shutil
import sys
import tempfile
from .args import generator_parser, number


def main(argv=None):
    import numpy as np
    from .. import skeleton as sk
    from ..bvh import write_bvh
    from ..demonstrations import TASKS, generate_trial
    from .bvh_to_bag import convert

    ap = generator_parser("make_sample_bags", __doc__, "bags", "output folder")
    ap.add_argument("--trials", type=number(int, 1, 1000, what="--trials"), default=4, help="trials per behaviour (default 4)")
    ap.add_argument("--rate", type=number(float, 1, 1000, what="--rate"), default=30.0, help="capture rate, Hz (default 30, Kinect)")
    ap.add_argument("--tasks", nargs="*", default=list(TASKS), choices=list(TASKS),
                    help="tasks to generate (default: all four)")
    args = ap.parse_args(argv)
    if args.trials < 2:
        ap.error("--trials must be at least 2 (one is held out)")

    manifest = {"generator": "interaction_learning.demonstrations", "seed": args.seed,
                "rate": args.rate, "trials_per_behavior": args.trials,
                "command": "ros2 run interaction_learning make_sample_bags " + " ".join(argv or sys.argv[1:]),
                "bags": []}
    os.makedirs(args.out, exist_ok=True)
    total = 0
    with tempfile.TemporaryDirectory() as tmp:
        for task in args.tasks:
            t_index = list(TASKS).index(task)
            task_dir = os.path.join(args.out, task)
            if os.path.isdir(task_dir):
                shutil.rmtree(task_dir)
            for b_index, behavior in enumerate(TASKS[task]):
                # One independent stream per (task, behaviour): adding a task changes no other bag.
                rng = np.random.default_rng([args.seed, t_index, b_index])
                for k in range(args.trials):
                    tr = generate_trial(behavior, rng, rate=args.rate)
                    stem = f"{behavior}_{k:02d}"
                    opp = os.path.join(tmp, stem + "_opponent.bvh")
                    dem = os.path.join(tmp, stem + "_demonstrator.bvh")
                    write_bvh(opp, sk.canonical_bvh(tr.opponent, args.rate, root_positions=tr.opponent_root))
                    write_bvh(dem, sk.canonical_bvh(tr.demonstrator, args.rate,
                                                    root_positions=tr.demonstrator_root))
                    rel = os.path.join(task, stem)
                    convert(opp, dem, behavior, os.path.join(args.out, rel), overwrite=True,
                            extra_info={"task": task, "trial": k, "attack_height": tr.height,
                                        "attack_onset": tr.onset, "length_unit": "cm",
                                        "sources": {"opponent": "generated", "demonstrator": "generated"}})
                    split = "held_out" if k == args.trials - 1 else "train"
                    manifest["bags"].append({"path": rel, "task": task, "behavior": behavior,
                                             "trial": k, "split": split,
                                             "attack_height": round(tr.height, 4)})
                    total += 1
                print(f"[bags] {task}/{behavior}: {args.trials} trials", flush=True)
    with open(os.path.join(args.out, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1, sort_keys=True)
        f.write("\n")
    size = sum(os.path.getsize(os.path.join(r, fn)) for r, _, fs in os.walk(args.out) for fn in fs)
    print(f"[bags] wrote {total} bags ({size / 1e6:.1f} MB) and {args.out}/manifest.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())

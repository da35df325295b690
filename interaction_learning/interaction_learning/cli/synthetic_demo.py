"""Train a library of every registered algorithm on synthetic two-agent interactions and evaluate them on
held-out trials (behaviour recognition and response error); writes the model files.

    ros2 run interaction_learning synthetic_demo [--out DIR] [--seed N]
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import os
import sys
from .args import generator_parser, number


def main(argv=None):
    ap = generator_parser("synthetic_demo", __doc__, "models", "folder for the model files")
    ap.add_argument("--behaviors", type=number(int, 1, 100, what="--behaviors"), default=4, help="number of behaviours (default 4)")
    args = ap.parse_args(argv)
    import numpy as np
    from ..contract import MODEL_RATE_HZ
    from ..library import InteractionLibrary
    from ..model_io import load_library, save_library
    from ..models import algorithm_names, get_algorithm
    from ..synthetic import demos

    train = demos(args.behaviors, n_trials=6, seed=args.seed, T=60, da=54, db=54)
    test = demos(args.behaviors, n_trials=3, seed=args.seed + 1000, T=60, da=54, db=54)
    names_a = [f"a{i}" for i in range(54)]
    names_b = [f"b{i}" for i in range(54)]
    print(f"synthetic demo: {args.behaviors} behaviours x 6 training trials, 3 held-out trials each")
    # Smaller than the defaults: the synthetic trials are short and simple.
    small = {"tau": 10, "n_states": 20}
    for alg in algorithm_names():
        own = {p.name for p in get_algorithm(alg).PARAMS}
        lib = InteractionLibrary(alg, random_state=args.seed,
                                 **{k: v for k, v in small.items() if k in own})
        lib.fit(train, progress=print)
        path = os.path.join(args.out, f"synthetic_{alg}.npz")
        save_library(path, lib, names_a, names_b, MODEL_RATE_HZ, {"source": "synthetic", "seed": args.seed})
        lib, _ = load_library(path)
        correct = frames = 0
        errors = []
        for k, trials in enumerate(test.values()):
            for A, B in trials:
                r = lib.predict(B)
                active = np.linalg.norm(B, axis=1) > 1.0   # frames where the attack is under way
                correct += int(np.sum(r["selected"][active] == k))
                frames += int(active.sum())
                errors.append(np.sqrt(np.mean((r["mean"] - A) ** 2)))
        print(f"{alg}: model {path}; recognition {100.0 * correct / max(frames, 1):.1f} % of attack "
              f"frames; response RMSE {np.mean(errors):.4f} rad")
    return 0


if __name__ == "__main__":
    sys.exit(main())

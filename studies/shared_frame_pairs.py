#!/usr/bin/env python3
"""A stand-in for recordings of new pairs: NuiSI repetitions rewritten as interchange ``.npz``
files with both people in ONE world frame, eight upper-body points, about 31 Hz, and five
pseudo-pairs of different body sizes, to run the path the project's models are judged by:

    python -m studies.shared_frame_pairs --out /tmp/pairs_npz [--shared ../shared]
    ros2 run interaction_learning import_skeletons /tmp/pairs_npz --format npz --out /tmp/pairs
    ros2 run interaction_learning evaluate /tmp/pairs --features positions --group-by group

Each repetition (NuiSI v1 fist bump, handshake, high five, wave; v2 rocket; read at ``--rate``)
is put in one world frame: the partner in their own first-frame body frame (pelvis at the
origin, facing +x), the controlled person turned by 180 degrees about z and placed
``--distance`` m along +x, facing them (as the hidden recordings are: face to face, one
frame). Only the eight points head, neck, shoulders, elbows and hands are kept (no pelvis:
the body frame falls back on the joints' centroid, the size on the shoulders and neck).
Repetition k of every interaction goes to pseudo-pair ``pair{k % 5}``; each pseudo-pair has
its own role assignment (who of the two recorded people is the partner) and its own two body
scales (each person scaled about their first-frame origin, 0.86-1.14), so leave-one-group-out
tests people of sizes never seen in training. It is NOT a set of new people (NuiSI has two per
recording): it checks the format path and size invariance, not cross-person generalisation
(``evaluate_real.py --split swap`` does that).
"""
from interaction_ros import blas_threads  # noqa: F401  (pins BLAS threads before numpy)

import argparse
import os
import re
import sys

# (partner assignment, partner scale, controlled scale) of the five pseudo-pairs.
PAIRS = ((1, 1.00, 1.00), (2, 0.88, 1.12), (1, 1.14, 0.90), (2, 0.94, 1.06), (1, 1.08, 0.86))
POINTS = ("head", "neck", "left_shoulder", "left_elbow", "left_hand", "right_shoulder",
          "right_elbow", "right_hand")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    from studies.paths import SHARED
    ap.add_argument("--shared", default=SHARED,
                    help="the shared data folder (default ../shared beside the repo)")
    ap.add_argument("--out", required=True, help="folder for the .npz files")
    ap.add_argument("--rate", type=float, default=31.0, help="frame rate of the files, Hz")
    ap.add_argument("--distance", type=float, default=1.0, help="pelvis-to-pelvis distance, m")
    ap.add_argument("--no-active", action="store_true",
                    help="leave the files' active part out (metrics over every frame)")
    args = ap.parse_args(argv)

    import numpy as np
    from interaction_learning.features import body_frame
    from interaction_learning.importers import PairRecording, interchange, nuisi
    root = os.path.join(args.shared, "mocap", "nuisi")
    if not os.path.isdir(root):
        print(f"shared_frame_pairs: error: {root} is absent", file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    turn = np.diag([-1.0, -1.0, 1.0])
    by_assignment = {a: nuisi.load_all(root, args.rate, partner=a) for a in (1, 2)}
    n = 0
    for a, trials in by_assignment.items():
        for t in trials:
            m = re.search(r"r(\d+)$", t.group)
            k = int(m.group(1)) if m else 0
            g = k % len(PAIRS)
            pa, sp, sc = PAIRS[g]
            if pa != a:
                continue
            idx_p = [list(t.partner_joints).index(j) for j in POINTS]
            idx_c = [list(t.controlled_joints).index(j) for j in POINTS]
            fp = body_frame(t.partner[0], t.partner_joints)
            fc = body_frame(t.controlled[0], t.controlled_joints)
            T = len(t.partner)
            P = fp.apply(t.partner).reshape(T, -1, 3)[:, idx_p] * sp
            C = fc.apply(t.controlled).reshape(T, -1, 3)[:, idx_c] * sc
            C = C @ turn.T + np.array([args.distance, 0.0, 0.0])
            out = PairRecording(partner=P, controlled=C, partner_joints=list(POINTS),
                        controlled_joints=list(POINTS), behavior=t.behavior,
                        group=f"pair{g}", active=tuple(t.active), times=t.times,
                        rate=args.rate, shared_frame=True, source={})
            path = interchange.save(os.path.join(args.out, f"pair{g}_{t.group}.npz"), out)
            if args.no_active:
                with np.load(path, allow_pickle=False) as d:
                    arrays = {k: d[k] for k in d.files if k != "active"}
                np.savez_compressed(path, **arrays)
            n += 1
    print(f"[shared_frame_pairs] wrote {n} interchange files to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

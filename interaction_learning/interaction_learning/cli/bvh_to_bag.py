"""Convert a pair of BVH recordings of two interacting people into a rosbag2 MCAP bag.

    ros2 run interaction_learning bvh_to_bag OPPONENT.bvh DEMONSTRATOR.bvh --behavior NAME --out BAG_DIR

The opponent (the person the robot will answer) goes to /human/joint_states, the demonstrator
(whose part the robot plays) to /demonstrator/joint_states, both as Kinect-style
sensor_msgs/JointState of the 54 canonical joint angles (radians), stamped with the frame times;
the behaviour label and both skeletons go to /demonstration/info and the bag's custom_data.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import os
import sys
from .args import ArgumentParser, number, output_folder


def convert(opponent_bvh, demonstrator_bvh, behavior, out, skip_frames=0, mapping="auto",
            names="kinect_v2", demonstrator_delay=0.0, start_time=1_750_000_000.0,
            overwrite=False, extra_info=None):
    import numpy as np
    from .. import skeleton as sk
    from ..bagio import write_demonstration_bag
    from ..bvh import read_bvh

    recs = []
    for role, path in (("opponent", opponent_bvh), ("demonstrator", demonstrator_bvh)):
        bvh = read_bvh(path)
        if bvh.n_frames <= skip_frames + 1:
            raise ValueError(f"{path}: {bvh.n_frames} frames, nothing left after skipping {skip_frames}")
        table = (None if mapping == "auto" else sk.MAPPINGS[mapping])
        if table is None:
            table = sk.MAPPINGS["canonical"] if set(sk.JOINTS) <= set(bvh.names) else sk.CMU_BVH
        angles = sk.canonical_angles_from_bvh(bvh, table)[skip_frames:]
        times = np.arange(bvh.n_frames)[skip_frames:] * bvh.frame_time
        offsets = {k: v.tolist() for k, v in sk.offsets_from_bvh(bvh, table).items()}
        recs.append(dict(angles=angles, times=times, rate=bvh.rate, offsets=offsets, source=os.path.abspath(path)))
    opp, dem = recs
    dem["times"] = dem["times"] + demonstrator_delay
    # Align: keep the overlap of the two recordings on their shared clock.
    start = max(opp["times"][0], dem["times"][0])
    stop = min(opp["times"][-1], dem["times"][-1])
    if stop <= start:
        raise ValueError(f"{opponent_bvh} and {demonstrator_bvh} do not overlap in time")
    keep_o = (opp["times"] >= start - 1e-9) & (opp["times"] <= stop + 1e-9)
    keep_d = (dem["times"] >= start - 1e-9) & (dem["times"] <= stop + 1e-9)
    info = {"sources": {"opponent": opp["source"], "demonstrator": dem["source"]},
            "source_rates": {"opponent": opp["rate"], "demonstrator": dem["rate"]},
            "opponent_offsets": opp["offsets"], "demonstrator_offsets": dem["offsets"],
            "length_unit": "bvh", "skip_frames": int(skip_frames), "mapping": mapping}
    info.update(extra_info or {})
    return write_demonstration_bag(out, behavior, opp["rate"], opp["angles"][keep_o],
                                   dem["angles"][keep_d], info=info, start_time=start_time,
                                   names=names, opponent_times=opp["times"][keep_o],
                                   demonstrator_times=dem["times"][keep_d], overwrite=overwrite)


def main(argv=None):
    ap = ArgumentParser(prog="bvh_to_bag", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("opponent", help="BVH of the opponent (the person the robot answers)")
    ap.add_argument("demonstrator", help="BVH of the demonstrator (the robot's part)")
    ap.add_argument("--behavior", required=True, help="behaviour label, e.g. punch_right_high")
    ap.add_argument("--out", required=True, type=output_folder, help="bag folder to create")
    ap.add_argument("--skip-frames", type=number(int, 0, 10**9, what="--skip-frames"), default=0,
                    help="drop this many leading frames (1 for CMU's added T-pose; default 0)")
    ap.add_argument("--mapping", choices=["auto", "canonical", "cmu"], default="auto",
                    help="BVH joint names to canonical joints (default: auto)")
    ap.add_argument("--names", choices=["kinect_v2", "canonical"], default="kinect_v2",
                    help="JointState naming convention (default: kinect_v2)")
    ap.add_argument("--demonstrator-delay", type=number(float, -3600, 3600, what="--demonstrator-delay"), default=0.0, metavar="S",
                    help="clock offset of the demonstrator's recording, seconds (default 0)")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing bag folder")
    args = ap.parse_args(argv)
    from ..bvh import BVHError
    try:
        path = convert(args.opponent, args.demonstrator, args.behavior, args.out, args.skip_frames,
                       args.mapping, args.names, args.demonstrator_delay, overwrite=args.overwrite)
    except (BVHError, ValueError, FileExistsError, OSError) as exc:
        print(f"bvh_to_bag: error: {exc}", file=sys.stderr)
        return 2
    print(f"bvh_to_bag: wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Repair a rosbag2 MCAP bag whose recording was cut short (like `ros2 bag reindex`).

    ros2 run interaction_learning bag_reindex BAG_DIR [BAG_DIR ...]

bag_record keeps its bag readable while it records (metadata.yaml from the start, the data on
disk every second), so a killed recording usually opens as it is. Killed in the middle of a
write, the MCAP file ends in a torn record and readers refuse it: this command keeps every
complete record, drops the torn tail, and rewrites the MCAP (with its index) and metadata.yaml
from what the file holds. The original file is replaced only when the new one is complete.
Exit status 0 when every bag was repaired, 2 otherwise (one line per problem).
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import sys
from .args import ArgumentParser


def main(argv=None):
    ap = ArgumentParser(prog="bag_reindex", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="+", metavar="BAG_DIR", help="bag folders to repair")
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    from ..bagio import typestore
    from ..recording import RepairError, reindex
    rc = 0
    for bag in args.bags:
        try:
            res = reindex(bag, typestore())
        except (RepairError, OSError) as exc:
            print(f"bag_reindex: error: {exc}", file=sys.stderr)
            rc = 2
            continue
        tail = f"; dropped a torn tail ({res['dropped_tail']})" if res["dropped_tail"] else ""
        topics = ", ".join(f"{t} {n}" for t, n in sorted(res["topics"].items())) or "no messages"
        print(f"bag_reindex: {bag}: {res['messages']} messages ({topics}){tail}", flush=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())

"""Import real two-person recordings as standard demonstration bags (one bag per trial).

    ros2 run interaction_learning import_skeletons FILE... --format F --out BAG_DIR
        [--behavior NAME] [--group G] [--rate HZ] [--partner-agent 1|2]
        [--register-shared-frame] [--joint-map FILE] [--rename SRC=DST ...]

Formats (FILE may be a file of the recording or its folder):
  npz       the interchange .npz (see doc/data_formats.md): one trial per file
  nuisi-v1  NuiSI v1 <interaction>_agent{1,2}.npz (either file, or the v1 folder for all four
            interactions); repetitions are segmented into separate trials
  nuisi-v2  NuiSI v2 Rocket_p{1,2}.txt (either file, or the folder): 12 repetitions
  kth       KTH handover folder (giver -> taker)
  bvh       pairs of BVH files: PARTNER.bvh CONTROLLED.bvh [PARTNER2.bvh CONTROLLED2.bvh ...]
            (positions through forward kinematics, plus the canonical joint angles)

Each bag has both people's 3-D joint positions on /human/skeleton (the partner, observed) and
/demonstrator/skeleton (the controlled person, the robot's part) as interaction_msgs/Skeleton3D
at the model rate, and /demonstration/info with the behaviour, group and active frames. One
trial: BAG_DIR is the bag. Several: BAG_DIR/<group>/ bags (BAG_DIR/<group>-<n>/ when trials
share a group, e.g. the files of one pair; each keeps its group) and BAG_DIR/manifest.json.

Joint names: any joint set works whose parts carry the usual names (e.g. the 8 upper-body points
spine_chest, head, right/left_shoulder, right/left_elbow, right/left_hand; no pelvis or neck
needed: see interaction_learning.features). Other names are renamed on import with --joint-map
FILE (YAML/JSON 'SOURCE: NEW_NAME', both people) and/or --rename SRC=DST; an unknown or
duplicate name is an error naming the file and line.

--register-shared-frame (nuisi-v1, nuisi-v2): put both people in one frame (person 2 mapped into
person 1's levelled sensor frame, one yaw + translation per recording) ESTIMATED by assuming the
right hands meet at each repetition's contact moment (importers.nuisi_register; a development
proxy with real contact, not a measured placement). The bags' info then says shared_frame true
and source.registration has the fit (yaw, translation, residuals, facing angle, torso distance),
so `evaluate --contact right_hand:right_hand` runs on them. The wave has no contact: it gets the
frame of the contact recordings of the same folder (same sensors), an error without them. The
shared frame is person 1's with z = 0 at a floor estimated from person 1's trunk (no feet).
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import json
import os
import sys
import time

FORMATS = ("npz", "nuisi-v1", "nuisi-v2", "kth", "bvh")


def _nuisi_v1(files, args):
    from ..importers import nuisi
    out, seen = [], set()
    for f in files:
        if os.path.isdir(f):
            names = [n for n in nuisi.V1_INTERACTIONS
                     if os.path.isfile(os.path.join(f, f"{n}_agent1.npz"))]
            if not names:
                raise nuisi.RecordingError(f"{f}: no <interaction>_agent1.npz in this folder")
            pairs = [(f, n) for n in names]
        else:
            base = os.path.basename(f)
            if not base.endswith(("_agent1.npz", "_agent2.npz")):
                raise nuisi.RecordingError(f"{f}: a NuiSI v1 file is named <interaction>_agent1.npz "
                                           f"or _agent2.npz")
            pairs = [(os.path.dirname(f) or ".", base[:-len("_agent1.npz")])]
        for folder, name in pairs:
            key = (os.path.abspath(folder), name)
            if key not in seen:
                seen.add(key)
                out += nuisi.load_v1_pair(folder, name, args.rate, args.partner_agent,
                                          behavior=args.behavior)
    return out


def _nuisi_v2(files, args):
    from ..importers import nuisi
    folders = {os.path.abspath(f if os.path.isdir(f) else os.path.dirname(f) or ".") for f in files}
    out = []
    for folder in sorted(folders):
        out += nuisi.load_v2(folder, args.rate, args.partner_agent, behavior=args.behavior or "rocket")
    return out


def _kth(files, args):
    from ..importers import kth
    folders = {os.path.abspath(f if os.path.isdir(f) else os.path.dirname(f) or ".") for f in files}
    out = []
    for folder in sorted(folders):
        out += kth.load(folder, args.rate, behavior=args.behavior or "handover")
    return out


def _npz(files, args):
    from ..importers import interchange
    out = []
    for f in files:
        out += interchange.load(f, args.rate, behavior=args.behavior)
    return out


def _bvh(files, args):
    from ..importers import bvh_pair
    if len(files) % 2:
        raise ValueError(f"--format bvh takes pairs PARTNER.bvh CONTROLLED.bvh, got {len(files)} files")
    if not args.behavior:
        raise ValueError("--format bvh needs --behavior NAME (BVH files carry no label)")
    out = []
    for k in range(0, len(files), 2):
        out += bvh_pair.load_pair(files[k], files[k + 1], args.behavior, args.rate,
                                  skip_frames=args.skip_frames, length_unit=args.length_unit)
    return out


READERS = {"npz": _npz, "nuisi-v1": _nuisi_v1, "nuisi-v2": _nuisi_v2, "kth": _kth, "bvh": _bvh}


def build_parser():
    ap = argparse.ArgumentParser(prog="import_skeletons", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="+", metavar="FILE", help="recording files or folders")
    ap.add_argument("--format", required=True, choices=FORMATS, help="recording format")
    ap.add_argument("--out", required=True, metavar="BAG_DIR",
                    help="bag folder (one trial) or folder of bags (several)")
    ap.add_argument("--behavior", help="behaviour label (overrides the file's)")
    ap.add_argument("--group", help="group label of every trial (overrides the file's; with "
                                    "several trials each gets GROUP-<n>)")
    from ..contract import MODEL_RATE_HZ
    from .args import number
    ap.add_argument("--rate", type=number(float, 0, 1000, low_open=True, what="--rate"), default=MODEL_RATE_HZ,
                    help=f"model rate, Hz (default {MODEL_RATE_HZ:g})")
    ap.add_argument("--partner-agent", type=int, choices=(1, 2), default=1,
                    help="NuiSI: the agent/person observed as the partner (default 1, who "
                         "initiates); the other is the controlled agent")
    ap.add_argument("--skip-frames", type=int, default=0,
                    help="BVH: drop this many leading frames (1 for CMU's added T-pose)")
    ap.add_argument("--length-unit", type=float, default=None, metavar="M",
                    help="BVH: metres per file unit (default: guessed from the skeleton)")
    ap.add_argument("--joint-names", choices=("source", "k4abt"), default="source",
                    help="nuisi-v1/v2: keep Nuitrack's names (default) or rename to the Azure "
                         "Kinect k4abt names, so the model runs from /body_tracking_data")
    ap.add_argument("--joint-map", metavar="FILE",
                    help="rename joints on import: a YAML/JSON mapping 'SOURCE: NEW_NAME' per line "
                         "(both people; e.g. RSho: right_shoulder), so the position features "
                         "find the usual names")
    ap.add_argument("--rename", action="append", default=[], metavar="SRC=DST",
                    help="rename one joint on import (repeatable; with --joint-map too)")
    ap.add_argument("--register-shared-frame", action="store_true",
                    help="nuisi-v1/v2: estimate one shared frame per recording from the assumed "
                         "hand contact (see above); the wave gets its session's frame")
    ap.add_argument("--overwrite", action="store_true", help="replace existing bags")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    return ap


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    if not args.rate > 0:
        ap.error("--rate must be positive")
    if args.skip_frames < 0:
        ap.error("--skip-frames must be >= 0")
    from ..bagio import BagError, write_trial_bag
    from ..bvh import BVHError
    from ..importers import RecordingError
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    t0 = time.perf_counter()
    if args.register_shared_frame and not args.format.startswith("nuisi"):
        print(f"import_skeletons: error: --register-shared-frame is for the NuiSI formats "
              f"(nuisi-v1, nuisi-v2), not --format {args.format}", file=sys.stderr)
        return 2
    for f in args.files:
        if not os.path.exists(f):
            print(f"import_skeletons: error: {f}: no such file or folder", file=sys.stderr)
            return 2
    try:
        say(f"[import] reading {len(args.files)} {args.format} input(s)")
        trials = READERS[args.format](args.files, args)
    except (RecordingError, BVHError, ValueError, OSError) as exc:
        print(f"import_skeletons: error: {exc}", file=sys.stderr)
        return 2
    if not trials:
        print("import_skeletons: error: no trials found", file=sys.stderr)
        return 2
    if args.register_shared_frame:
        from ..importers import nuisi_register
        try:
            trials, regs = nuisi_register.register_all(trials)
        except RecordingError as exc:
            print(f"import_skeletons: error: --register-shared-frame: {exc}", file=sys.stderr)
            return 2
        for reg in regs.values():
            say(f"[import] registered {reg.summary()}")
    if args.joint_names == "k4abt":
        from ..skeleton import NUISI_TO_K4ABT
        if not args.format.startswith("nuisi"):
            print("import_skeletons: error: --joint-names k4abt is for the NuiSI formats",
                  file=sys.stderr)
            return 2
        for t in trials:
            t.partner_joints = tuple(NUISI_TO_K4ABT[j] for j in t.partner_joints)
            t.controlled_joints = tuple(NUISI_TO_K4ABT[j] for j in t.controlled_joints)
    if args.joint_map or args.rename:
        from ..importers.joint_map import apply_joint_map, parse_renames, read_joint_map
        try:
            entries = (read_joint_map(args.joint_map) if args.joint_map else []) + parse_renames(args.rename)
            mapping = apply_joint_map(trials, entries)
        except RecordingError as exc:
            print(f"import_skeletons: error: {exc}", file=sys.stderr)
            return 2
        say("[import] joints renamed: " + ", ".join(f"{a} -> {b}" for a, b in mapping.items()))
    if args.group:
        for k, t in enumerate(trials):
            t.group = args.group if len(trials) == 1 else f"{args.group}-{k:02d}"
    out = os.path.abspath(args.out)
    single = len(trials) == 1
    folders = [t.group for t in trials]
    if not single:
        # Several trials of one group (the files of one pair): each bag gets its own folder,
        # GROUP-<n>, and keeps its group, so `evaluate --group-by group` holds the pair out.
        if len(set(folders)) != len(folders):
            folders = [f"{g}-{k:02d}" for k, g in enumerate(folders)]
        if os.path.isfile(os.path.join(out, "metadata.yaml")):
            print(f"import_skeletons: error: {out} is a bag; several trials need a folder",
                  file=sys.stderr)
            return 2
        os.makedirs(out, exist_ok=True)
    entries = []
    try:
        for k, t in enumerate(trials):
            path = out if single else os.path.join(out, folders[k])
            write_trial_bag(path, t, overwrite=args.overwrite)
            entries.append({"path": os.path.relpath(path, out) if not single else ".",
                            "behavior": t.behavior, "group": t.group, "frames": t.n_frames,
                            "active": list(t.active), "rate": t.rate, "split": "train"})
            say(f"[import] {k + 1}/{len(trials)} {path} ({t.behavior}, group {t.group}, "
                f"{t.n_frames} frames, active {t.active[0]}-{t.active[1]})")
    except (FileExistsError, BagError, OSError, ValueError) as exc:
        print(f"import_skeletons: error: {exc}", file=sys.stderr)
        return 2
    if not single:
        man = os.path.join(out, "manifest.json")
        tmp = man + ".partial"
        with open(tmp, "w") as f:
            json.dump({"format": args.format, "sources": [os.path.abspath(x) for x in args.files],
                       "rate": args.rate, "bags": entries}, f, indent=1, sort_keys=True)
        os.replace(tmp, man)
    beh = sorted({t.behavior for t in trials})
    say(f"[import] wrote {len(trials)} bag(s) to {out} ({', '.join(beh)}) in "
        f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

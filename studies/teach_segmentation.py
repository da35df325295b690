"""The repetitions the teach node finds in real sessions: NuiSI v2 Rocket against its listed
frame ranges, NuiSI v1 counted (no labels), the two people placed as a live sensor sees them.

    python -m studies.teach_segmentation [--shared ../shared] [--json F]

Prints per Rocket repetition the found start/end against the listed range (s), how many are
within 0.3 s and 0.7 s, and per v1 interaction the count and lengths next to the importer's
count. The scenes (:func:`rocket_scene`, :func:`v1_scene`) are the ones test/test_teach.py
streams over DDS. The figures are in doc/teach.md.
"""
import argparse
import json
import os
import sys

import numpy as np

from interaction_learning.importers import fill_missing, level_frame, nuisi

J = nuisi._J


def _levelled(pos, conf, t, forward=(0.0, 0.0, -1.0)):
    core = [J[n] for n in ("waist", "neck", "left_shoulder", "right_shoulder")]
    ok = np.all(conf[:, core] > 0, axis=1)
    R = level_frame(pos[ok], J["waist"], J["neck"], J["left_shoulder"], J["right_shoulder"], forward)
    p, _ = fill_missing(pos @ R.T, t, ~(conf > 0), nuisi.FALLBACK)
    return p


def place(p, x, yaw):
    """A levelled person (front = +x) standing at (x, 0) turned by ``yaw`` rad, in one frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    waist = np.median(p[:, J["waist"], :2], axis=0)
    q = p.copy()
    q[..., :2] -= waist
    return q @ R.T + np.array([x, 0.0, 0.0])


def rocket_scene(folder):
    """NuiSI v2 Rocket as one scene: (times s (N,), frame index (N,), {body id: (N, 10, 3)}):
    p2 (the demonstrator, the robot's part) 0.5 m in front of the robot facing away from it,
    p1 (the partner) 1.5 m further, facing p2 (frames synchronous, 29.4 Hz)."""
    out = {}
    for a in (1, 2):
        fi, t, pos, conf = nuisi.read_v2_text(f"{folder}/Rocket_p{a}.txt")
        out[a] = _levelled(pos, conf, t)
    bodies = {"7": place(out[2], 0.5, 0.0), "3": place(out[1], 2.0, np.pi)}
    return t - t[0], fi, bodies


def v1_scene(folder, interaction="handshake2", rate=15.0):
    """A NuiSI v1 interaction (two streams, irregular rates) resampled onto one grid at
    ``rate`` and placed as in :func:`rocket_scene`: (times, {body id: (N, 10, 3)})."""
    from interaction_learning.importers import resample_frames
    lev = {}
    for a in (1, 2):
        t, pos = nuisi._read_v1(f"{folder}/{interaction}_agent{a}.npz")
        missing = np.all(pos == 0.0, axis=2)
        p, _, _ = nuisi._to_level(pos, missing, t, forward=(0.0, 0.0, -1.0))
        lev[a] = (t, p)
    start = max(lev[1][0][0], lev[2][0][0])
    stop = min(lev[1][0][-1], lev[2][0][-1])
    grid = start + np.arange(int((stop - start) * rate)) / rate
    res = {a: resample_frames(lev[a][1], lev[a][0], grid) for a in (1, 2)}
    return grid - grid[0], {"7": place(res[2], 0.5, 0.0), "3": place(res[1], 2.0, np.pi)}


def session(bodies, t, ns0=1_700_000_000 * 10**9):
    """A :class:`teaching.SessionBuffer` of a scene ({body id: (N, 10, 3)}, times s)."""
    from interaction_learning import teaching as tc
    buf = tc.SessionBuffer()
    ns = ns0 + np.round(np.asarray(t) * 1e9).astype(np.int64)
    for k in range(len(t)):
        for b, P in bodies.items():
            buf.add(b, int(ns[k]), nuisi.JOINTS, P[k], None)
    return buf, ns


def repetitions(buf, rate=30.0, **params):
    """(demonstrator, partner, grid ns, fitted RepetitionSegmenter) of a session, as teach."""
    from interaction_learning import teaching as tc
    from interaction_learning.segmentation import RepetitionSegmenter
    demo, partner = tc.choose_demonstrator(buf, spot=(0.5, 0.0))
    s = {"demonstrator": buf.stream(demo), "opponent": buf.stream(partner)}
    t_ns, A, B = tc.session_grid(s["demonstrator"], s["opponent"], rate)
    seg = RepetitionSegmenter(**params).fit([A, B], [s["demonstrator"].names,
                                                     s["opponent"].names], rate)
    return demo, partner, t_ns, seg


def rocket_errors(shared, **params):
    """Per listed Rocket repetition: (listed start, end, found start, end) s and the worse
    boundary's error, s."""
    t, fi, bodies = rocket_scene(os.path.join(shared, "mocap", "nuisi", "v2"))
    buf, ns = session(bodies, t)
    *_, t_ns, seg = repetitions(buf, **params)
    found = [((t_ns[r.start] - ns[0]) * 1e-9, (t_ns[r.stop - 1] - ns[0]) * 1e-9)
             for r in seg.repetitions_]
    rows = []
    for s, e in nuisi.V2_REPETITIONS:
        f = min(found, key=lambda x: abs(x[0] - t[s]) + abs(x[1] - t[e]))
        rows.append((float(t[s]), float(t[e]), float(f[0]), float(f[1]),
                     float(max(abs(f[0] - t[s]), abs(f[1] - t[e])))))
    return rows, len(found)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m studies.teach_segmentation",
                                 description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shared", default=os.path.join(os.path.dirname(__file__), "..", "..", "shared"),
                    help="the shared data folder (default ../shared beside the repo)")
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args(argv)
    rows, n = rocket_errors(args.shared)
    print(f"Rocket (NuiSI v2): {n} repetitions found, 12 listed")
    print("listed start-end s | found start-end s | worse boundary error s")
    for ls, le, fs, fe, err in rows:
        print(f"{ls:6.2f}-{le:6.2f} | {fs:6.2f}-{fe:6.2f} | {err:.2f}")
    errs = np.array([r[4] for r in rows])
    print(f"within 0.3 s: {int((errs <= 0.3).sum())} of 12; within 0.7 s: {int((errs <= 0.7).sum())}")
    v1 = {}
    for name in nuisi.V1_INTERACTIONS:
        t, bodies = v1_scene(os.path.join(args.shared, "mocap", "nuisi", "v1"), name)
        buf, _ = session(bodies, t)
        *_, seg = repetitions(buf)
        lengths = [round(r.length, 1) for r in seg.repetitions_]
        imported = len(nuisi.load_v1_pair(os.path.join(args.shared, "mocap", "nuisi", "v1"), name))
        v1[name] = {"found": len(lengths), "lengths_s": lengths, "importer": imported}
        print(f"{name}: {len(lengths)} repetitions ({min(lengths)}-{max(lengths)} s), the importer "
              f"finds {imported}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rocket": rows, "v1": v1}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

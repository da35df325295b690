"""The repetitions the teach node finds in real sessions: NuiSI v2 Rocket against its listed
frame ranges, NuiSI v1 counted (no labels), the two people placed as a live sensor sees them.

    python -m studies.teach_segmentation [--shared ../shared] [--json F] [--evidence] [--grid]

Prints per Rocket repetition the found start/end against the listed range (s), how many are
within 0.3 s and 0.7 s, and per v1 interaction the count and lengths next to the importer's
count. ``--evidence`` adds what the annotation convention is checked against: per candidate
motion signal (arm speed, the active hand's speed, hand displacement from the person's own
rest posture, hand height; both people, either, the demonstrator or the partner alone), the
onset and return to rest found by back-tracking from each listed repetition's motion to the
signal's rest band, the best constant (asymmetric) pads chosen with hindsight and how many
repetitions they would bring within 0.3 s (a bound on what the segmenter, which widens
its windows to the rest band the same way, reaches with that signal); and per listed boundary what both people's active hands do
there (speed, height above the waist, distance from their rest posture, when they leave or
return to rest). ``--grid`` runs the segmenter itself on each candidate signal of both
people over a grid of its settings. The scenes (:func:`rocket_scene`, :func:`v1_scene`) are the ones test/test_teach.py
streams over DDS. The figures are in doc/teach.md.
"""
import argparse
import json
import os
import sys

import numpy as np
from scipy.ndimage import median_filter, uniform_filter1d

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


def _smooth(v, n):
    n = max(1, int(round(n)))
    return uniform_filter1d(median_filter(v, size=n | 1, mode="nearest"), n, mode="nearest")


def hand_signals(P, rate, smooth_s=0.2):
    """One person's hand evidence on the session grid, (T, 10, 3) in ``nuisi.JOINTS``:
    {"arm speed": the segmenter's signal (m/s), "hand speed": the active hand's speed
    relative to the torso (the hand that moves most over the session), "displacement": the
    active hand's distance from its rest posture (the median where the arm speed is in its
    lowest fifth, m), "height": the active hand above the waist (m)}, and the hand's name."""
    from interaction_learning.segmentation import motion_signal
    n = smooth_s * rate
    hands = [J["left_hand"], J["right_hand"]]
    rel = P[:, hands] - P[:, [J["torso"]]]
    v = np.linalg.norm(np.gradient(rel, axis=0), axis=2) * rate
    k = int(np.argmax(np.median(v, axis=0)))
    arm = motion_signal([P], list(nuisi.JOINTS), rate, smooth_s)
    h = np.stack([_smooth(rel[:, k, c], n) for c in range(3)], axis=1)
    rest = np.median(h[arm <= np.percentile(arm, 20)], axis=0)
    return {"arm speed": arm, "hand speed": _smooth(v[:, k], n),
            "displacement": np.linalg.norm(h - rest, axis=1),
            "height": _smooth(P[:, hands[k], 2] - P[:, J["waist"], 2], n)}, ("left_hand", "right_hand")[k]


def back_track(s, tt, listed, high=0.3, low=0.1):
    """Per listed (start, end) s: the onset and return to rest of signal ``s`` (T,) on times
    ``tt``: from the first / last frame inside the listed range above ``high`` of the
    signal's rest-to-peak range, back / forward to the nearest frame at or below ``low`` (the
    onset detection of the EMG / accelerometer literature). (R, 2) s, NaN when no motion."""
    rest, peak = np.percentile(s, [10, 90])
    hi, lo = rest + high * (peak - rest), rest + low * (peak - rest)
    out = np.full((len(listed), 2), np.nan)
    for r, (a, b) in enumerate(listed):
        idx = np.flatnonzero((tt >= a) & (tt <= b) & (s > hi))
        if len(idx):
            q = np.flatnonzero(s[:idx[0]] <= lo)
            out[r, 0] = tt[q[-1]] if len(q) else tt[0]
            q = np.flatnonzero(s[idx[-1]:] <= lo)
            out[r, 1] = tt[idx[-1] + q[0]] if len(q) else tt[-1]
    return out


def best_pads(events, listed, tol=0.3):
    """The constant (start, end) offsets (s, with hindsight, 0.02 s steps) that bring the most
    repetitions' both boundaries within ``tol`` of the listed ones: (count, (start, end))."""
    d = events - listed
    grid = np.arange(-2.0, 2.0, 0.02)
    ok_s = np.abs(d[:, 0][None] - grid[:, None]) <= tol          # (G, R)
    ok_e = np.abs(d[:, 1][None] - grid[:, None]) <= tol
    both = ok_s.astype(int) @ ok_e.T.astype(int)                    # (G start, G end)
    i, j = np.unravel_index(int(np.argmax(both)), both.shape)
    return int(both[i, j]), (round(float(grid[i]), 2), round(float(grid[j]), 2))


def _change(moving, i, side):
    """Frame where a hand leaves rest (``side`` "start": the first moving frame, searched
    forward from ``i`` when it is at rest there, backward otherwise) or is back at rest ("end":
    the first rest frame after the last motion); None when there is none."""
    if side == "start":
        if not moving[i]:
            k = np.flatnonzero(moving[i:])
            return i + int(k[0]) if len(k) else None
        k = np.flatnonzero(~moving[:i])
        return int(k[-1]) + 1 if len(k) else None
    if not moving[i]:
        k = np.flatnonzero(moving[:i])
        return int(k[-1]) + 1 if len(k) else None
    k = np.flatnonzero(~moving[i:])
    return i + int(k[0]) if len(k) else None


def _rocket_grid(shared, rate):
    """Rocket on the teach node's grid: (times s (T,), demonstrator (T, 10, 3), partner,
    listed (12, 2) s, the default segmenter fitted)."""
    from interaction_learning import teaching as tc
    t, fi, bodies = rocket_scene(os.path.join(shared, "mocap", "nuisi", "v2"))
    buf, ns = session(bodies, t)
    demo, partner, t_ns, seg = repetitions(buf, rate)
    _, A, B = tc.session_grid(buf.stream(demo), buf.stream(partner), rate)
    listed = np.array([(t[a], t[b]) for a, b in nuisi.V2_REPETITIONS])
    return (t_ns - ns[0]) * 1e-9, A, B, listed, seg


def _matched(reps, tt, listed):
    """(R, 2) signed errors (found - listed, s) of the found repetition nearest each listed one."""
    found = np.array([(tt[r.start], tt[r.stop - 1]) for r in reps])
    cost = np.abs(found[None, :, 0] - listed[:, None, 0]) + np.abs(found[None, :, 1] - listed[:, None, 1])
    return found[np.argmin(cost, axis=1)] - listed


def segmenter_grid(shared, rate=30.0):
    """The segmenter itself run on each candidate signal of both people (``fit_signal``) over
    a grid of smoothing (0.1-0.3 s), thresholds (high 0.2-0.5, low 0.02-0.2) and pads (before
    -0.6..0.2 s, after -0.3..0.4 s): per signal the best setting that finds 12 repetitions and
    the best with any count, as (signal, found, within 0.3 s, within 0.7 s, settings)."""
    from interaction_learning.segmentation import RepetitionSegmenter
    tt, A, B, listed, _ = _rocket_grid(shared, rate)
    pads = [(round(b, 1) + 0.0, round(a, 1) + 0.0) for b in np.arange(-0.6, 0.25, 0.1)
            for a in np.arange(-0.3, 0.45, 0.1)]
    levels = [(h, lo) for h in (0.2, 0.3, 0.4, 0.5) for lo in (0.02, 0.05, 0.1, 0.15, 0.2) if lo < h]
    out = []
    for name in ("arm speed", "hand speed", "displacement", "height"):
        best = {}
        for sm in (0.1, 0.2, 0.3):
            sig = (hand_signals(A, rate, sm)[0][name] + hand_signals(B, rate, sm)[0][name]) / 2
            for high, low in levels:
                for pb, pa in pads:
                    seg = RepetitionSegmenter(high=high, low=low, smooth_s=sm, pad_before=pb,
                                              pad_after=pa).fit_signal(sig, rate)
                    err = np.abs(_matched(seg.repetitions_, tt, listed)).max(axis=1)
                    n = len(seg.repetitions_)
                    key = (int((err <= 0.3).sum()), int((err <= 0.7).sum()), -float(err.mean()))
                    for which in ("12 found", "any count") if n == 12 else ("any count",):
                        if which not in best or key > best[which][0]:
                            best[which] = (key, n, dict(smooth_s=sm, high=high, low=low,
                                                        pad_before=pb, pad_after=pa))
        for which, (key, n, prm) in sorted(best.items()):
            out.append((name, which, n, key[0], key[1], prm))
    return out


def evidence(shared, rate=30.0, rest_m=0.08):
    """The Rocket annotation checked against the two people's hands: (signal rows, boundary
    rows); see the module docstring. ``rest_m``: a hand within this distance of its rest
    posture is at rest."""
    tt, A, B, listed, seg = _rocket_grid(shared, rate)
    (sa, ha), (sb, hb) = hand_signals(A, rate), hand_signals(B, rate)
    signals = []
    for name in ("arm speed", "hand speed", "displacement", "height"):
        for who, s in (("both", (sa[name] + sb[name]) / 2), ("either", np.maximum(sa[name], sb[name])),
                       ("demonstrator", sa[name]), ("partner", sb[name])):
            best = None
            for low in (0.02, 0.05, 0.1, 0.2):
                ev = back_track(s, tt, listed, 0.3, low)
                n, pads = best_pads(ev, listed)
                if best is None or n > best[0]:
                    sd = np.nanstd(ev - listed, axis=0)
                    best = (n, pads, low, float(sd[0]), float(sd[1]))
            signals.append((name, who) + best)
    found = _matched(seg.repetitions_, tt, listed) + listed
    rows = []
    for r, (a, b) in enumerate(listed):
        f = found[r]
        for side, c, fc in (("start", a, f[0]), ("end", b, f[1])):
            i = int(np.argmin(np.abs(tt - c)))
            row = [r + 1, side, float(c), float(fc)]
            for s in (sa, sb):
                moving = s["displacement"] > rest_m
                # when the hand leaves rest (start) / is back at rest (end), relative to c;
                # NaN when it never does on that side
                j = _change(moving, i, side)
                row += [float(s["hand speed"][i]), float(s["height"][i]),
                        float(s["displacement"][i]), float(tt[j] - c) if j is not None else np.nan]
            rows.append(row)
    return signals, rows, (ha, hb)


def print_evidence(shared):
    signals, rows, hands = evidence(shared)
    print("\nsignal | people | best constant onset - listed, start, end s (hindsight) | reps within 0.3 s | rest band "
          "(fraction) | std of onset - listed start, end s")
    for name, who, n, pads, low, sd0, sd1 in signals:
        print(f"{name:12s} | {who:12s} | {pads[0]:+.2f}, {pads[1]:+.2f} | {n:2d} of 12 | {low:.2f} | "
              f"{sd0:.2f}, {sd1:.2f}")
    print(f"\nper listed boundary: found (default segmenter); demonstrator (p2, {hands[0]}) and "
          f"partner (p1, {hands[1]}): hand speed m/s, height above the waist m, distance from "
          f"rest m at the listed time, and when the hand leaves (start) / is back at (end) "
          f"rest (more / less than 8 cm from it) relative to the listed time, s")
    print("rep side  | listed | found  | demo speed height dist moves | partner speed height dist moves")
    for r, side, c, fc, *v in rows:
        print(f"{r:3d} {side:5s} | {c:6.2f} | {fc:6.2f} | {v[0]:5.2f} {v[1]:+5.2f} {v[2]:4.2f} {v[3]:+5.2f} | "
              f"{v[4]:5.2f} {v[5]:+5.2f} {v[6]:4.2f} {v[7]:+5.2f}")


def print_grid(shared):
    print("\nthe segmenter on each signal of both people, best of the grid: signal | which | "
          "found | within 0.3 s | within 0.7 s | settings")
    for name, which, n, w3, w7, prm in segmenter_grid(shared):
        print(f"{name:12s} | {which:9s} | {n:2d} | {w3:2d} of 12 | {w7:2d} of 12 | "
              + " ".join(f"{k}={v}" for k, v in prm.items()))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m studies.teach_segmentation",
                                 description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shared", default=os.path.join(os.path.dirname(__file__), "..", "..", "shared"),
                    help="the shared data folder (default ../shared beside the repo)")
    ap.add_argument("--json", help="also write the figures to this file")
    ap.add_argument("--evidence", action="store_true",
                    help="also the candidate signals and the hands at each listed boundary")
    ap.add_argument("--grid", action="store_true",
                    help="also the segmenter run on each candidate signal over a grid (a few s)")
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
    if args.evidence:
        print_evidence(args.shared)
    if args.grid:
        print_grid(args.shared)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rocket": rows, "v1": v1}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

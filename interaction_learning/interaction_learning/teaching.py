"""Teaching a behaviour live, without ROS: the session, the demonstrator, the bags, retraining.

The ``teach`` node (interaction_learning.nodes.teach) is a thin adapter over this module:

* :class:`SessionBuffer` records every tracked body of a session as ``{body_id: joint
  positions}`` per frame (any live source: Azure Kinect markers, Skeleton3D, ROS4HRI bodies);
* :func:`choose_demonstrator` picks the person the robot will play: a given body id, or the body
  standing nearest to the demonstrator's spot in front of the robot (the bodies' positions
  mapped into the robot's frame by the partner_to_robot transform or the tf tree); the other
  body seen longest is the partner;
* :func:`check_presence` refuses a session where one person left before its end;
* :func:`write_session` cuts the session into the repetitions of
  :class:`~interaction_learning.segmentation.RepetitionSegmenter` and writes one demonstration
  bag per repetition, the format ``train`` reads (``group`` = the session, ``active`` = the
  motion inside the repetition, the two people each in their own body frame);
* :class:`BehaviorLibrary` is the folder of taught behaviours (``<root>/<behaviour>/<session>/
  rep_NN``); a new session is staged beside it and moved in only when its model runs;
* :func:`train_and_validate` (``python -m interaction_learning.teaching``: the separate training
  process, so a crash in training never takes the node down) retrains the library with every
  behaviour's bags, cross-validates the taught behaviour over its repetitions (a fold of them
  held out) and writes the model file atomically; progress and the result are printed as
  ``PROGRESS`` / ``RESULT`` lines the node turns into action feedback.
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: the training process pins math threads)

import json
import os
import re
import shutil
import sys

import numpy as np

__all__ = ["TeachError", "SessionBuffer", "choose_demonstrator", "check_presence",
           "session_grid", "write_session", "BehaviorLibrary", "train_and_validate",
           "check_behavior_name", "summary"]

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_\-]{0,63}$")


class TeachError(ValueError):
    """A teaching session or a forget request that cannot go on; the message says why (the
    running model is never changed)."""


def check_behavior_name(name: str) -> str:
    if not NAME_RE.match(name or ""):
        raise TeachError(f"behaviour name {name!r} must be 1-64 letters, digits, '_' or '-' "
                         f"(starting with a letter or digit)")
    return name


class SessionBuffer:
    """Every body's frames of one session: ``add(body_id, stamp_ns, names, positions (J, 3),
    confidences)`` per body and frame (``add_frame`` for a {body_id: (names, positions,
    confidences)} frame); a body's joint names must stay the same. ``max_frames`` per body
    bounds the memory (a later frame is refused with :class:`TeachError`)."""

    def __init__(self, max_frames: int = 200_000):
        self.max_frames = int(max_frames)
        self._bodies = {}
        self.frame_id = ""

    def add(self, body_id, stamp_ns: int, names, positions, confidences=None) -> None:
        body = self._bodies.get(body_id)
        names = tuple(names)
        if body is None:
            body = self._bodies[body_id] = {"names": names, "stamps": [], "pos": [], "conf": []}
        elif names != body["names"]:
            raise TeachError(f"body {body_id}: joint names changed within the session")
        if len(body["stamps"]) >= self.max_frames:
            raise TeachError(f"body {body_id}: more than {self.max_frames} frames in one session")
        if body["stamps"] and stamp_ns <= body["stamps"][-1]:
            return                                          # a repeated or late frame
        p = np.asarray(positions, dtype=np.float64).reshape(len(names), 3)
        c = np.ones(len(names)) if confidences is None or len(confidences) == 0 else \
            np.asarray(confidences, dtype=np.float64)
        body["stamps"].append(int(stamp_ns))
        body["pos"].append(p)
        body["conf"].append(c)

    def add_frame(self, stamp_ns: int, bodies: dict) -> None:
        for body_id, (names, positions, confidences) in bodies.items():
            self.add(body_id, stamp_ns, names, positions, confidences)

    def body_ids(self) -> list:
        return list(self._bodies)

    def n_frames(self, body_id) -> int:
        return len(self._bodies[body_id]["stamps"])

    def span_ns(self) -> tuple:
        """(first, last) stamp over every body, ns (None when empty)."""
        firsts = [b["stamps"][0] for b in self._bodies.values() if b["stamps"]]
        lasts = [b["stamps"][-1] for b in self._bodies.values() if b["stamps"]]
        return (min(firsts), max(lasts)) if firsts else None

    def stream(self, body_id, min_confidence: float = 0.5):
        """One body's frames as a :class:`bagio.SkeletonStream`, low-confidence (or NaN) joints
        held at their last confident position, as :class:`body_tracking.JointHold` holds them
        live (vectorised over the session): a frame with under half its joints confident is
        left out, and so are the frames before the first one with every joint."""
        from .bagio import SkeletonStream
        b = self._bodies[body_id]
        if len(b["stamps"]) < 2:
            raise TeachError(f"body {body_id}: fewer than 2 tracked frames")
        P, C = np.stack(b["pos"]), np.stack(b["conf"])
        good = (C >= min_confidence) & np.all(np.isfinite(P), axis=2)
        ok = good.sum(axis=1) * 2 >= good.shape[1]
        good &= ok[:, None]                         # a rejected frame updates nothing
        full = np.flatnonzero(good.all(axis=1))
        if not len(full):
            raise TeachError(f"body {body_id}: never tracked with every joint at once")
        T, J = good.shape
        last = np.where(good, np.arange(T)[:, None], -1)
        np.maximum.accumulate(last, axis=0, out=last)
        keep = ok & (np.arange(T) >= full[0])
        if keep.sum() < 2:
            raise TeachError(f"body {body_id}: fewer than 2 tracked frames")
        held = P[last[keep], np.arange(J)[None, :]]
        stamps = np.asarray(b["stamps"], dtype=np.int64)[keep]
        return SkeletonStream(names=b["names"], positions=held, stamps_ns=stamps,
                              frame_id=self.frame_id)


def _centroid(buffer, body_id):
    b = buffer._bodies[body_id]
    P = np.stack(b["pos"])
    return np.nanmedian(P.reshape(-1, 3), axis=0)


def choose_demonstrator(buffer: SessionBuffer, body_id: str = "", spot=(0.5, 0.0),
                        to_robot=None, min_frames: int = 10) -> tuple:
    """(demonstrator id, partner id) of a session. ``body_id``: the demonstrator given by id;
    otherwise the body whose median position, mapped into the robot's frame by ``to_robot``
    ((N, 3) -> (N, 3); None: the bodies' frame is the robot's), is horizontally nearest to
    ``spot`` (x, y m). The partner is the other body seen in the most frames. Bodies seen in
    fewer than ``min_frames`` frames do not count."""
    seen = {b: buffer.n_frames(b) for b in buffer.body_ids() if buffer.n_frames(b) >= min_frames}
    if not seen:
        raise TeachError("nobody was tracked during the session")
    if len(seen) < 2:
        only = next(iter(seen))
        raise TeachError(f"no second person: only body {only} was tracked during the session "
                         f"(two people must demonstrate: the partner and the person the robot "
                         f"will play)")
    if body_id:
        if body_id not in seen:
            raise TeachError(f"demonstrator body {body_id} was not tracked in the session "
                             f"(tracked: {sorted(map(str, seen))})")
        demo = body_id
    else:
        where = {b: _centroid(buffer, b) for b in seen}
        if to_robot is not None:
            where = {b: np.asarray(to_robot(p[None]))[0] for b, p in where.items()}
        s = np.asarray(spot, dtype=np.float64)[:2]
        demo = min(where, key=lambda b: float(np.linalg.norm(where[b][:2] - s)))
    partner = max((b for b in seen if b != demo), key=lambda b: seen[b])
    return demo, partner


def check_presence(streams: dict, span_ns: tuple, max_gap: float = 1.0) -> None:
    """Refuse a session where a person left: from their first frame, ``streams`` {role:
    SkeletonStream} must cover the session ``span_ns`` (first, last stamp) to its end with no
    gap longer than ``max_gap`` s (coming in late is not leaving)."""
    gap_ns = int(max_gap * 1e9)
    for role, s in streams.items():
        st = s.stamps_ns
        edges = np.concatenate([st, [span_ns[1]]])
        d = np.diff(edges)
        k = int(np.argmax(d))
        if d[k] > gap_ns:
            at = (edges[k] - span_ns[0]) * 1e-9
            back = "" if k == len(d) - 1 else f", back {(edges[k + 1] - span_ns[0]) * 1e-9:.1f} s"
            raise TeachError(f"the {role} left the session: not tracked from {at:.1f} s{back} "
                             f"(for {d[k] * 1e-9:.1f} s, more than {max_gap:g} s); nothing was "
                             f"learned")


def session_grid(demonstrator, partner, rate: float):
    """Both people on one uniform grid at ``rate`` Hz over their overlap: (t_ns (T,),
    A (T, K, 3) the demonstrator, B (T, J, 3) the partner) -- the online ingestion's grid."""
    from .ingest import align_streams
    d, p = demonstrator, partner
    t_ns, A, B = align_streams(d.stamps_ns, d.positions.reshape(len(d.stamps_ns), -1),
                               p.stamps_ns, p.positions.reshape(len(p.stamps_ns), -1), rate)
    if len(t_ns) < 2:
        raise TeachError("the two people were never tracked at the same time")
    return t_ns, A.reshape(len(t_ns), -1, 3), B.reshape(len(t_ns), -1, 3)


def summary(reps) -> dict:
    """Count and lengths (s) of repetitions, for the feedback and the log."""
    lengths = [round(r.length, 2) for r in reps]
    return {"repetitions": len(reps), "lengths_s": lengths,
            "mean_length_s": round(float(np.mean(lengths)), 2) if lengths else 0.0}


def _slice(stream, lo_ns, hi_ns):
    from .bagio import SkeletonStream
    sel = (stream.stamps_ns >= lo_ns) & (stream.stamps_ns <= hi_ns)
    return SkeletonStream(names=stream.names, positions=stream.positions[sel],
                          stamps_ns=stream.stamps_ns[sel], frame_id=stream.frame_id)


def write_session(folder, behavior: str, session: str, streams: dict, reps, windows, t_ns,
                  rate: float, source: dict | None = None) -> list:
    """One demonstration bag per repetition in ``folder`` (created; written as
    ``folder.partial`` and renamed, so no half session is left): both people's frames within
    the repetition (``streams`` {"opponent": partner, "demonstrator": ...}), info ``group`` =
    ``session``, ``active_s`` = the motion window inside the repetition, ``shared_frame``
    False (each person in their own body frame, as skeleton_ingest's default body_x forward
    computes them). Returns the bag folders."""
    from .bagio import write_demonstration_bag
    folder = os.path.abspath(os.fspath(folder))
    tmp = folder + ".partial"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    out = []
    try:
        for k, (rep, win) in enumerate(zip(reps, windows)):
            lo, hi = int(t_ns[rep.start]), int(t_ns[min(rep.stop, len(t_ns)) - 1])
            part = {r: _slice(s, lo, hi) for r, s in streams.items()}
            if min(len(s.stamps_ns) for s in part.values()) < 2:
                raise TeachError(f"repetition {k}: a person has fewer than 2 frames in it")
            info = {"group": session, "shared_frame": False, "repetition": k,
                    "active_s": [max(win[0] - rep.start, 0) / rate,
                                 max(min(win[1], rep.stop) - rep.start, 1) / rate],
                    "source": dict(source or {}, format="teach", session=session,
                                   session_s=[(lo - int(t_ns[0])) * 1e-9, (hi - int(t_ns[0])) * 1e-9])}
            write_demonstration_bag(os.path.join(tmp, f"rep_{k:02d}"), behavior, rate, None, None,
                                    info=info, skeletons=part)
            out.append(os.path.join(folder, f"rep_{k:02d}"))
        if os.path.exists(folder):
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


class BehaviorLibrary:
    """The folder of taught behaviours: ``<root>/<behaviour>/<session>/rep_NN`` bags.
    Changes are staged and committed by renames, so the folder always holds complete
    behaviours."""

    def __init__(self, root):
        self.root = os.path.abspath(os.fspath(root))
        os.makedirs(self.root, exist_ok=True)

    def behaviors(self) -> list:
        return sorted(d for d in os.listdir(self.root)
                      if not d.startswith(".") and os.path.isdir(os.path.join(self.root, d)))

    def path(self, behavior: str) -> str:
        return os.path.join(self.root, behavior)

    def staging(self, name: str) -> str:
        d = os.path.join(self.root, ".staging", name)
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(os.path.dirname(d), exist_ok=True)
        return d

    def training_sets(self, add: dict | None = None, drop=()) -> dict:
        """{behaviour: folder} of the library with ``add`` ({behaviour: staged folder}: a new
        or replaced behaviour) and without ``drop``."""
        out = {b: self.path(b) for b in self.behaviors() if b not in drop}
        out.update(add or {})
        return out

    def commit(self, behavior: str, staged: str | None) -> str | None:
        """Move ``staged`` in as ``behavior`` (None: remove the behaviour); returns the
        folder the old one was moved to (for :meth:`rollback`), or None."""
        trash = os.path.join(self.root, ".trash")
        os.makedirs(trash, exist_ok=True)
        old = None
        if os.path.exists(self.path(behavior)):
            old = os.path.join(trash, f"{behavior}.{os.getpid()}.{len(os.listdir(trash))}")
            os.replace(self.path(behavior), old)
        if staged is not None:
            os.replace(staged, self.path(behavior))
        return old

    def rollback(self, behavior: str, old: str | None, staged: str | None) -> None:
        if staged is not None and os.path.exists(self.path(behavior)):
            os.replace(self.path(behavior), staged)
        if old is not None:
            os.replace(old, self.path(behavior))

    def purge(self) -> None:
        shutil.rmtree(os.path.join(self.root, ".trash"), ignore_errors=True)


# -- the training process --------------------------------------------------------------------
def _say(kind, **fields):
    print(kind, json.dumps(fields), flush=True)


def _replay(engine, bag, rate):
    """The engine on one bag's partner stream as skeleton_ingest would publish it: (selected
    behaviour per active frame, response RMSE m, hold-still RMSE m over the active frames)."""
    from .bagio import read_demonstration_bag
    from .features import feature_names
    demo = read_demonstration_bag(bag)
    t, A, B = demo.aligned_features(rate, "positions")
    s, e = demo.active_frames(t)
    names = feature_names(demo.opponent_skeleton.names)
    engine.reset()
    sel, pred = [], []
    for row in B:
        r = engine.step(names, row)
        sel.append(r.behavior)
        pred.append(r.mean)
    pred = np.asarray(pred)
    err = float(np.sqrt(np.mean((pred[s:e] - A[s:e]) ** 2)))
    still = float(np.sqrt(np.mean((A[s:e] - A[:1]) ** 2)))
    return sel[s:e], err, still


def train_and_validate(sets: dict, out: str, behavior: str | None = None, algorithm="ppca_im",
                       rate: float = 10.0, params: dict | None = None, say=_say) -> dict:
    """Train a library on ``sets`` ({behaviour: bag folder}), write ``out`` atomically and
    check it: it loads like interaction_inference loads it; with ``behavior`` (the one being
    taught) and at least 3 of its repetitions, a fold of every third repetition is held out,
    a library trained without it answers the held-out repetitions (response RMSE against the
    demonstrator's, against standing still; how often the behaviour is recognised); the
    model is refused when it answers worse than standing still. Returns the figures; raises
    :class:`TeachError` with the reason."""
    from .bagio import find_bags
    from .cli.train import TrainingError, train_from_bags
    from .inference import InteractionEngine
    labelled = [(b, f) for b, f in sets.items()]
    if not labelled:
        raise TeachError("no behaviour left to train on (the library would be empty)")
    common = dict(algorithm=algorithm, params=dict(params or {}), rate=rate,
                  features="positions", include_held_out=True)
    report = {"behaviors": sorted(sets)}
    if behavior is not None:
        reps = find_bags([sets[behavior]])
        held = reps[2::3] if len(reps) >= 3 else []
        if held:
            say("PROGRESS", phase="validating", progress=0.0,
                message=f"cross-validation: {len(held)} of {len(reps)} repetitions held out")
            fold_sets = [(b, f) for b, f in labelled if b != behavior]
            fold_sets += [(behavior, r) for r in reps if r not in held]
            fold = out + ".fold.npz"
            try:
                train_from_bags(labelled=fold_sets, out=fold, **common)
                engine = InteractionEngine.load(fold, algorithm)
                errs, stills, hits, n = [], [], 0, 0
                for bag in held:
                    sel, err, still = _replay(engine, bag, rate)
                    errs.append(err)
                    stills.append(still)
                    hits += sum(s == behavior for s in sel)
                    n += len(sel)
            except TrainingError as exc:
                raise TeachError(f"cross-validation failed: {exc}") from None
            finally:
                if os.path.exists(fold):
                    os.remove(fold)
            report.update(cv_rmse_cm=round(100 * float(np.mean(errs)), 2),
                          still_rmse_cm=round(100 * float(np.mean(stills)), 2),
                          cv_recognised=round(hits / max(n, 1), 3), cv_held_out=len(held))
            say("PROGRESS", phase="validating", progress=0.5,
                message=f"held-out repetitions: response {report['cv_rmse_cm']} cm RMSE "
                        f"(standing still {report['still_rmse_cm']} cm), recognised "
                        f"{100 * report['cv_recognised']:.0f} % of active frames")
            if report["cv_rmse_cm"] >= report["still_rmse_cm"]:
                raise TeachError(f"the new model answers held-out repetitions worse than standing "
                                 f"still ({report['cv_rmse_cm']} cm vs {report['still_rmse_cm']} "
                                 f"cm RMSE): the repetitions do not agree with each other")

    def progress(line):
        m = re.match(r"\[train\] read (\d+)/(\d+)", line)
        if m:
            say("PROGRESS", phase="training", progress=0.8 * int(m.group(1)) / int(m.group(2)),
                message=line)
    say("PROGRESS", phase="training", progress=0.0, message=f"training on {len(sets)} behaviours")
    try:
        lib, meta, data = train_from_bags(labelled=labelled, out=out, say=progress,
                                          command=f"teach {behavior or ''}".strip(), **common)
    except TrainingError as exc:
        raise TeachError(str(exc)) from None
    say("PROGRESS", phase="training", progress=1.0, message=f"wrote {out}")
    try:
        InteractionEngine.load(out, algorithm)          # the checks ~/load_model makes
    except Exception as exc:
        os.remove(out)
        raise TeachError(f"the new model does not load: {exc}") from None
    report.update(model=os.path.abspath(out), trials=data.n_trials, frames=data.n_frames)
    return report


def main(argv=None):
    """``python -m interaction_learning.teaching --set NAME=FOLDER ... --out MODEL``: the
    training process of the teach node (see :func:`train_and_validate`)."""
    import argparse
    ap = argparse.ArgumentParser(prog="python -m interaction_learning.teaching",
                                 description=main.__doc__)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=FOLDER",
                    help="a behaviour and the folder of its demonstration bags (repeatable)")
    ap.add_argument("--out", required=True, help="model file to write (atomically)")
    ap.add_argument("--behavior", help="the behaviour being taught (cross-validated)")
    ap.add_argument("--algorithm", default="ppca_im")
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--params", default="{}", help="the algorithm's parameters, JSON")
    args = ap.parse_args(argv)
    sets = {}
    for item in args.set:
        name, sep, folder = item.partition("=")
        if not sep:
            ap.error(f"--set takes NAME=FOLDER, got {item!r}")
        sets[name] = folder
    try:
        report = train_and_validate(sets, args.out, args.behavior, args.algorithm, args.rate,
                                    json.loads(args.params))
    except (TeachError, OSError, ValueError) as exc:
        _say("RESULT", success=False, message=str(exc))
        return 2
    _say("RESULT", success=True, message="trained", **report)
    return 0


if __name__ == "__main__":
    sys.exit(main())

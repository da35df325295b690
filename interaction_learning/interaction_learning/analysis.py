"""Analysis of a recorded pipeline run and the offline experiments of the report (no ROS).

* :func:`read_topics`: a recorded bag as {topic: [(log time ns, message)]}.
* :func:`analyse_replays`: per replayed trial, how many observations, responses and commands
  the pipeline produced, the response error against the demonstrator's recorded angles (matched
  by stamp) and the recognition during the attack.
* :func:`generalisation`: the paper's Fig. 7 experiment (train on some trials, follow an unseen
  one) for every registered algorithm.
"""
from __future__ import annotations

import numpy as np

from . import contract as rt

__all__ = ["read_topics", "analyse_replays", "generalisation", "summarise", "RECOGNITION_WINDOW_S"]

# Recognition is scored from 0.6 to 1.3 s after the attack onset (the attack is under way).
RECOGNITION_WINDOW_S = (0.6, 1.3)
KEY_MOMENT_S = 0.9          # snapshots: the attack at its height, this long after the onset


def read_topics(bag) -> dict:
    """{absolute topic: [(log time ns, msg)]} of a recorded bag."""
    from rosbags.rosbag2 import Reader
    from .bagio import typestore
    ts = typestore()
    out = {}
    with Reader(bag) as r:
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype)))
    return out


def _stamp(m) -> int:
    return rt.stamp_to_ns(m.header.stamp)


def analyse_replays(data: dict, segments, behaviors, read_bag, tail_s: float = 0.5):
    """``data`` from :func:`read_topics`; ``segments`` [(label, bag id, wall t0, wall t1)] of
    the replays; ``read_bag(bag id)`` -> Demonstration. Returns (rows, key moments) where a key
    moment is (label, bag id, stamp ns, lo ns, hi ns)."""
    from interaction_msgs.msg import AgentPosture   # the message constant, not a literal
    tracked = AgentPosture.TRACKING_TRACKED
    topic = {k: data.get(rt.bag_topic(k), []) for k in rt.PIPELINE_TOPICS}
    missing = [k for k, v in topic.items() if not v]
    if missing:
        raise RuntimeError(f"the recording lacks {missing}: { {t: len(v) for t, v in data.items()} }")
    obs, resp, beh, cmds = (topic[k] for k in (rt.OBSERVED, rt.RESPONSE, rt.BEHAVIORS, rt.NAO_JOINT_COMMANDS))
    rows, key_moments = [], []
    for label, bag, w0, w1 in segments:
        lo, hi = rt.seconds_to_ns(w0), rt.seconds_to_ns(w1 + tail_s)
        d = read_bag(bag)
        # The demonstrator's recorded angles by stamp, continuous over the stream as the
        # pipeline's ingestion makes them.
        truth = dict(zip(d.demonstrator_stamps_ns.tolist(), d.demonstrator))
        o = [m for t, m in obs if lo <= t <= hi and m.tracking_state == tracked]
        rs = [m for t, m in resp if lo <= t <= hi]
        bs = [m for t, m in beh if lo <= t <= hi]
        err = [np.asarray(m.positions) - truth[_stamp(m)] for m in rs if _stamp(m) in truth]
        rmse = float(np.sqrt(np.mean(np.square(err)))) if err else float("nan")
        t_first = min(_stamp(m) for m in rs) if rs else 0
        onset = d.info.get("attack_onset", 2.0)
        a, b = RECOGNITION_WINDOW_S
        win = [m.selected_behavior for m in bs if onset + a < rt.ns_to_seconds(_stamp(m) - t_first) < onset + b]
        seen = d.behavior in behaviors
        acc = float(np.mean([s == d.behavior for s in win])) if win else float("nan")
        rows.append(dict(trial=bag, behavior=d.behavior, seen=seen, responses=len(rs),
                         commands=sum(1 for t, _ in cmds if lo <= t <= hi), observations=len(o),
                         rmse_rad=rmse, recognition=acc if seen else None,
                         selected=max(set(win), key=win.count) if win else ""))
        key_moments.append((label, bag, t_first + rt.seconds_to_ns(onset + KEY_MOMENT_S), lo, hi))
    return rows, key_moments


def generalisation(train_demos, test_trial, height, params_by_algorithm, seed: int = 0):
    """Fig. 7: fit every algorithm in ``params_by_algorithm`` ({name: params}) on
    ``train_demos``, follow the unseen ``test_trial`` (times s, A, B); ``height(A)`` -> (T,)
    the quantity compared (e.g. the blocking wrist's height). Returns ({title: (t, prediction)},
    {title: RMS error over all frames}, {title: RMS error from frame tau on}) where the last
    compares the frames every model answers with real history (PPCA-IM's first tau frames are
    primed with the first frame)."""
    from .library import InteractionLibrary
    t, A, B = test_trial
    preds, err_all, err_hist = {}, {}, {}
    truth = height(A)
    skip = max(int(p.get("tau", 0)) for p in params_by_algorithm.values())
    for algo, params in params_by_algorithm.items():
        lib = InteractionLibrary(algo, random_state=seed, **params).fit(train_demos)
        h = height(lib.predict(B)["mean"])
        title = lib.model.title
        preds[title] = (t - t[0], h)
        err_all[title] = float(np.sqrt(np.mean((h - truth) ** 2)))
        err_hist[title] = float(np.sqrt(np.mean((h[skip:] - truth[skip:]) ** 2)))
    return preds, err_all, err_hist


def summarise(rows) -> dict:
    """Recognition (seen behaviours) and response RMSE over the replays."""
    rec = [r["recognition"] for r in rows if r["recognition"] is not None]
    return {"recognition_accuracy": float(np.nanmean(rec)) if rec else float("nan"),
            "response_rmse_rad": float(np.nanmean([r["rmse_rad"] for r in rows]))}

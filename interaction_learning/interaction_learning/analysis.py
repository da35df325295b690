"""Analysis of a recorded pipeline run and the offline experiments of the report (no ROS).

* :func:`read_topics`: a recorded bag as {topic: [(log time ns, message)]}.
* :func:`analyse_replays`: per replayed trial, how many observations, responses and commands
  the pipeline produced, the response error against the demonstrator's recorded angles (matched
  by stamp) and the recognition during the attack.
* :func:`wrist_lag`: per replayed trial, the robot's wrist lag behind the demonstrator's.
* :func:`generalisation`: the paper's Fig. 7 experiment (train on some trials, follow an unseen
  one) for every registered algorithm.
"""
from __future__ import annotations

import numpy as np

from interaction_ros.topics import BEHAVIORS, NAO_JOINT_COMMANDS, NAO_JOINT_STATES, OBSERVED, PIPELINE_TOPICS, RESPONSE, bag_topic
from interaction_ros.stamps import ns_to_seconds, seconds_to_ns, stamp_to_ns

__all__ = ["read_topics", "analyse_replays", "generalisation", "summarise", "wrist_lag",
           "response_rmse_ahead", "RECOGNITION_WINDOW_S"]

# Recognition is scored from 0.6 to 1.3 s after the attack onset (the attack is under way).
RECOGNITION_WINDOW_S = (0.6, 1.3)
KEY_MOMENT_S = 0.9          # snapshots: the attack at its height, this long after the onset


def read_topics(bag) -> dict:
    """{absolute topic: [(log time ns, msg)]} of a recorded bag."""
    from .bagio import bag_reader, typestore
    ts = typestore()
    out = {}
    with bag_reader(bag) as r:
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype)))
    return out


def _stamp(m) -> int:
    return stamp_to_ns(m.header.stamp)


def analyse_replays(data: dict, segments, behaviors, read_bag, tail_s: float = 0.5):
    """``data`` from :func:`read_topics`; ``segments`` [(label, bag id, wall t0, wall t1)] of
    the replays; ``read_bag(bag id)`` -> Demonstration. Returns (rows, key moments) where a key
    moment is (label, bag id, stamp ns, lo ns, hi ns)."""
    from interaction_msgs.msg import AgentPosture   # the message constant, not a literal
    tracked = AgentPosture.TRACKING_TRACKED
    topic = {k: data.get(bag_topic(k), []) for k in PIPELINE_TOPICS}
    missing = [k for k, v in topic.items() if not v]
    if missing:
        raise RuntimeError(f"the recording lacks {missing}: { {t: len(v) for t, v in data.items()} }")
    obs, resp, beh, cmds = (topic[k] for k in (OBSERVED, RESPONSE, BEHAVIORS, NAO_JOINT_COMMANDS))
    rows, key_moments = [], []
    for label, bag, w0, w1 in segments:
        lo, hi = seconds_to_ns(w0), seconds_to_ns(w1 + tail_s)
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
        win = [m.selected_behavior for m in bs if onset + a < ns_to_seconds(_stamp(m) - t_first) < onset + b]
        seen = d.behavior in behaviors
        acc = float(np.mean([s == d.behavior for s in win])) if win else float("nan")
        rows.append(dict(trial=bag, behavior=d.behavior, seen=seen, responses=len(rs),
                         commands=sum(1 for t, _ in cmds if lo <= t <= hi), observations=len(o),
                         rmse_rad=rmse, recognition=acc if seen else None,
                         selected=max(set(win), key=win.count) if win else ""))
        key_moments.append((label, bag, t_first + seconds_to_ns(onset + KEY_MOMENT_S), lo, hi))
    return rows, key_moments


def wrist_lag(data: dict, segments, read_bag, robot_hands, demonstrator_hands, dt: float = 0.01,
              max_lag: float = 0.6, tail_s: float = 0.5) -> dict:
    """Per replayed trial, how long the robot's wrists trail the demonstrator's: the
    cross-correlation peak (:func:`interaction_learning.delay.estimate_lag`, both hands' x, y, z
    in the robot's torso frame, on a ``dt`` grid) of the robot's hands from its recorded joint
    states (``robot_hands(JointState) -> (2, 3)``, e.g. forward kinematics) against the
    demonstrator's hand targets from the replayed bag (``demonstrator_hands(angles (54,)) ->
    (2, 3)``, e.g. the retargeting correspondence) put on the run's clock: a bag stamp maps to
    the time the replay delivered that partner frame, estimated as the 10th percentile of (log
    time - stamp) of the trial's observations (``interaction/observed``: the replay's pacing
    plus the ingest's processing of a frame on the model's grid, ~1 ms; the percentile leaves out
    the observations that waited for a later frame). Returns {trial: {"wrist_lag_ms",
    "wrist_lag_corr"}} (None where a trial has too little of either)."""
    from .delay import estimate_lag, resample
    human = data.get(bag_topic(OBSERVED), [])
    states = data.get(bag_topic(NAO_JOINT_STATES), [])
    out = {}
    for _label, bag, w0, w1 in segments:
        lo, hi = seconds_to_ns(w0), seconds_to_ns(w1 + tail_s)
        hs = [(t, _stamp(m)) for t, m in human if lo <= t <= hi]
        js = [m for t, m in states if lo <= t <= hi]
        out[bag] = {"wrist_lag_ms": None, "wrist_lag_corr": None}
        if len(hs) < 10 or len(js) < 10:
            continue
        offset = int(np.percentile([t - s for t, s in hs], 10))   # bag stamp -> run clock, ns
        d = read_bag(bag)
        td = ns_to_seconds(d.demonstrator_stamps_ns + offset - lo)
        demo = np.stack([np.asarray(demonstrator_hands(a), float).ravel() for a in d.demonstrator])
        tr = ns_to_seconds(np.array([_stamp(m) for m in js]) - lo)
        robot = np.stack([np.asarray(robot_hands(m), float).ravel() for m in js])
        order = np.argsort(tr, kind="stable")
        tr, robot = tr[order], robot[order]
        a, b = max(td[0], tr[0]), min(td[-1], tr[-1])
        if b - a < 4 * max_lag:
            continue
        grid = np.arange(a, b, dt)
        lag, corr = estimate_lag(resample(td, demo, grid), resample(tr, robot, grid), dt, max_lag)
        if np.isfinite(lag):
            out[bag] = {"wrist_lag_ms": round(1e3 * lag, 1), "wrist_lag_corr": round(corr, 3)}
    return out


def response_rmse_ahead(data: dict, segments, read_bag, lookahead_s: float, tail_s: float = 0.5) -> dict:
    """Per replayed trial, the RMS error (rad) of the responses against the demonstrator's
    recorded angles ``lookahead_s`` after each response's observation stamp (the time an
    anticipating response is meant for; the nearest recorded frame within 20 ms): {trial: rmse}."""
    resp = data.get(bag_topic(RESPONSE), [])
    shift = seconds_to_ns(lookahead_s)
    out = {}
    for _label, bag, w0, w1 in segments:
        lo, hi = seconds_to_ns(w0), seconds_to_ns(w1 + tail_s)
        d = read_bag(bag)
        st = np.asarray(d.demonstrator_stamps_ns)
        err = []
        for t, m in resp:
            if not lo <= t <= hi:
                continue
            want = _stamp(m) + shift
            j = int(np.clip(np.searchsorted(st, want), 1, len(st) - 1))
            j = j if abs(st[j] - want) < abs(st[j - 1] - want) else j - 1
            if abs(st[j] - want) <= 20_000_000:
                err.append(np.asarray(m.positions) - d.demonstrator[j])
        out[bag] = float(np.sqrt(np.mean(np.square(err)))) if err else None
    return out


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
    out = {"recognition_accuracy": float(np.nanmean(rec)) if rec else float("nan"),
           "response_rmse_rad": float(np.nanmean([r["rmse_rad"] for r in rows]))}
    ahead = [r["rmse_rad_at_lookahead"] for r in rows if r.get("rmse_rad_at_lookahead") is not None]
    if ahead:         # the responses against the demonstrator at the time they are meant for
        out["response_rmse_rad_at_lookahead"] = float(np.mean(ahead))
    lags = [r["wrist_lag_ms"] for r in rows if r.get("wrist_lag_ms") is not None]
    if lags:          # the robot's wrist behind the demonstrator's (wrist_lag), over the replays
        out["wrist_lag_ms_median"] = float(np.median(lags))
        out["wrist_lag_ms_max"] = float(np.max(lags))
    return out

#!/usr/bin/env python3
"""The project's main job, end to end (run by scripts/main.sh inside the workspace environment):

1. train PPCA-IM and PM-IM libraries from the sample bags (held-out trials excluded);
2. start skeleton_ingest, interaction_inference, retarget and nao_sim as separate processes (as
   `ros2 run` would), replay held-out trials through them with bag_replay at real speed, and
   record the pipeline's topics with bag_record;
3. analyse the recording and write a report folder (index.html + README.md with PNG figures:
   latent trajectories, runtime, generalisation, behaviour likelihoods, NAO snapshots);
4. print a summary.

usage: scripts/main_job.py [--out DIR] [--quick]
  --quick: one behaviour pair and two short replays (the test suite runs this)
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
from interaction_learning import contract as rt

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BAGS = os.path.join(ROOT, "bags")
INSTALL = os.path.join(ROOT, "install")


def exe(pkg, name):
    return os.path.join(INSTALL, pkg, "lib", pkg, name)


def say(*a):
    print("[main]", *a, flush=True)


class Graph:
    """The pipeline's processes; logs go to out/logs."""

    def __init__(self, logdir):
        self.logdir = logdir
        os.makedirs(logdir, exist_ok=True)
        self.procs = {}

    def start(self, key, pkg, name, *args):
        log = open(os.path.join(self.logdir, f"{key}.log"), "w")
        self.procs[key] = subprocess.Popen([exe(pkg, name), *map(str, args)], stdout=log,
                                           stderr=subprocess.STDOUT, start_new_session=True)
        return self.procs[key]

    def stop(self, key, timeout=15):
        p = self.procs.pop(key, None)
        if p is None or p.poll() is not None:
            return
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()

    def stop_all(self):
        for key in list(self.procs):
            self.stop(key)

    def check(self):
        dead = {k: p.returncode for k, p in self.procs.items() if p.poll() is not None}
        if dead:
            raise RuntimeError(f"pipeline processes exited early: {dead} (see {self.logdir})")


def wait_for_graph(topics_pub, topics_sub, timeout=60.0):
    import rclpy
    rclpy.init()
    node = rclpy.create_node("main_job_probe")
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(node.count_publishers(t) > 0 for t in topics_pub) and \
                    all(node.count_subscribers(t) > 0 for t in topics_sub):
                return True
            rclpy.spin_once(node, timeout_sec=0.1)
        return False
    finally:
        node.destroy_node()
        rclpy.shutdown()


def read_topics(bag):
    """{topic: [(log time ns, msg)]} of a recorded bag."""
    from rosbags.rosbag2 import Reader
    from interaction_learning.bagio import typestore
    ts = typestore()
    out = {}
    with Reader(bag) as r:
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, ts.deserialize_cdr(raw, conn.msgtype)))
    return out


def stamp(m):
    return rt.stamp_to_ns(m.header.stamp)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(ROOT, "out"), help="output folder (default out/)")
    ap.add_argument("--quick", action="store_true", help="small and short (used by the tests)")
    args = ap.parse_args(argv)
    t_job = time.perf_counter()
    out = os.path.abspath(args.out)
    report = os.path.join(out, "report")
    models = os.path.join(out, "models")
    for d in (report, models):
        os.makedirs(d, exist_ok=True)

    from interaction_learning import skeleton as sk
    from interaction_learning.bagio import read_demonstration_bag
    from interaction_learning.cli import train as train_cli
    from interaction_learning.model_io import load_library

    # -- 1. train --------------------------------------------------------------------------
    if args.quick:
        # A kneeling defence too: the free-standing NAO squats with both feet planted.
        train_sets = [os.path.join(BAGS, "high_five"), os.path.join(BAGS, "handover")] + [
            os.path.join(BAGS, "martial_arts", f"kick_left_low_{k:02d}") for k in range(3)]
        replay = [("high_five", "high_five/high_five_03"), ("handover", "handover/handover_03"),
                  ("kick_left_low", "martial_arts/kick_left_low_03")]
        states, task = "12", "high_five + handover + kick_left_low"
    else:
        train_sets = [os.path.join(BAGS, "martial_arts")]
        replay = [("kick_left_low", "martial_arts/kick_left_low_03"),
                  ("punch_right_high", "martial_arts/punch_right_high_03"),
                  ("hook_left", "martial_arts/hook_left_03"),
                  ("uppercut_right", "martial_arts/uppercut_right_03"),
                  ("punch_right_centre (unseen)", "boxing/punch_right_centre_03")]
        states, task = "30", "martial arts (12 behaviours)"
    say(f"1/4 training on {task}")
    lib_paths = {}
    for algo in ("pm_im", "ppca_im"):
        lib_paths[algo] = os.path.join(models, f"{algo}.npz")
        extra = ["--states", states] if algo == "pm_im" else ["--latent-dims", "7"]
        rc = train_cli.main([*train_sets, "--out", lib_paths[algo], "--algorithm", algo, "--quiet", *extra])
        if rc != 0:
            raise SystemExit(f"training {algo} failed")
        lib, meta = load_library(lib_paths[algo])
        say(f"   {algo}: {len(lib.behaviors_)} behaviours, {sum(meta['provenance']['trials'].values())} "
            f"trials -> {lib_paths[algo]}")

    # -- 2. the graph ----------------------------------------------------------------------
    say("2/4 starting skeleton_ingest, interaction_inference, retarget, nao_sim, bag_record")
    rec = os.path.join(out, "pipeline_bag")
    shutil.rmtree(rec, ignore_errors=True)
    g = Graph(os.path.join(out, "logs"))
    segments = []
    try:
        g.start("ingest", "interaction_learning", "skeleton_ingest", "--ros-args", "-p", "input_qos:=reliable",
                "-p", f"model:={lib_paths['pm_im']}")
        g.start("inference", "interaction_learning", "interaction_inference", "--ros-args",
                "-p", f"model:={lib_paths['pm_im']}")
        g.start("retarget", "nao_retarget", "retarget", "--ros-args", "-p", "timeout:=0.5")
        g.start("sim", "nao_sim_bridge", "nao_sim", "--ros-args", "-p", "floating:=true",
                "-p", f"snapshot_dir:={os.path.join(out, 'snapshots')}")
        topics = ["/interaction/observed", "/interaction/response", "/interaction/behaviors",
                  "/nao/joint_commands", "/nao/joint_states", rt.bag_topic(rt.NAO_ODOM)]
        if not wait_for_graph(topics, ["/human/joint_states", "/interaction/observed",
                                       "/interaction/response", "/nao/joint_commands"]):
            g.check()
            raise RuntimeError("the pipeline nodes did not come up within 60 s")
        g.start("record", "interaction_learning", "bag_record", *topics, "--out", rec)
        time.sleep(3.0)         # the recorder discovers the topics' types
        g.check()
        for label, rel in replay:
            bag = os.path.join(BAGS, rel)
            say(f"   replaying {rel} ({label}) at real speed")
            t0 = time.time()
            r = subprocess.run([exe("interaction_learning", "bag_replay"), bag, "--topics",
                                "/human/joint_states", "--wait-for-subscribers", "20", "--delay", "0.3",
                                "--quiet"], capture_output=True, text=True, timeout=120)
            if r.returncode != 0:
                raise RuntimeError(f"bag_replay failed: {r.stderr}")
            segments.append((label, rel, t0, time.time()))
            time.sleep(1.0)     # tracking loss between trials: the pipeline resets, NAO rests
            g.check()
        g.stop("record")
    finally:
        g.stop_all()

    # -- 3. analysis -----------------------------------------------------------------------
    say("3/4 analysing the recording and writing the report")
    data = read_topics(rec)
    lib, meta = load_library(lib_paths["pm_im"])
    behaviors = list(lib.behaviors_)
    obs = data.get("/interaction/observed", [])
    resp = data.get("/interaction/response", [])
    beh = data.get("/interaction/behaviors", [])
    cmds = data.get("/nao/joint_commands", [])
    states_msgs = data.get("/nao/joint_states", [])
    if not (obs and resp and beh and cmds and states_msgs):
        raise RuntimeError(f"the recording lacks topics: { {t: len(v) for t, v in data.items()} }")
    summary_rows = []
    key_moments = []
    for label, rel, w0, w1 in segments:
        lo, hi = int(w0 * 1e9), int(w1 * 1e9) + int(0.5e9)
        d = read_demonstration_bag(os.path.join(BAGS, rel))
        # The demonstrator's recorded angles by stamp, continuous over the stream as the
        # pipeline's ingestion makes them.
        truth = dict(zip(d.demonstrator_stamps_ns.tolist(), d.demonstrator))
        o = {stamp(m): t for t, m in obs if lo <= t <= hi and m.tracking_state == 1}
        rs = [(t, m) for t, m in resp if lo <= t <= hi]
        bs = [(t, m) for t, m in beh if lo <= t <= hi]
        ncmd = sum(1 for t, m in cmds if lo <= t <= hi)
        err = [np.asarray(m.positions) - truth[stamp(m)] for _, m in rs if stamp(m) in truth]
        rmse = float(np.sqrt(np.mean(np.square(err)))) if err else float("nan")
        t_first = min(stamp(m) for _, m in rs) if rs else 0
        onset = d.info.get("attack_onset", 2.0)
        win = [(m.selected_behavior) for _, m in bs
               if onset + 0.6 < (stamp(m) - t_first) * 1e-9 < onset + 1.3]
        true_name = d.behavior
        acc = float(np.mean([s == true_name for s in win])) if win else float("nan")
        seen = true_name in behaviors
        summary_rows.append(dict(trial=rel, behavior=true_name, seen=seen, responses=len(rs), commands=ncmd,
                                 observations=len(o), rmse_rad=rmse,
                                 recognition=acc if seen else None,
                                 selected=max(set(win), key=win.count) if win else ""))
        # Key moment: the attack at its height.
        key_moments.append((label, rel, t_first + int((onset + 0.9) * 1e9), lo, hi))

    # The free-standing NAO: balance per replayed trial (recorded states), the ROS-free replay of
    # every defence and the hand-error / balance-margin trade-off.
    from nao_sim_bridge import balance_report as br
    balance = br.recorded_balance(data, segments)
    for row in summary_rows:
        b = balance[row["trial"]]
        row.update({k: b.get(k) for k in ("floating", "fell", "min_support_margin_cm", "foot_slip_cm",
                                          "hand_error_cm", "fell_reason")})
    say("   balance replay of the defences (no ROS, MuJoCo faster than real time)")
    offline = br.offline_balance(BAGS, report, quick=args.quick, log=say)

    # End-to-end latency through the graph, measured where it is exact: one process publishes
    # the skeleton stream at 30 Hz and receives the NAO commands (same monotonic clock).
    from interaction_learning.cli.graph_latency import measure
    say("   measuring end-to-end latency (30 Hz skeleton in -> response / NAO command out)")
    lat = {}
    for key, retarget in (("response", False), ("nao_command", True)):
        res = measure(lib_paths["pm_im"], os.path.join(BAGS, replay[0][1]), rates=(30.0,),
                      sustain_rates=(), retarget=retarget, seconds=5.0)["latency"][0]
        lat[key] = [round(res["p50_ms"], 2), round(res["p99_ms"], 2)]

    # -- 4. figures ------------------------------------------------------------------------
    from interaction_learning import report as rp
    figs = {}
    from interaction_learning.dataset import load_training_set
    # Fig. 3/4: latent trajectories of one defence, tau 0 vs 20.
    defence = "punch_right_high"
    tr = load_training_set(labelled=[(defence, os.path.join(BAGS, "martial_arts", f"{defence}_{k:02d}"))
                                     for k in range(3)], rate=10.0)
    test = read_demonstration_bag(os.path.join(BAGS, "martial_arts", f"{defence}_03")).aligned(10.0)
    fist, _ = sk.forward_kinematics(test[2])
    forward = fist[:, sk.JOINTS.index("RightHand"), 2]          # the punching fist, forward (cm)
    figs["latent"] = rp.latent_figure(tr.demos[defence], (test[1], test[2]), forward,
                                      os.path.join(report, "fig_latent_tau.png"))
    # Fig. 6: runtime.
    from interaction_learning.cli import benchmark as bench
    rows = bench._core(argparse.Namespace(quick=not args.quick, tiny=args.quick, seed=0))["latency"]
    figs["runtime"] = rp.runtime_figure(rows, os.path.join(report, "fig_runtime.png"))
    # Fig. 7: generalisation, trained on high and low right punches, tested on a centre punch.
    gen = load_training_set(labelled=[("punch_right", os.path.join(BAGS, "boxing", f"punch_right_{h}_{k:02d}"))
                                      for h in ("high", "low") for k in range(3)], rate=10.0)
    tgen = read_demonstration_bag(os.path.join(BAGS, "boxing", "punch_right_centre_03"))
    t_g, A_g, B_g = tgen.aligned(10.0)
    from interaction_learning.library import InteractionLibrary
    from interaction_learning.evaluation import wrist_positions
    hips = np.asarray(sk.default_offsets()["Hips"])
    height = lambda A: wrist_positions(A)[:, 0, 1] + hips[1]   # noqa: E731  the blocking (left) wrist
    preds = {}
    gen_err = {}
    for algo, params in (("ppca_im", dict(tau=20, n_components=7)),
                         ("pm_im", dict(n_states=int(states)))):
        glib = InteractionLibrary(algo, random_state=0, **params).fit(gen.demos)
        r = glib.predict(B_g)
        name = glib.model.title
        preds[name] = (t_g - t_g[0], height(r["mean"]))
        gen_err[name] = float(np.sqrt(np.mean((height(r["mean"]) - height(A_g)) ** 2)))
    figs["generalisation"] = rp.generalisation_figure(
        t_g - t_g[0], height(A_g), preds, os.path.join(report, "fig_generalisation.png"),
        "Defence against an unseen centre punch; models trained on high and low punches (paper Fig. 7)")
    # Fig. 8: likelihoods over the replay.
    tb0 = beh[0][0]
    figs["likelihoods"] = rp.likelihood_figure(
        [(t - tb0) * 1e-9 for t, _ in beh], behaviors, [list(m.log_likelihoods) for _, m in beh],
        [m.selected_index for _, m in beh],
        [((w0 * 1e9 - tb0) * 1e-9, (w1 * 1e9 - tb0) * 1e-9, label) for label, _, w0, w1 in segments],
        os.path.join(report, "fig_likelihoods.png"))
    # Snapshots: opponent, demonstrator and the simulated NAO at the attack's height.
    figs["snapshots"] = snapshots(key_moments, obs, states_msgs, report, data.get(rt.bag_topic(rt.NAO_ODOM), []))
    figs["balance_tradeoff"] = offline["figure"]

    # -- summary ---------------------------------------------------------------------------
    summary = {
        "task": task, "behaviors": behaviors, "trials": summary_rows,
        "recognition_accuracy": float(np.nanmean([r["recognition"] for r in summary_rows
                                                  if r["recognition"] is not None])),
        "response_rmse_rad": float(np.nanmean([r["rmse_rad"] for r in summary_rows])),
        "latency_observation_to_response_ms_p50_p99": lat["response"],
        "latency_observation_to_nao_command_ms_p50_p99": lat["nao_command"],
        "generalisation_wrist_height_rms_cm": gen_err,
        "balance_replay": offline["rows"], "balance_tradeoff": offline["sweep"],
        "commands": len(cmds), "joint_states": len(states_msgs), "figures": figs,
        "recording": rec, "wall_time_s": round(time.perf_counter() - t_job, 1),
    }
    with open(os.path.join(report, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1, default=str)
    write_report(report, summary)
    say("4/4 summary")
    print(f"  task: {task}; behaviours: {len(behaviors)}")
    print(f"  {'trial':38s} {'behaviour':22s} {'seen':5s} {'responses':>9s} {'RMSE rad':>9s} {'recog.':>7s}  selected")
    for r in summary_rows:
        rec_s = f"{100 * r['recognition']:6.0f}%" if r["recognition"] is not None else "      -"
        print(f"  {r['trial']:38s} {r['behavior']:22s} {str(r['seen']):5s} {r['responses']:9d} "
              f"{r['rmse_rad']:9.4f} {rec_s}  {r['selected']}")
    for r in summary_rows:
        print(f"  free-standing NAO, {r['trial']}: {_balance_cells(r)}")
    print(f"  balance replay (no ROS): {len(summary['balance_replay'])} trials, "
          f"{sum(r['fell'] for r in summary['balance_replay'])} falls")
    print(f"  recognition accuracy (seen behaviours, during the attack): {100 * summary['recognition_accuracy']:.0f} %")
    print(f"  end-to-end latency at 30 Hz, skeleton in -> response p50/p99: "
          f"{summary['latency_observation_to_response_ms_p50_p99']} ms; -> NAO command: "
          f"{summary['latency_observation_to_nao_command_ms_p50_p99']} ms")
    print(f"  generalisation (unseen centre punch) wrist-height RMS error: "
          + ", ".join(f"{k} {v:.1f} cm" for k, v in gen_err.items()))
    print(f"  report: {os.path.join(report, 'index.html')} (wall time {summary['wall_time_s']} s)")
    return 0


def snapshots(key_moments, obs, states_msgs, report, odoms=()):
    """One PNG per key moment: opponent and demonstrator (recorded skeletons) and NAO (rendered
    from the recorded /nao/joint_states)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from interaction_learning import report as rp
    from interaction_learning.bagio import read_demonstration_bag
    from interaction_learning.demonstrations import SEPARATION_CM
    from nao_sim_bridge.sim import NaoSim
    from nao_sim_bridge.balance_report import set_state
    odom_by_stamp = {stamp(m): m for _, m in odoms}
    sim = NaoSim(floating=bool(odom_by_stamp))
    paths = []
    try:
        for k, (label, rel, t_key, lo, hi) in enumerate(key_moments):
            d = read_demonstration_bag(os.path.join(BAGS, rel))
            t_rel = (t_key - min(stamp(m) for t, m in obs if lo <= t <= hi and m.tracking_state == 1)) * 1e-9
            i_o = int(np.clip(np.searchsorted(d.opponent_times - d.opponent_times[0], t_rel), 0, len(d.opponent) - 1))
            i_d = int(np.clip(np.searchsorted(d.demonstrator_times - d.demonstrator_times[0], t_rel), 0,
                              len(d.demonstrator) - 1))
            # The NAO state recorded at the same moment (receive time of that observation + 0.2 s).
            t_obs = [t for t, m in obs if lo <= t <= hi and stamp(m) >= t_key]
            t_nao = (t_obs[0] if t_obs else hi) + int(0.2e9)
            js = min(states_msgs, key=lambda x: abs(x[0] - t_nao))[1]
            set_state(sim.model, sim.data, js, odom_by_stamp.get(stamp(js)))
            img = sim.render(360, 420, azimuth=200, elevation=-8, distance=1.0)
            fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), gridspec_kw={"width_ratios": [1.3, 1]})
            root = np.array(sk_root())
            rp.draw_skeleton(axes[0], d.opponent[i_o], root, "tab:red", label="opponent (human)")
            rp.draw_skeleton(axes[0], d.demonstrator[i_d], root + [0, 0, SEPARATION_CM], "tab:blue",
                             label="demonstrator (human)")
            axes[0].set_title(f"{label}: recorded humans, side view, t = {t_rel:.1f} s")
            axes[1].imshow(img)
            axes[1].axis("off")
            axes[1].set_title("simulated NAO (MuJoCo, " + ("standing free" if odom_by_stamp else "fixed torso")
                              + "), same moment")
            path = os.path.join(report, f"fig_snapshot_{k}.png")
            fig.savefig(path, dpi=100, bbox_inches="tight")
            plt.close(fig)
            paths.append(path)
    finally:
        sim.close()
    return paths


def sk_root():
    from interaction_learning import skeleton as sk
    return sk.default_offsets()["Hips"]


def _balance_cells(r):
    if not r.get("floating"):
        return "fixed torso"
    return (f"{'FELL (' + r['fell_reason'] + ')' if r['fell'] else 'stood'} / {r['min_support_margin_cm']} cm / "
            f"{r['foot_slip_cm']} cm / {r['hand_error_cm']} cm")


def balance_table(rows):
    from nao_sim_bridge.balance_replay import format_table
    return format_table(rows)


def write_report(folder, s):
    def recog(r):
        return "" if r["recognition"] is None else f"{100 * r['recognition']:.0f} %"
    rows = "\n".join(
        f"<tr><td>{r['trial']}</td><td>{r['behavior']}</td><td>{'yes' if r['seen'] else 'no (unseen)'}</td>"
        f"<td>{r['responses']}</td><td>{r['rmse_rad']:.4f}</td><td>{recog(r)}</td>"
        f"<td>{r['selected']}</td><td>{_balance_cells(r)}</td></tr>" for r in s["trials"])
    figs = s["figures"]
    imgs = [("Latent trajectories of a defence, tau = 0 vs 20 (paper Fig. 3/4)", figs["latent"]),
            ("Runtime per prediction (paper Fig. 6)", figs["runtime"]),
            ("Generalisation to an unseen centre punch (paper Fig. 7)", figs["generalisation"]),
            ("Behaviour log-likelihoods and selection during the replay (paper Fig. 8)", figs["likelihoods"]),
            ("Free-standing NAO: hand error vs balance margin (CoM-margin sweep)", figs["balance_tradeoff"])]
    imgs += [(f"Snapshot {k + 1}", p) for k, p in enumerate(figs["snapshots"])]
    html = ["<!doctype html><html><head><meta charset='utf-8'><title>Interaction learning report</title>",
            "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}img{max-width:100%}"
            "td,th{padding:2px 8px;border-bottom:1px solid #ddd}</style></head><body>",
            "<h1>Learning responsive robot behaviour by imitation: report</h1>",
            f"<p>Task: {s['task']}; {len(s['behaviors'])} behaviours. Recognition accuracy (seen behaviours, "
            f"during the attack): {100 * s['recognition_accuracy']:.0f} %. Response RMSE: {s['response_rmse_rad']:.4f} rad. "
            f"Latency observation to response p50/p99: {s['latency_observation_to_response_ms_p50_p99']} ms; "
            f"to NAO command: {s['latency_observation_to_nao_command_ms_p50_p99']} ms.</p>",
            "<table><tr><th>trial</th><th>behaviour</th><th>in training</th><th>responses</th><th>RMSE rad</th>"
            "<th>recognition</th><th>selected</th><th>free-standing NAO: fell / min support margin / "
            "foot slip / hand error</th></tr>", rows, "</table>",
            "<h2>Free-standing NAO: every defence replayed without ROS (balance IK + MuJoCo)</h2>",
            "<pre>" + balance_table(s["balance_replay"]) + "</pre>"]
    md = ["# Interaction learning report", "",
          f"Task: {s['task']}; behaviours: {', '.join(s['behaviors'])}", "",
          f"- recognition accuracy (seen behaviours, during the attack): {100 * s['recognition_accuracy']:.0f} %",
          f"- response RMSE: {s['response_rmse_rad']:.4f} rad",
          f"- latency observation -> response p50/p99: {s['latency_observation_to_response_ms_p50_p99']} ms",
          f"- latency observation -> NAO command p50/p99: {s['latency_observation_to_nao_command_ms_p50_p99']} ms",
          "- generalisation wrist-height RMS error: "
          + ", ".join(f"{k} {v:.1f} cm" for k, v in s["generalisation_wrist_height_rms_cm"].items()), "",
          "## Free-standing NAO through the ROS graph (floating base on the floor)", "",
          "\n".join(f"- {r['trial']}: {_balance_cells(r)}" for r in s["trials"]), "",
          "## Free-standing NAO: every defence replayed without ROS (balance IK + MuJoCo)", "",
          balance_table(s["balance_replay"]), ""]
    for title, p in imgs:
        rel = os.path.basename(p)
        html.append(f"<h2>{title}</h2><img src='{rel}' alt='{title}'>")
        md += [f"## {title}", "", f"![{title}]({rel})", ""]
    html.append("<p>The data used in this project for the real-recording tests was obtained from mocap.cs.cmu.edu; "
                "the sample bags are generated.</p></body></html>")
    with open(os.path.join(folder, "index.html"), "w") as f:
        f.write("\n".join(html))
    with open(os.path.join(folder, "README.md"), "w") as f:
        f.write("\n".join(md))


if __name__ == "__main__":
    sys.exit(main())

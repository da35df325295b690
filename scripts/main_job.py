#!/usr/bin/env python3
"""The project's main job, end to end (run by scripts/main.sh inside the workspace environment):

1. train PPCA-IM and PM-IM libraries from the sample bags (held-out trials excluded);
2. start skeleton_ingest, interaction_inference, retarget and nao_sim as separate processes (as
   `ros2 run` would), replay held-out trials through them with bag_replay at real speed, and
   record the pipeline's topics with bag_record;
3. analyse the recording and write a report folder (index.html + README.md with PNG figures:
   latent trajectories, runtime, generalisation, behaviour likelihoods, NAO snapshots; the KTH
   giver in front of the simulated NAO, without ROS and through `ros2 launch` with the contact
   model, studies/contact_sim.py, when ../shared and the ros2 command line are there);
4. print a summary.

usage: scripts/main_job.py [--out DIR] [--quick]
  --quick: one behaviour pair and two short replays (the test suite runs this)
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.append(ROOT)           # the studies package beside scripts/

from interaction_learning import analysis, report as rp, skeleton as sk
from interaction_ros.topics import BEHAVIORS, DELAY_BUDGET, NAO_JOINT_COMMANDS, NAO_JOINT_STATES, NAO_ODOM, OBSERVED, PIPELINE_TOPICS, bag_topic
from interaction_ros.stamps import ns_to_seconds
from interaction_learning.contract import MODEL_RATE_HZ, NameIndex
from interaction_learning.bagio import read_demonstration_bag
from interaction_learning.cli.args import number
from interaction_learning.cli.benchmark import latency_tables
from interaction_learning.cli.train import train_from_bags
from interaction_learning.dataset import load_training_set
from interaction_learning.evaluation import wrist_positions
from interaction_learning.models import DEFAULT_ALGORITHM
from interaction_bringup.process_graph import ProcessGraph, replay, visualisation_topics
from nao_retarget.lead import SIM_SERVO_LEAD
from studies import balance_report as br
from studies.balance_replay import format_table
from studies.graph_latency import measure
from studies.snapshots import snapshot_figures

BAGS = os.path.join(ROOT, "bags")

# Quick: a kneeling defence too (the free-standing NAO squats with both feet planted).
QUICK = dict(task="high_five + handover + kick_left_low", states=12,
             train=["high_five", "handover"] + [f"martial_arts/kick_left_low_{k:02d}" for k in range(3)],
             replay=[("high_five", "high_five/high_five_03"), ("handover", "handover/handover_03"),
                     ("kick_left_low", "martial_arts/kick_left_low_03")])
FULL = dict(task="martial arts (12 behaviours)", train=["martial_arts"], states=30,
            replay=[("kick_left_low", "martial_arts/kick_left_low_03"),
                    ("punch_right_high", "martial_arts/punch_right_high_03"),
                    ("hook_left", "martial_arts/hook_left_03"),
                    ("uppercut_right", "martial_arts/uppercut_right_03"),
                    ("punch_right_centre (unseen)", "boxing/punch_right_centre_03")])
# The job's algorithms (registry names) and their settings: the paper's two, PPCA-IM with 7
# latent dims and tau 20, PM-IM with the task's state count.
JOB_PARAMS = {"pm_im": lambda cfg: {"n_states": cfg["states"]},
              "ppca_im": lambda cfg: {"n_components": 7, "tau": 20}}
LIVE = DEFAULT_ALGORITHM        # the algorithm that drives the robot in the replay
DEFAULT_LOOKAHEAD = "0.08"      # interaction_inference's lookahead in the replay (s or auto): the model's own lag
DEFAULT_LEAD = SIM_SERVO_LEAD   # retarget's lead, s: the simulated servos' lag
DEFAULT_MARGIN = 0.0            # auto: added to the measured delay, s
DEFAULT_AUTO_START = 0.2        # auto: the lookahead until the first delay budget arrives, s
BALANCE_KEYS = ("floating", "fell", "min_support_margin_cm", "foot_slip_cm", "hand_error_cm", "fell_reason")


def say(*a):
    print("[main]", *a, flush=True)


def bag(rel):
    return read_demonstration_bag(os.path.join(BAGS, rel))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(ROOT, "out"), help="output folder (default out/)")
    ap.add_argument("--quick", action="store_true", help="small and short (used by the tests)")
    ap.add_argument("--lookahead", default=DEFAULT_LOOKAHEAD, metavar="S|auto",
                    help="interaction_inference's lookahead: seconds, or auto (from delay_monitor's "
                         f"budget) (default {DEFAULT_LOOKAHEAD})")
    ap.add_argument("--lookahead-margin", type=float, default=DEFAULT_MARGIN, metavar="S",
                    help=f"with --lookahead auto: added to the measured delay (default {DEFAULT_MARGIN})")
    ap.add_argument("--lead", type=number(float, 0.0, 1.0, what="--lead"), default=DEFAULT_LEAD, metavar="S",
                    help="retarget's lead: head and arm commands ahead of the IK posture by its "
                         f"velocity x S, against the servos' lag (default {DEFAULT_LEAD})")
    args = ap.parse_args(argv)
    if args.lookahead == "auto":
        inference_params = ["lookahead_mode:=auto", f"lookahead_margin:={args.lookahead_margin}",
                            f"lookahead:={DEFAULT_AUTO_START}"]
    else:
        try:
            inference_params = [f"lookahead:={float(args.lookahead)}"]
        except ValueError:
            ap.error(f"--lookahead must be seconds or auto, got {args.lookahead!r}")
    t_job = time.perf_counter()
    cfg = QUICK if args.quick else FULL
    out = os.path.abspath(args.out)
    report, models = os.path.join(out, "report"), os.path.join(out, "models")
    for d in (report, models):
        os.makedirs(d, exist_ok=True)

    say(f"1/4 training on {cfg['task']}")
    paths = {}
    for algo, params in JOB_PARAMS.items():
        paths[algo] = os.path.join(models, f"{algo}.npz")
        lib, meta, _ = train_from_bags([os.path.join(BAGS, b) for b in cfg["train"]], paths[algo], algo,
                                       params(cfg), command="main_job")
        say(f"   {algo}: {len(lib.behaviors_)} behaviours, {sum(meta['provenance']['trials'].values())} "
            f"trials -> {paths[algo]}")
    behaviors = list(lib.behaviors_)

    say("2/4 starting skeleton_ingest, interaction_inference, retarget, nao_sim, bag_record")
    rec = os.path.join(out, "pipeline_bag")
    shutil.rmtree(rec, ignore_errors=True)
    segments = []
    with ProcessGraph(os.path.join(out, "logs")) as g:
        g.start_nodes(paths[LIVE], snapshot_dir=os.path.join(out, "snapshots"), floating=True,
                      inference_params=inference_params, delay_monitor=True,
                      retarget_params=[f"lead:={args.lead}"])
        # The recording also shows partner and robot in Foxglove (doc/ros_usage.md: "Visualisation"), and
        # keeps the delay budget.
        g.start_recorder(rec, (*PIPELINE_TOPICS, NAO_ODOM, DELAY_BUDGET,
                               *visualisation_topics()))
        for label, rel in cfg["replay"]:
            say(f"   replaying {rel} ({label}) at real speed")
            segments.append((label, rel, *replay(os.path.join(BAGS, rel))))
            time.sleep(1.0)     # tracking loss between trials: the pipeline resets, NAO rests
            g.check()
        g.stop("record")

    say("3/4 analysing the recording and writing the report")
    data = analysis.read_topics(rec)
    rows, key_moments = analysis.analyse_replays(data, segments, behaviors, bag)
    # The free-standing NAO: balance per replayed trial (recorded states), the ROS-free replay of
    # every defence and the hand-error / balance-margin trade-off.
    balance = br.recorded_balance(data, segments)
    for row in rows:
        row.update({k: balance[row["trial"]].get(k) for k in BALANCE_KEYS})
    # The NAO's wrists behind the demonstrator's: Pinocchio FK of the recorded joint
    # states vs the demonstrator's retargeted hand targets from the replayed bag.
    lags = analysis.wrist_lag(data, segments, bag, nao_hands(), demonstrator_hands())
    for row in rows:
        row.update(lags[row["trial"]])
    budget = last_delay_budget(data)
    h = used_lookahead_s(args.lookahead, args.lookahead_margin, data)
    for trial, v in analysis.response_rmse_ahead(data, segments, bag, h).items():
        next(r for r in rows if r["trial"] == trial)["rmse_rad_at_lookahead"] = v
    say("   balance replay of the defences (no ROS, MuJoCo faster than real time)")
    offline = br.offline_balance(BAGS, report, quick=args.quick, log=say)
    # End-to-end latency through the graph, measured where it is exact: one process publishes
    # the skeleton stream at 30 Hz and receives the responses / NAO commands (one clock).
    say("   measuring end-to-end latency (30 Hz skeleton in -> response / NAO command out)")
    lat = {}
    for key, retarget in (("response", False), ("nao_command", True)):
        res = measure(paths[LIVE], os.path.join(BAGS, cfg["replay"][0][1]), rates=(30.0,),
                      sustain_rates=(), retarget=retarget, seconds=5.0)["latency"][0]
        lat[key] = [round(res["p50_ms"], 2), round(res["p99_ms"], 2)]

    figs = {}
    # Fig. 3/4: latent trajectories of one defence, tau 0 vs 20.
    defence = "punch_right_high"
    tr = load_training_set(labelled=[(defence, os.path.join(BAGS, "martial_arts", f"{defence}_{k:02d}"))
                                     for k in range(3)])
    _, A_t, B_t = bag(f"martial_arts/{defence}_03").aligned(MODEL_RATE_HZ)
    fist, _ = sk.forward_kinematics(B_t)
    forward = fist[:, sk.JOINTS.index("RightHand"), 2]          # the punching fist, forward (cm)
    figs["latent"] = rp.latent_figure(tr.demos[defence], (A_t, B_t), forward,
                                      os.path.join(report, "fig_latent_tau.png"))
    # Fig. 6: runtime.
    figs["runtime"] = rp.runtime_figure(latency_tables(quick=not args.quick, tiny=args.quick)["latency"],
                                        os.path.join(report, "fig_runtime.png"))
    # Fig. 7: generalisation, trained on high and low right punches, tested on a centre punch.
    gen = load_training_set(labelled=[("punch_right", os.path.join(BAGS, "boxing", f"punch_right_{h}_{k:02d}"))
                                      for h in ("high", "low") for k in range(3)])
    t_g, A_g, B_g = bag("boxing/punch_right_centre_03").aligned(MODEL_RATE_HZ)
    hips = np.asarray(sk.default_offsets()["Hips"])

    def height(A):          # the blocking (left) wrist's height
        return wrist_positions(A)[:, 0, 1] + hips[1]
    preds, gen_err, gen_err_hist = analysis.generalisation(
        gen.demos, (t_g, A_g, B_g), height, {a: p(cfg) for a, p in JOB_PARAMS.items()})
    figs["generalisation"] = rp.generalisation_figure(
        t_g - t_g[0], height(A_g), preds, os.path.join(report, "fig_generalisation.png"),
        "Defence against an unseen centre punch; models trained on high and low punches (paper Fig. 7)")
    # Fig. 8: likelihoods over the replay.
    beh = data[bag_topic(BEHAVIORS)]
    tb0 = beh[0][0]
    figs["likelihoods"] = rp.likelihood_figure(
        [ns_to_seconds(t - tb0) for t, _ in beh], behaviors, [list(m.log_likelihoods) for _, m in beh],
        [m.selected_index for _, m in beh],
        [(w0 - tb0 * 1e-9, w1 - tb0 * 1e-9, label) for label, _, w0, w1 in segments],
        os.path.join(report, "fig_likelihoods.png"))
    # Snapshots: opponent, demonstrator and the simulated NAO at the attack's height.
    figs["snapshots"] = snapshot_figures(key_moments, data[bag_topic(OBSERVED)],
                                         data[bag_topic(NAO_JOINT_STATES)], bag, report,
                                         data.get(bag_topic(NAO_ODOM), []))
    figs["balance_tradeoff"] = offline["figure"]
    contact_text = contact_section(report, figs)
    contact_graph_text = contact_graph_section(out, report, figs)

    summary = {
        "task": cfg["task"], "behaviors": behaviors, "trials": rows, **analysis.summarise(rows),
        "latency_observation_to_response_ms_p50_p99": lat["response"],
        "latency_observation_to_nao_command_ms_p50_p99": lat["nao_command"],
        "generalisation_wrist_height_rms_cm": gen_err,
        "generalisation_wrist_height_rms_cm_after_tau": gen_err_hist,
        "balance_replay": offline["rows"], "balance_tradeoff": offline["sweep"],
        "lookahead": args.lookahead, "lead_s": args.lead, "delay_budget": budget,
        "commands": len(data[bag_topic(NAO_JOINT_COMMANDS)]),
        "joint_states": len(data[bag_topic(NAO_JOINT_STATES)]), "figures": figs,
        "recording": rec, "contact": contact_text, "contact_graph": contact_graph_text,
        "wall_time_s": round(time.perf_counter() - t_job, 1),
    }
    with open(os.path.join(report, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1, default=str)
    rp.write_report(report, summary, extra_column=(
        "free-standing NAO: fell / min support margin / foot slip / hand error", balance_cells),
        sections=[("Free-standing NAO through the ROS graph (floating base on the floor)",
                   "\n".join(f"- {r['trial']}: {balance_cells(r)}" for r in rows)),
                  ("Free-standing NAO: every defence replayed without ROS (balance IK + MuJoCo)",
                   format_table(offline["rows"])),
                  ("Contact: the KTH giver in front of the simulated NAO (doc/contact.md)", contact_text),
                  ("Contact through the ROS graph: the KTH giver, the contact model's p(contact), "
                   "nao_sim (doc/contact.md, section 9)", contact_graph_text)],
        figures=[("Free-standing NAO: hand error vs balance margin (CoM-margin sweep)", "balance_tradeoff")]
        + ([("Contact: side view at contact, hand distance over time", "contact")]
           if "contact" in figs else [])
        + ([("Contact through the ROS graph: side view at contact, hand distance over time",
             "contact_graph")] if "contact_graph" in figs else []))
    print_summary(summary, report)
    return 0


def nao_hands():
    """JointState -> (2, 3) NAO left and right hand positions in the torso frame (Pinocchio FK
    of the recorded URDF, the IK's own model)."""
    from nao_retarget import nao_model as nm
    from nao_retarget.ik import NaoIK
    ik = NaoIK()
    index = NameIndex(nm.JOINT_NAMES, what="NAO joint state")

    def hands(js):
        q = np.asarray(js.position, dtype=float)[index.index(list(js.name))]
        f = ik.forward(q)
        return np.stack([f["left_hand"][0], f["right_hand"][0]])
    return hands


def demonstrator_hands():
    """54 canonical angles -> (2, 3) the hand targets retarget gives NAO for them (torso frame)."""
    from nao_retarget.correspondence import HumanToNao
    mapping = HumanToNao()

    def hands(a):
        t = mapping.targets(a)
        return np.stack([t["left_hand"][0], t["right_hand"][0]])
    return hands


def used_lookahead_s(lookahead, margin_s, data, lookahead_max_s=0.5):
    """The lookahead the replay ran with, s: ``lookahead`` (the --lookahead flag: seconds or
    "auto") as a number, or (auto) the median of the recorded budgets' lookahead_auto_s plus
    the margin, clipped as interaction_inference does."""
    if lookahead != "auto":
        return float(lookahead)
    vals = []
    for _, m in data.get(bag_topic(DELAY_BUDGET), []):
        for kv in m.status[0].values:
            if kv.key == "lookahead_auto_s" and kv.value != "nan":
                vals.append(float(kv.value))
    return min(float(np.median(vals)) + margin_s, lookahead_max_s) if vals else 0.0


def last_delay_budget(data):
    """The delay budget delay_monitor published last in the recording ({key: float})."""
    msgs = data.get(bag_topic(DELAY_BUDGET), [])
    if not msgs:
        return {}
    out = {}
    for kv in msgs[-1][1].status[0].values:
        try:
            out[kv.key] = float(kv.value)
        except ValueError:
            pass
    return out


def contact_section(report, figs):
    """The KTH giver, scaled, hands over to the simulated NAO (studies.contact_replay);
    skipped with a note when ../shared is absent."""
    from studies.contact_replay import plot, replay_kth_contact
    shared = os.path.join(ROOT, "..", "shared")
    if not os.path.isdir(os.path.join(shared, "mocap", "kth_handover")):
        return f"skipped: {shared}/mocap/kth_handover is absent"
    say("   contact: the KTH giver in front of the simulated NAO")
    out = replay_kth_contact(shared, render=True)
    figs["contact"] = plot(out, os.path.join(report, "fig_contact.png"))
    out["sim"].close()
    return (f"{out['frames']} contact frames: NAO hand within 3 cm of its contact target on "
            f"{100 * out['within_3cm']:.0f} % (median {out['median_to_target_cm']:.1f} cm), "
            f"{out['median_to_partner_cm']:.1f} cm from the partner's hand (scaled radius "
            f"{100 * out['radius_robot']:.1f} cm); fell: {out['fell']}")


def contact_graph_section(out, report, figs):
    """The KTH giver through the whole ROS graph (studies/contact_sim.py: `ros2 launch ...
    contact_source:=model`, nao_sim, a model trained by `train --contact-adapt`); skipped with
    a note when ../shared or the ros2 command line is absent."""
    import importlib.util
    shared = os.path.join(ROOT, "..", "shared")
    if not os.path.isdir(os.path.join(shared, "mocap", "kth_handover")):
        return f"skipped: {shared}/mocap/kth_handover is absent"
    if shutil.which("ros2") is None or any(importlib.util.find_spec(m) is None for m in (
            "ros2launch", "launch_ros", "composition_interfaces")):
        return ("skipped: the ros2 command line (ros2 launch, composition_interfaces) is not "
                "installed: set ROS2_TOOLS_SETUP (../shared/ros2_tools/install.sh builds it)")
    from studies import contact_sim
    say("   contact: the KTH giver through the ROS graph (ros2 launch, nao_sim)")
    folder = os.path.join(out, "contact_graph")
    os.makedirs(folder, exist_ok=True)
    model = contact_sim.train_model(folder, "kth", shared)
    try:
        res = contact_sim.run(model, folder, "/main_job_contact", "kth", shared)
    except RuntimeError as exc:       # an extra of the report: said there, the job goes on
        say(f"   contact: the ROS graph run FAILED: {exc}")
        return f"FAILED: {exc}"
    figs["contact_graph"] = contact_sim.figure(res, "kth", os.path.join(report, "fig_contact_graph.png"))
    return contact_sim.describe(res)


def balance_cells(r):
    if not r.get("floating"):
        return "fixed torso"
    return (f"{'FELL (' + r['fell_reason'] + ')' if r['fell'] else 'stood'} / {r['min_support_margin_cm']} cm / "
            f"{r['foot_slip_cm']} cm / {r['hand_error_cm']} cm")


def print_summary(s, report):
    say("4/4 summary")
    print(f"  task: {s['task']}; behaviours: {len(s['behaviors'])}")
    print(f"  {'trial':38s} {'behaviour':22s} {'seen':5s} {'responses':>9s} {'RMSE rad':>9s} {'recog.':>7s}  selected")
    for r in s["trials"]:
        rec_s = f"{100 * r['recognition']:6.0f}%" if r["recognition"] is not None else "      -"
        print(f"  {r['trial']:38s} {r['behavior']:22s} {str(r['seen']):5s} {r['responses']:9d} "
              f"{r['rmse_rad']:9.4f} {rec_s}  {r['selected']}")
    for r in s["trials"]:
        print(f"  free-standing NAO, {r['trial']}: {balance_cells(r)}")
    if "response_rmse_rad_at_lookahead" in s:
        print(f"  response RMSE against the demonstrator at t + lookahead: "
              f"{s['response_rmse_rad_at_lookahead']:.4f} rad (at t: {s['response_rmse_rad']:.4f} rad)")
    lags = [r.get("wrist_lag_ms") for r in s["trials"]]
    print(f"  NAO wrist lag behind the demonstrator (lookahead {s['lookahead']}): "
          + ", ".join("-" if v is None else f"{v:.0f}" for v in lags) + " ms"
          + (f"; median {s['wrist_lag_ms_median']:.0f} ms" if "wrist_lag_ms_median" in s else ""))
    if s.get("delay_budget"):
        b = s["delay_budget"]
        print("  delay budget (s): " + ", ".join(f"{k} {b[k]:.3f}" for k in (
            "observed_to_response_s", "response_to_command_s", "tracking_lag_s", "lookahead_auto_s") if k in b))
    print(f"  balance replay (no ROS): {len(s['balance_replay'])} trials, "
          f"{sum(r['fell'] for r in s['balance_replay'])} falls")
    print(f"  recognition accuracy (seen behaviours, during the attack): {100 * s['recognition_accuracy']:.0f} %")
    print(f"  end-to-end latency at 30 Hz, skeleton in -> response p50/p99: "
          f"{s['latency_observation_to_response_ms_p50_p99']} ms; -> NAO command: "
          f"{s['latency_observation_to_nao_command_ms_p50_p99']} ms")
    print("  generalisation (unseen centre punch) wrist-height RMS error, all frames / from frame tau: "
          + ", ".join(f"{k} {v:.1f} / {s['generalisation_wrist_height_rms_cm_after_tau'][k]:.1f} cm"
                      for k, v in s["generalisation_wrist_height_rms_cm"].items()))
    print(f"  report: {os.path.join(report, 'index.html')} (wall time {s['wall_time_s']} s)")


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""How far the simulated NAO's hands trail their IK targets, with and without retarget's lead.

    python -m studies.lead_study [--leads 0,0.1,0.15,0.2] [--rate 30] [BAG ...]

Without ROS and faster than real time: each demonstration bag (default: the main job's five
replays) goes through the retarget chain (correspondence, balance IK, nao_retarget.lead on the
head and arms, safety filter) into the floating MuJoCo NAO (setpoints ramped over one command
period, as nao_sim does). Printed per lead: the hands' lag behind their IK targets per bag
(cross-correlation peak, interaction_learning.delay.estimate_lag), its median, and the median
distance of the hands from their targets (cm)."""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import os
import sys

import numpy as np

from studies.paths import ROOT  # noqa: E402
DEFAULT_BAGS = ["martial_arts/kick_left_low_03", "martial_arts/punch_right_high_03", "martial_arts/hook_left_03",
                "martial_arts/uppercut_right_03", "boxing/punch_right_centre_03"]


def hands_behind_targets(bag, lead, rate, sim, fk):
    """(lag s, median hand distance m) of one bag."""
    from interaction_learning.bagio import read_demonstration_bag
    from interaction_learning.delay import estimate_lag
    from nao_retarget import nao_model as nm
    from nao_retarget.balance import BalanceIK, pelvis_rotation
    from nao_retarget.correspondence import HumanToNao
    from nao_retarget.lead import VelocityLead
    from nao_retarget.safety import SafetyFilter
    _, A, _ = read_demonstration_bag(bag).aligned(rate)
    sim.reset()
    ik, mapping, led = BalanceIK(com_margin=0.02), HumanToNao(), VelocityLead(lead)
    ik.reset()
    safety = SafetyFilter(velocity_scale=0.5, acceleration_time=0.1)   # retarget's defaults
    safety.reset(ik.joints)
    sim.set_command(nm.JOINT_NAMES, ik.joints)
    sim.step(int(1.0 / sim.model.opt.timestep))
    period = int(round(1.0 / (rate * sim.model.opt.timestep)))
    want, got = [], []
    for a in A:
        targets = mapping.targets(a)
        q = safety(led(ik.step(targets, 1 / rate, pelvis_rotation(a)).q, 1 / rate), sim.time)
        sim.set_command(nm.JOINT_NAMES, q, duration=1 / rate)
        sim.step(period)
        f = fk.forward(sim.joint_state()[0])
        want.append(np.concatenate([targets[h][0] for h in ("left_hand", "right_hand")]))
        got.append(np.concatenate([f[h][0] for h in ("left_hand", "right_hand")]))
    want, got = np.array(want), np.array(got)
    lag, _ = estimate_lag(want, got, 1 / rate, 0.6)
    return lag, float(np.median(np.linalg.norm((want - got).reshape(-1, 2, 3), axis=2)))


def main(argv=None):
    from interaction_learning.cli.args import number
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="*", help="demonstration bags (default: the main job's five replays)")
    ap.add_argument("--leads", default="0,0.1,0.15,0.2", help="comma-separated leads, s (default 0,0.1,0.15,0.2)")
    ap.add_argument("--rate", type=number(float, 1.0, 1000.0, what="--rate"), default=30.0,
                    help="command rate, Hz (default 30)")
    args = ap.parse_args(argv)
    lead = number(float, 0.0, 1.0, what="each of --leads")
    try:
        leads = [lead(x) for x in args.leads.split(",")]
    except argparse.ArgumentTypeError as exc:
        ap.error(str(exc))
    bags = args.bags or [os.path.join(ROOT, "bags", b) for b in DEFAULT_BAGS]
    for b in bags:
        if not os.path.isdir(b):
            ap.error(f"{b}: no such bag folder")
    from nao_retarget.ik import NaoIK
    from nao_sim_bridge.sim import NaoSim
    sim, fk = NaoSim(floating=True), NaoIK()
    print(f"hands behind their IK targets, {len(bags)} bags at {args.rate:g} Hz (lag ms per bag; median)")
    for lead in leads:
        rows = [hands_behind_targets(b, lead, args.rate, sim, fk) for b in bags]
        lags = [1e3 * r[0] for r in rows]
        print(f"lead {lead:.2f} s: lag " + ", ".join(f"{v:.0f}" for v in lags) + f" ms; median {np.median(lags):.0f} ms;"
              f" hand distance median {100 * np.median([r[1] for r in rows]):.2f} cm", flush=True)
    sim.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

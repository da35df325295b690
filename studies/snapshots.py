"""Report snapshots: the recorded humans next to the simulated NAO at the same moment."""
from __future__ import annotations

import os

import numpy as np

from interaction_ros.stamps import ns_to_seconds, seconds_to_ns, stamp_to_ns

__all__ = ["snapshot_figures"]


def snapshot_figures(key_moments, obs, states_msgs, read_bag, folder, odoms=()):
    """One PNG per key moment (label, bag id, stamp ns, lo ns, hi ns; from
    ``interaction_learning.analysis.analyse_replays``): the opponent and demonstrator (recorded
    skeletons, ``read_bag(bag id)`` -> Demonstration) and NAO rendered from the recorded joint
    states at the same moment; ``obs``/``states_msgs`` the recorded [(log time ns, msg)] of the
    observations and NAO joint states, ``odoms`` of its odometry (a free-standing NAO is drawn
    where it stood). Returns the PNG paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from interaction_learning import report as rp
    from interaction_learning import skeleton as sk
    from interaction_learning.demonstrations import SEPARATION_CM
    from interaction_msgs.msg import AgentPosture
    from .balance_report import set_state
    from nao_sim_bridge.sim import NaoSim
    tracked = AgentPosture.TRACKING_TRACKED
    root = np.asarray(sk.default_offsets()["Hips"])
    odom_by_stamp = {stamp_to_ns(m.header.stamp): m for _, m in odoms}
    sim = NaoSim(floating=bool(odom_by_stamp))
    paths = []
    try:
        for k, (label, rel, t_key, lo, hi) in enumerate(key_moments):
            d = read_bag(rel)
            t_rel = ns_to_seconds(t_key - min(stamp_to_ns(m.header.stamp) for t, m in obs
                                                 if lo <= t <= hi and m.tracking_state == tracked))
            i_o = int(np.clip(np.searchsorted(d.opponent_times - d.opponent_times[0], t_rel), 0, len(d.opponent) - 1))
            i_d = int(np.clip(np.searchsorted(d.demonstrator_times - d.demonstrator_times[0], t_rel), 0,
                              len(d.demonstrator) - 1))
            # The NAO state recorded at the same moment (receive time of that observation + 0.2 s).
            t_obs = [t for t, m in obs if lo <= t <= hi and stamp_to_ns(m.header.stamp) >= t_key]
            t_nao = (t_obs[0] if t_obs else hi) + seconds_to_ns(0.2)
            js = min(states_msgs, key=lambda x: abs(x[0] - t_nao))[1]
            set_state(sim.model, sim.data, js, odom_by_stamp.get(stamp_to_ns(js.header.stamp)))
            img = sim.render(360, 420, azimuth=200, elevation=-8, distance=1.0)
            fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), gridspec_kw={"width_ratios": [1.3, 1]})
            rp.draw_skeleton(axes[0], d.opponent[i_o], root, "tab:red", label="opponent (human)")
            rp.draw_skeleton(axes[0], d.demonstrator[i_d], root + [0, 0, SEPARATION_CM], "tab:blue",
                             label="demonstrator (human)")
            axes[0].set_title(f"{label}: recorded humans, side view, t = {t_rel:.1f} s")
            axes[1].imshow(img)
            axes[1].axis("off")
            axes[1].set_title("simulated NAO, " + ("standing free" if odom_by_stamp else "torso fixed"))
            path = os.path.join(folder, f"fig_snapshot_{k}.png")
            fig.savefig(path, dpi=100, bbox_inches="tight")
            plt.close(fig)
            paths.append(path)
    finally:
        sim.close()
    return paths

"""Figures of the report (matplotlib, headless): the paper's Fig. 3/4, 6, 7, 8 on our data,
and skeleton drawings for the snapshots. Each function writes one PNG and returns its path."""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import skeleton as sk  # noqa: E402
from .contract import MODEL_RATE_HZ  # noqa: E402
from .models.ppca_im import PPCAInteractionModel  # noqa: E402

__all__ = ["write_report", "latent_figure", "runtime_figure", "generalisation_figure", "likelihood_figure",
           "draw_skeleton", "PAPER_PMIM_60_STATES_S"]

PAPER_PMIM_60_STATES_S = 0.4     # paper IV-B: one 60-state PM-IM prediction


def _save(fig, path):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def latent_figure(train_trials, test_trial, phase_signal, path, taus=(0, 20), rate=MODEL_RATE_HZ):
    """Paper Fig. 3/4: 2-D PPCA latent trajectory of a defence for several tau. Going to the
    defence (green) and coming back (red) overlap at tau = 0 and separate with a longer window.

    ``phase_signal`` (T,): how far the attack is under way (e.g. the opponent's fist forward
    distance); the interaction is active where it is above 20 % of its range, going up to its
    peak and coming back after it."""
    A, B = test_trial
    sig = np.asarray(phase_signal, dtype=float)
    fig, axes = plt.subplots(1, len(taus), figsize=(5 * len(taus), 4.2))
    for ax, tau in zip(np.atleast_1d(axes), taus):
        m = PPCAInteractionModel(tau=tau, n_components=2, random_state=0).fit(train_trials)
        Y = m.latent(B)
        s = sig[tau:]
        peak = int(np.argmax(s))
        active = s > s.min() + 0.2 * (s.max() - s.min())
        idx = np.arange(len(Y))
        go = active & (idx <= peak)
        back = active & (idx > peak)
        ax.plot(Y[:, 0], Y[:, 1], color="0.8", lw=1, zorder=1)
        ax.scatter(*Y[~active].T, s=10, color="0.6", label="before / after", zorder=2)
        ax.scatter(*Y[go].T, s=22, color="tab:green", label="going to the defence", zorder=3)
        ax.scatter(*Y[back].T, s=22, color="tab:red", marker="x", label="coming back", zorder=4)
        ax.set_title(f"tau = {tau} ({tau / rate:.1f} s window)")
        ax.set_xlabel("latent 1")
        ax.set_ylabel("latent 2")
        ax.legend(fontsize=8, loc="best")
    fig.suptitle("PPCA-IM latent trajectory of one held-out defence (paper Fig. 3/4)")
    return _save(fig, path)


def runtime_figure(rows, path):
    """Paper Fig. 6: per-frame prediction time vs number of behaviours, one panel per algorithm
    of the benchmark rows (one line per row ``series``, e.g. PPCA-IM's tau or PM-IM's states),
    next to the paper's 0.4 s for one 60-state PM-IM."""
    plotted = [r for r in rows if r.get("series")]
    algos = list(dict.fromkeys(r["algorithm"] for r in plotted))
    fig, axes = plt.subplots(1, max(len(algos), 1), figsize=(5.5 * max(len(algos), 1), 4.2),
                             sharey=True, squeeze=False)
    for ax, algo in zip(axes[0], algos):
        mine = [r for r in plotted if r["algorithm"] == algo]
        for series in dict.fromkeys(r["series"] for r in mine):
            rs = sorted((r for r in mine if r["series"] == series), key=lambda r: r["behaviors"])
            ax.plot([r["behaviors"] for r in rs], [r["median_ms"] for r in rs], "o-",
                    label=f"{algo} {series}")
        ax.set_title(f"{algo} ({mine[0]['path']})")
    for ax in axes[0]:
        ax.axhline(PAPER_PMIM_60_STATES_S * 1e3, color="k", ls="--", lw=1)
        ax.text(1, PAPER_PMIM_60_STATES_S * 1e3 * 1.15, "paper: 0.4 s (one 60-state PM-IM)", fontsize=8)
        ax.set_yscale("log")
        ax.set_xlabel("number of behaviours")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="center right")
    axes[0][0].set_ylabel("median time per prediction [ms] (one core)")
    return _save(fig, path)


def generalisation_figure(t, truth, predictions, path, title):
    """Paper Fig. 7: the controlled agent's wrist height over time: ground truth and models."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    ax.plot(t, truth, "k-", lw=2.5, label="ground truth (demonstrator)")
    colors = plt.get_cmap("tab10")
    for k, (name, (tp, h)) in enumerate(predictions.items()):
        n = min(len(tp), len(h))
        ref = np.interp(tp[:n], t, truth)
        err = float(np.sqrt(np.mean((h[:n] - ref) ** 2)))
        ax.plot(tp[:n], h[:n], "-", color=colors(k), lw=1.8, label=f"{name} (RMS error {err:.1f} cm)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wrist height [cm]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def likelihood_figure(t, behaviors, loglik, selected, segments, path):
    """Paper Fig. 8: per-behaviour window log-likelihoods over time and the selected behaviour;
    ``segments``: [(t0, t1, true behaviour)] shaded and labelled."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True,
                                 gridspec_kw={"height_ratios": [3, 1]})
    L = np.asarray(loglik, dtype=float)
    t = np.asarray(t, dtype=float)
    # Break the lines across pauses (tracking loss between trials) instead of bridging them.
    gaps = np.flatnonzero(np.diff(t) > 0.5) + 1
    t_plot = np.insert(t, gaps, np.nan)
    L_plot = np.insert(L, gaps, np.nan, axis=0)
    cmap = plt.get_cmap("tab20")
    for h, name in enumerate(behaviors):
        a1.plot(t_plot, np.maximum(L_plot[:, h], np.percentile(L, 2)), lw=1.2, color=cmap(h % 20), label=name)
    for t0, t1, name in segments:
        for ax in (a1, a2):
            ax.axvspan(t0, t1, color="0.92", zorder=0)
        a1.text((t0 + t1) / 2, 1.01, name, transform=a1.get_xaxis_transform(), ha="center", fontsize=8)
    a1.set_ylabel("window log-likelihood [nats]")
    a1.legend(fontsize=7, ncol=4, loc="lower left")
    a1.grid(alpha=0.3)
    a2.scatter(t, selected, s=6, c=[cmap(i % 20) for i in selected])
    a2.set_yticks(range(len(behaviors)))
    a2.set_yticklabels(behaviors, fontsize=6)
    a2.set_xlabel("time [s]")
    a2.set_ylabel("selected")
    fig.suptitle("Behaviour recognition during the replay (paper Fig. 8)")
    return _save(fig, path)


def draw_skeleton(ax, angles, root, color, offsets=None, view="side", label=None):
    """Stick figure of one canonical posture on ``ax`` (side view: forward/up; front: left/up)."""
    p, ends = sk.forward_kinematics(np.asarray(angles)[None], offsets, root_positions=np.asarray(root)[None])
    h, v = (2, 1) if view == "side" else (0, 1)
    for j, par in enumerate(sk.PARENT_INDEX):
        if par >= 0:
            ax.plot([p[0, par, h], p[0, j, h]], [p[0, par, v], p[0, j, v]], "-", color=color, lw=2.5)
    for name, e in ends.items():
        j = sk.JOINTS.index(name)
        ax.plot([p[0, j, h], e[0, h]], [p[0, j, v], e[0, v]], "-", color=color, lw=2.5)
    head = ends["Head"][0]
    ax.plot(head[h], head[v], "o", color=color, ms=9)
    if label:
        ax.text(p[0, 0, h], -12, label, color=color, ha="center", fontsize=9)
    ax.set_aspect("equal")
    ax.axis("off")


def write_report(folder, s, extra_column=None, sections=(), figures=()):
    """index.html and README.md of the main job's report from its summary ``s`` (the figures'
    PNGs are in ``folder``). Other packages' parts come in as data: ``extra_column`` (header,
    row -> cell text) of the trial table, ``sections`` [(title, preformatted text)] after it,
    ``figures`` [(title, key of s["figures"])] after the paper's figures."""
    header, cell = extra_column or ("", None)
    def recog(r):
        return "" if r["recognition"] is None else f"{100 * r['recognition']:.0f} %"
    rows = "\n".join(
        f"<tr><td>{r['trial']}</td><td>{r['behavior']}</td><td>{'yes' if r['seen'] else 'no (unseen)'}</td>"
        f"<td>{r['responses']}</td><td>{r['rmse_rad']:.4f}</td><td>{recog(r)}</td>"
        f"<td>{r['selected']}</td>" + (f"<td>{cell(r)}</td>" if cell else "") + "</tr>" for r in s["trials"])
    figs = s["figures"]
    imgs = [("Latent trajectories of a defence, tau = 0 vs 20 (paper Fig. 3/4)", figs["latent"]),
            ("Runtime per prediction (paper Fig. 6)", figs["runtime"]),
            ("Generalisation to an unseen centre punch (paper Fig. 7)", figs["generalisation"]),
            ("Behaviour log-likelihoods and selection during the replay (paper Fig. 8)", figs["likelihoods"])]
    imgs += [(title, figs[key]) for title, key in figures]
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
            "<th>recognition</th><th>selected</th>" + (f"<th>{header}</th>" if cell else "") + "</tr>",
            rows, "</table>"]
    for title, text in sections:
        html.append(f"<h2>{title}</h2><pre>{text}</pre>")
    md = ["# Interaction learning report", "",
          f"Task: {s['task']}; behaviours: {', '.join(s['behaviors'])}", "",
          f"- recognition accuracy (seen behaviours, during the attack): {100 * s['recognition_accuracy']:.0f} %",
          f"- response RMSE: {s['response_rmse_rad']:.4f} rad",
          f"- latency observation -> response p50/p99: {s['latency_observation_to_response_ms_p50_p99']} ms",
          f"- latency observation -> NAO command p50/p99: {s['latency_observation_to_nao_command_ms_p50_p99']} ms",
          "- generalisation wrist-height RMS error: "
          + ", ".join(f"{k} {v:.1f} cm" for k, v in s["generalisation_wrist_height_rms_cm"].items()), ""]
    for title, text in sections:
        md += [f"## {title}", "", text, ""]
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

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

__all__ = ["latent_figure", "runtime_figure", "generalisation_figure", "likelihood_figure",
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

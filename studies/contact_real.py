#!/usr/bin/env python3
"""Contact figures on real hand contact (the development proxy): NuiSI registered into one
shared frame (interaction_learning.importers.nuisi_register: one yaw + translation per recording,
ESTIMATED by assuming the right hands meet at each repetition's contact moment), evaluated on the
swap split (train with person 1 observed, test with person 2 observed, and the reverse).

    python -m studies.contact_real [--shared ../shared] [--work DIR]
        [--interactions fistbump1 handshake2 highfive1 rocket [wave1]] [--registration own|others]
        [--methods pm_im hmm_ppca_im ppca_im gmr ridge nn promp mean]
        [--variants plain contact [relative metres]] [--together] [--radius 0.10] [--json F]
        [--split swap|pairs]
        [--plot PNG] [--no-evaluate]

The pipeline is the one the held-out judging uses: the registered trials of both role assignments
are written as interchange .npz files (group = the role assignment ``partner=1|2``), imported with
``import_skeletons --format npz``, and each interaction evaluated with
``evaluate BAGS --features positions --group-by group --contact right_hand:right_hand
--reach-radius R [--contact-adapt]`` (the commands run in-process through their ``main``, as
they are: whatever the features / contact options of ``evaluate`` are today). Prints the
registration figures, progress, a markdown table (RMSE cm and the contact block per interaction,
method and variant) and writes the JSON. The whole default run takes about a minute on the shared
2-core machine (measured: 52 s for plain + contact); ``--interactions`` / ``--methods`` for a part.
"""
from interaction_ros import blas_threads  # noqa: F401,I001  (pins BLAS threads before numpy)

import argparse
import glob
import json
import os
import sys
import tempfile
import time

METHODS = ["pm_im", "hmm_ppca_im", "ppca_im", "gmr", "ridge", "nn", "promp", "mean"]
PAIR = "right_hand:right_hand"
# evaluate's extra flags per variant: plain = evaluate's defaults (the person-invariant features
# today) without the contact model (on by default on these bags); contact = --contact-adapt;
# relative = the partner-relative input alone (today the feature space --contact-adapt runs in,
# without the adaptation); metres = plain body-frame metres (what --contact-adapt forces today,
# without the partner channels)
VARIANTS = {"plain": ["--no-contact-adapt"], "contact": ["--contact-adapt"],
            "relative": ["--partner-relative", "--no-contact-adapt"],
            "metres": ["--no-rest-relative", "--no-size-normalised", "--no-contact-adapt"]}


# --split pairs: repetition k goes to pseudo-pair k % 5 with this role assignment (as
# studies/shared_frame_pairs.py does), so leave-one-group-out has five folds and the training
# side four groups: the path where the contact model cross-fits and chooses its
# regularisation on folds of groups. The pseudo-pairs are the same two people.
PAIR_ROLES = ("partner=1", "partner=2", "partner=1", "partner=2", "partner=1")


def pseudo_pairs(trials):
    """The swap trials regrouped into five pseudo-pairs (``PAIR_ROLES``)."""
    import dataclasses
    import re
    out = []
    for t in trials:
        rep = t.source.get("repetition_group", t.group)
        k = int(re.findall(r"(\d+)$", rep)[-1])
        if t.group == PAIR_ROLES[k % 5]:
            out.append(dataclasses.replace(t, group=f"pair{k % 5}"))
    return out


def prepare(shared, work, interactions, say, registration="own", split="swap"):
    """Register, write the swap-split (or pseudo-pair) .npz files and import them:
    {interaction: bag folder}, {interaction: Registration}."""
    from interaction_learning.cli import import_skeletons
    from interaction_learning.importers import nuisi_register as nr
    root = os.path.join(shared, "mocap", "nuisi")
    if not os.path.isdir(root):
        raise FileNotFoundError(f"{root} is absent (NuiSI is read from ../shared/mocap/nuisi)")
    bags, regs, shown = {}, {}, {}
    for name in interactions:
        trials, reg = nr.swap_trials(root, [name], registration=registration)
        regs[name] = reg[name]
        shown[name] = [t for t in trials if t.group == "partner=1"]   # person 1 = partner
        say(f"[contact_real] registered {reg[name].summary()}")
        if split == "pairs":
            trials = pseudo_pairs(trials)
        npz = os.path.join(work, "npz", name)
        nr.write_swap_npz(npz, trials)
        out = os.path.join(work, "bags", name)
        rc = import_skeletons.main(sorted(glob.glob(os.path.join(npz, "*.npz")))
                                   + ["--format", "npz", "--out", out, "--overwrite", "--quiet"])
        if rc != 0:
            raise RuntimeError(f"import_skeletons failed on {npz} (exit {rc})")
        bags[name] = out
        say(f"[contact_real] {name}: {len(trials)} trials (both role assignments) -> {out}")
    return bags, regs, shown


def plot(regs, shown, path):
    """Top view of both people at each repetition's contact moment (shoulder lines, torsos,
    right hands) and the right hands' distance around it, per recording."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from interaction_learning.importers.nuisi import JOINTS
    j = {n: i for i, n in enumerate(JOINTS)}
    names = list(regs)
    fig, axes = plt.subplots(2, len(names), figsize=(3.6 * len(names), 7.2), squeeze=False)
    for c, name in enumerate(names):
        reg, trials = regs[name], shown[name]
        ax = axes[0, c]
        for k, t in enumerate(trials):
            i = int(reg.contact_frame[k])
            for p, col in ((t.partner[i], "C0"), (t.controlled[i], "C3")):
                sh = p[[j["left_shoulder"], j["right_shoulder"]]]
                ax.plot(sh[:, 0], sh[:, 1], color=col, lw=0.8, alpha=0.6)
                ax.plot(*p[j["torso"], :2], "o", color=col, ms=3, alpha=0.6)
                ax.plot(*p[j["right_hand"], :2], "x", color=col, ms=4, alpha=0.8)
        d = reg.as_dict()
        src = f"frame of {len(d['from'])} other recording(s)" if "from" in d else "own frame"
        ax.set_title(f"{name} ({src})\ntorsos {d['torso_distance_m_median']:.2f} m, facing "
                     f"{d['facing_rest_deg_median']:.0f} deg at rest", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m] (person 1's sensor frame)")
        if c == 0:
            ax.set_ylabel("y [m]")
            ax.plot([], [], "C0", label="person 1: shoulders, torso o, right hand x")
            ax.plot([], [], "C3", label="person 2 (registered)")
            ax.legend(fontsize=7, loc="lower left")
        ax = axes[1, c]
        for k, t in enumerate(trials):
            dist = np.linalg.norm(t.partner[:, j["right_hand"]] - t.controlled[:, j["right_hand"]], axis=1)
            ax.plot((np.arange(len(dist)) - reg.contact_frame[k]) / t.rate, 100 * dist, lw=0.7,
                    color="0.3", alpha=0.5)
        ax.axhline(10, color="C2", ls="--", lw=1, label="10 cm")
        ax.set_xlim(-2.5, 2.5)
        ax.set_ylim(0, 80)
        ax.set_xlabel("time from the contact moment [s]" if d["joints"] else
                      "time from the middle of the active part [s]")
        if c == 0:
            ax.set_ylabel("right hand - right hand [cm]")
            ax.legend(fontsize=7)
    fig.suptitle("NuiSI registered into one shared frame (estimated by assuming the hands meet "
                 "at contact: a development proxy)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=72)
    plt.close(fig)


def run(bags, methods, variant, radius, work, name, seed=0):
    from interaction_learning.cli import evaluate
    out = os.path.join(work, f"eval_{name}_{variant}.json")
    argv = [*bags, "--features", "positions", "--group-by", "group", "--contact", PAIR,
            "--reach-radius", f"{radius:g}", "--methods", *methods, "--json", out,
            "--seed", str(seed), "--quiet"]
    argv += VARIANTS[variant]
    import contextlib
    import io
    with contextlib.redirect_stdout(io.StringIO()):   # its own tables: the JSON has them
        rc = evaluate.main(argv)
    if rc not in (0, None):
        raise RuntimeError(f"evaluate {' '.join(argv)} exited {rc}")
    with open(out) as f:
        return json.load(f)


def main(argv=None):
    from interaction_learning.importers.nuisi_register import INTERACTIONS
    from studies.paths import SHARED
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shared", default=SHARED,
                    help="the shared data folder (default ../shared)")
    ap.add_argument("--work", metavar="DIR", help="keep the .npz files, bags and per-run JSON here "
                                                  "(default: a temporary folder, removed)")
    ap.add_argument("--interactions", nargs="+", default=list(INTERACTIONS),
                    choices=INTERACTIONS + ("wave1",),
                    help="registered recordings (default: the four with contact; wave1 gets the "
                         "frame of the v1 contact recordings)")
    ap.add_argument("--registration", choices=("own", "others"), default="own",
                    help="own: each recording's frame fitted on its own contact moments "
                         "(default); others: each v1 recording's frame transferred from the other "
                         "v1 contact recordings (same sensors; the rocket, alone in v2, keeps its own)")
    ap.add_argument("--split", choices=("swap", "pairs"), default="swap",
                    help="swap: the two role assignments, train on one, test on the other "
                         "(default); pairs: five pseudo-pairs of the same two people (repetition "
                         "k -> pair k %% 5, alternating roles), leave-one-pair-out: the contact "
                         "model then chooses its regularisation on folds of groups")
    ap.add_argument("--methods", nargs="+", default=METHODS, metavar="NAME",
                    help=f"evaluate's method names (default: {' '.join(METHODS)})")
    ap.add_argument("--variants", nargs="+", default=["plain", "contact"], choices=list(VARIANTS),
                    help="plain: evaluate as is; contact: with --contact-adapt; relative: with "
                         "--partner-relative; metres: --no-rest-relative --no-size-normalised "
                         "(default: plain contact)")
    ap.add_argument("--together", action="store_true",
                    help="also one evaluate run over all the interactions at once (the models "
                         "then also recognise the behaviour; row 'together')")
    ap.add_argument("--radius", type=float, default=0.10, help="contact radius, m (default 0.10)")
    ap.add_argument("--json", metavar="FILE", help="write {registration, results} as JSON")
    ap.add_argument("--plot", metavar="PNG", help="top view at the contact moments and the hands' "
                                                 "distance around them, per recording")
    ap.add_argument("--no-evaluate", action="store_true",
                    help="register (and --plot) only, no evaluate runs")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    if not 0 < args.radius <= 1:
        ap.error("--radius must be in (0, 1] m")
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    t0 = time.perf_counter()
    tmp = None
    if args.work is None:
        tmp = tempfile.TemporaryDirectory(prefix="contact_real_")
        work = tmp.name
    else:
        work = args.work
        os.makedirs(work, exist_ok=True)
    try:
        bags, regs, shown = prepare(args.shared, work, args.interactions, say, args.registration,
                                    args.split)
        if args.plot:
            plot(regs, shown, args.plot)
            say(f"[contact_real] wrote {args.plot}")
        results = {}
        runs = [] if args.no_evaluate else [(name, [bags[name]]) for name in args.interactions]
        if args.together and not args.no_evaluate:
            runs.append(("together", [bags[n] for n in args.interactions]))
        for name, folders in runs:
            for var in args.variants:
                res = run(folders, args.methods, var, args.radius, work, name)
                results.setdefault(name, {})[var] = {
                    m: {"rmse_cm": s["rmse_cm"], "contact": s.get("contact")}
                    for m, s in res["methods"].items()}
                say(f"[contact_real] {name} {var} done ({time.perf_counter() - t0:.0f} s)")
    except (FileNotFoundError, RuntimeError, ValueError) as exc:
        print(f"contact_real: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if tmp is not None:
            tmp.cleanup()
    f = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
    print("\n| recording | frame from | residual / hand gap cm (median / max) | facing deg (contact / "
          "rest) | torso distance m | floor gap cm | yaw deg (sd) | contact-only yaw deg |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r in regs.items():
        d = r.as_dict()
        src = "+".join(k.split(":")[1] for k in d["from"]) if "from" in d else f"own ({d['yaw_from']})"
        cy = (f"{d['yaw_contact_deg']:+.0f} +- {d['yaw_contact_sd_deg']:.0f}"
              if "yaw_contact_deg" in d else "-")
        print(f"| {name} | {src} | {f(d['residual_cm_median'], '.1f')} / "
              f"{f(d['residual_cm_max_used'], '.1f')} ({d['used']}/{d['repetitions']} used) | "
              f"{f(d['facing_deg_median'], '.0f')} / {f(d['facing_rest_deg_median'], '.0f')} | "
              f"{f(d['torso_distance_m_median'], '.2f')} | {d['floor_gap_cm']:+.0f} | "
              f"{d['yaw_deg']:+.0f} ({f(d['yaw_sd_deg'], '.1f')}) | {cy} |")
    print(f"\n| interaction | method | variant | RMSE cm | contact frames | reach % (r = "
          f"{100 * args.radius:.0f} cm) | median miss cm | never reached |")
    print("|---|---|---|---|---|---|---|---|")
    for name, byvar in results.items():
        for m in args.methods:
            for var in args.variants:
                s = byvar[var].get(m)
                if s is None:
                    continue
                c = s["contact"] or {}
                rr = c.get("reach_rate")
                print(f"| {name} | {m} | {var} | {f(s['rmse_cm'], '.1f')} | {c.get('frames')} | "
                      f"{f(None if rr is None else 100 * rr, '.0f')} | {f(c.get('median_miss_cm'), '.1f')} | "
                      f"{c.get('never_reached')}/{c.get('episodes')} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"radius": args.radius, "registration": {n: r.as_dict() for n, r in regs.items()},
                       "results": results}, fh, indent=1)
    say(f"[contact_real] done in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

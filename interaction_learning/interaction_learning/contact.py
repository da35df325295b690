"""Task-space contact: the contact metric of ``evaluate --contact`` and the contact-aware
response (:class:`ContactModel`). Plain numpy, no rclpy.

World information of a trial (``evaluation.Trial.world``, None when the two people are not in
one world frame, e.g. NuiSI): a dict with

* ``A_frame``: the controlled person's :class:`~interaction_learning.features.BodyFrame` (the
  one A's features are expressed in), so a prediction maps back to the world with
  ``A_frame.inverse``;
* ``A_world`` (T, J, 3), ``B_world`` (T, K, 3): both people's joints in the world, metres;
* ``A_joints`` (J,), ``B_joints`` (K,): their joint names.

Contact metric (:func:`contact_trial` per trial, :class:`ContactAccumulator` pooled). For a pair
(controlled joint j, partner joint k) and reach radius r (``reach_radius_m``), over a trial's
active frames S:

* real distance d(t) = ||A_world[t, j] - B_world[t, k]||; the *contact frames* are
  C = {t in S : d(t) <= r};
* the predicted joint in the world a^(t) = A_frame.inverse(prediction)[t, j]; its *miss*
  m(t) = ||a^(t) - B_world[t, k]|| (against the partner's real joint);
* ``frames`` = |C| (pooled over trials and pairs); ``reach_rate`` = the fraction of C with
  m(t) <= r; ``median_miss_cm`` / ``mean_miss_cm`` = the median / mean of m over C, cm;
* an *episode* is one (trial, pair) with at least one contact frame. Its real onset is the
  first contact frame; its predicted onset the first active frame with m(t) <= r (anywhere in
  the active part, so reaching early gives a negative lag). ``onset_lag_s`` = the mean over the
  episodes that reach of (predicted onset - real onset) / rate, seconds (None when none
  reaches); ``never_reached`` = the number of episodes whose predicted joint is within r on
  none of the trial's active frames; ``episodes`` their number.

Contact-aware response (:class:`ContactModel`): needs partner-relative input, i.e. B = [the
partner in their own frame, the partner in the controlled person's frame]
(:func:`interaction_learning.features.with_partner_relative`), so that the live partner's
joints relative to the robot's part are in every frame the model receives, offline and online.

* Discovery (``fit``), per behaviour, no joint names needed: for every (controlled joint j,
  partner joint k) the distance between the demonstrator's joint and the partner's joint, both
  in the controlled person's frame; a pair is a *contact pair* when that distance falls below
  ``contact_threshold_m`` in at least ``min_demo_fraction`` of the behaviour's demonstrations (and on
  ``min_frames`` frames in all); each controlled joint keeps the partner joint it meets on the
  most frames. Its *offset* is the learned relative placement a_j - p_k on the contact frames
  (interaction-mesh-like: the robot keeps the demonstrators' relative pose of the two joints,
  not zero distance), as a ridge-regularised affine function of where the partner's joint is,
  o(p) = c + W (p - mean p) (a hand held farther away is met with a longer reach).
* Contact phase: a two-class Gaussian discriminant on contact vs other frames gives the
  evidence of each frame from x = [p_k, a_j - p_k]: where the partner's joint is (in the
  controlled frame) and where the model's own response puts the controlled joint relative to
  it. At fit time the response is the model's *cross-fitted* answer (the library refits the
  model without each fold of demonstrations; ``cross_fit``), the input it will get at run
  time; without it the demonstrator's joint stands for it. The response carries the model's
  phase: a partner who already holds the hand out, while the demonstrators were still on their
  way, is not yet contact. p(contact) is the forward filter of a two-state chain (contact /
  other) whose transitions are counted on the demonstrations' contact frames
  (``phase_filter``): evidence adds up over frames, as an HMM state posterior does. Departure
  from "blended by the HMM state probability": the library works over any algorithm and no
  generic stepper exposes state posteriors, so the contact phase is its own small HMM over
  the model's answer and the observation, the same for every model.
* Run time (``adapt``): for the selected behaviour's pairs, with w = p(contact), the response's
  joint j becomes (1 - w) a_j + w t_j with the contact target t_j = p_k + o(p_k). With
  ``fuse`` (off by default) t_j is instead the product of the two Gaussians, per axis:
  a_j + s_m / (s_m + s_o) (p_k + o(p_k) - a_j), s_m the model's cross-fitted squared error
  (else its response variance), s_o the placement's residual variance on the training contact
  frames. Applied in :class:`~interaction_learning.library.OnlinePredictor` (so
  ``InteractionLibrary.predict``, offline, is identical; the phase filter's state is the
  stream's and restarts with ``reset``). Only the contacting joint moves (its chain is left to
  the IK). With person-invariant features the adaptation happens in the controlled person's
  metres (``OnlinePredictor.a_map``).
"""
from __future__ import annotations

import warnings

import numpy as np

__all__ = ["DEFAULT_RADIUS", "parse_pair", "resolve_pairs", "check_world", "contact_trial",
           "ContactAccumulator", "world_info", "slice_world", "ContactModel", "recording_features",
           "bag_world", "controlled_height"]

DEFAULT_RADIUS = 0.10
# The contact model's regularisation (std, m) candidates, and the value without data to choose
# from (ContactModel.fit).
REG_GRID = (0.05, 0.10, 0.15, 0.20)
DEFAULT_REG_STD = 0.10
REG_REACH_TOLERANCE = 0.02

from .contact_metrics import (ContactAccumulator, bag_world, check_world, contact_trial,  # noqa: E402,F401
                              controlled_height, parse_pair, recording_features, resolve_pairs,
                              slice_world, world_info)


def _sigmoid(z):
    """p from log-odds z (clipped so that exp never overflows)."""
    return 1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))


class ContactModel:
    """Contact pairs, offsets and contact phases learned from demonstrations (see the module
    docstring). Hyper-parameters: ``contact_threshold_m`` (the learning threshold, m: a
    demonstration frame is in contact when the pair is within it; ``radius`` is its deprecated
    former name, and its key in model files), ``min_demo_fraction``, ``min_frames``,
    ``reg`` (covariance regularisation of the phase discriminant and ridge of the placement,
    m^2; default None: chosen in ``fit`` from the cross-fitted answers among
    :data:`REG_GRID`, else :data:`DEFAULT_REG_STD` squared; it sets how far from where the
    demonstrators met a new partner's contact is still recognised; what each value reaches:
    doc/contact.md section 2), ``fuse`` (default off: with it the answer keeps a share of the
    model's own answer, weighed by the model's cross-fitted error; on a new person that error
    is larger than any estimate from the training people, doc/contact.md), ``cross_fit``
    (folds of :meth:`InteractionLibrary.fit`'s cross-fitted answers; 0 or 1: the
    demonstrator's joint stands for the answer), ``phase_filter`` (the contact phase as a
    two-state forward filter, default; off: each frame alone), ``model_sees_relative``:
    whether the interaction model itself also gets the partner-relative channels (default
    False: the library gives the model the partner in their own frame only, and the contact
    model the rest; with few demonstrations the doubled input made every model's RMSE worse,
    doc/contact.md). Fitted: ``pairs_`` {behaviour
    index: (n, 2) int [controlled joint, partner joint]}, ``offsets_`` (n, 3) (c), ``coefs_``
    (n, 3, 3) (W, in ``o = c + (p - means_[:, 1, :3]) @ coefs_``), the discriminants'
    ``means_`` (n, 2, 6), ``covs_`` (n, 2, 6, 6) (class 0 other, 1 contact; x = [p_k,
    a_j - p_k]), ``priors_`` (n,) p(contact), ``trans_`` (n, 2) [p(other -> contact),
    p(contact -> contact)] per frame, ``err_`` (n, 3) or None; ``n_features_a_``,
    ``n_features_b_``, ``behaviors_``."""

    ARRAYS = ("behavior", "pairs", "offsets", "coefs", "resid", "means", "covs", "priors")

    def __init__(self, contact_threshold_m=DEFAULT_RADIUS, min_demo_fraction=0.5, min_frames=3,
                 reg=None, fuse=False, model_sees_relative=False, cross_fit=3, phase_filter=True,
                 *, radius=None):
        if radius is not None:
            warnings.warn("ContactModel(radius=) is deprecated: pass contact_threshold_m=",
                          DeprecationWarning, stacklevel=2)
            contact_threshold_m = radius
        self.contact_threshold_m = float(contact_threshold_m)
        self.min_demo_fraction = float(min_demo_fraction)
        self.min_frames = int(min_frames)
        self.reg = None if reg is None else float(reg)     # None: chosen in fit (reg_)
        self.fuse = bool(fuse)
        self.model_sees_relative = bool(model_sees_relative)
        self.cross_fit = int(cross_fit)
        self.phase_filter = bool(phase_filter)
        if not (self.contact_threshold_m > 0 and 0 < self.min_demo_fraction <= 1 and self.min_frames >= 1
                and (self.reg is None or self.reg > 0) and self.cross_fit >= 0):
            raise ValueError(f"ContactModel: bad hyper-parameters {self.get_params()}")

    def get_params(self) -> dict:
        return {"contact_threshold_m": self.contact_threshold_m, "min_demo_fraction": self.min_demo_fraction,
                "min_frames": self.min_frames, "reg": self.reg, "fuse": self.fuse,
                "model_sees_relative": self.model_sees_relative, "cross_fit": self.cross_fit,
                "phase_filter": self.phase_filter}

    def fit(self, demos, behaviors=None, predictions=None, folds=None) -> "ContactModel":
        """``demos``: {behaviour: [(A (T, J*3), B (T, 2*K*3) with partner-relative channels)]},
        A in metres of the controlled body frame; ``behaviors``: the library's behaviour order
        (default sorted as the models sort); ``predictions``: {behaviour: [(T, J*3) the
        model's answers to each demonstration's partner, metres]} from models that did not
        see it (``InteractionLibrary`` cross-fits them, ``cross_fit`` folds), or None;
        ``folds``: {behaviour: [the cross-fitting fold of each demonstration]}.

        Pairs, offsets and the contact frames always come from the demonstrators' real joints.
        With ``predictions`` the phase discriminant is fitted on the model's answers (the run
        time input: a model that misses by 15 cm on a new partner must still be recognised as
        in contact) and ``err_`` (n, 3), the model's squared error on the contact frames per
        axis, replaces the model's own variance in the fusion (``fuse``): a model's variance
        says how its demonstrators varied, not how far it misses a new person. Without them
        the demonstrator's joint stands for the answer and ``err_`` is None.

        ``reg`` None (default) is chosen from the data: with ``predictions`` and ``folds`` of
        at least two folds, each of :data:`REG_GRID` (std, m) is scored by the same folds
        (fitted without a fold, its reach within ``contact_threshold_m`` on that fold's contact frames,
        adapted from its cross-fitted answers); of those within :data:`REG_REACH_TOLERANCE`
        of the best reach, the one with the lowest squared error of the adapted joints over
        all frames; else :data:`DEFAULT_REG_STD`. ``reg_`` (m^2) is the value
        used, ``reg_scores_`` {std: [reach, squared error]} the scores."""
        self.behaviors_ = list(behaviors if behaviors is not None else demos)
        first = next(iter(demos.values()))[0]
        da, db = first[0].shape[1], first[1].shape[1]
        if da % 3 or db % 6:
            raise ValueError(f"ContactModel needs position features with partner-relative "
                             f"channels (A J*3, B 2*K*3), got {da} and {db} columns")
        self.n_features_a_, self.n_features_b_ = da, db
        self.reg_scores_ = None
        reg = self.reg
        if reg is None:
            reg = DEFAULT_REG_STD ** 2
            ids = sorted({f for fs in (folds or {}).values() for f in fs})
            if predictions is not None and len(ids) >= 2:
                self.reg_scores_ = {std: self._score_reg(demos, predictions, folds, ids, std ** 2)
                                    for std in REG_GRID}
                top = max(v[0] for v in self.reg_scores_.values())
                # within REG_REACH_TOLERANCE of the best reach (one frame more or less decides
                # nothing), the lowest squared error: the RMSE is to be no worse
                best = min((std for std in REG_GRID
                            if self.reg_scores_[std][0] >= top - REG_REACH_TOLERANCE),
                           key=lambda std: self.reg_scores_[std][1])
                reg = best ** 2
        self.reg_ = float(reg)
        self._fit_rows(demos, predictions, self.reg_)
        return self

    def _score_reg(self, demos, predictions, folds, ids, reg):
        """[reach within contact_threshold_m on the held-out folds' contact frames, squared error of the
        adapted contacting joints over all their frames] of ``reg``, fold by fold."""
        hits = frames = 0
        sq = 0.0
        half = self.n_features_b_ // 2           # the partner-relative channels
        for f in ids:
            train = {h: [d for d, g in zip(ts, folds[h]) if g != f] for h, ts in demos.items()}
            pred = {h: [m for m, g in zip(predictions[h], folds[h]) if g != f] for h in demos}
            keep = [h for h in demos if train[h]]
            self._fit_rows({h: train[h] for h in keep}, {h: pred[h] for h in keep}, reg)
            for h, ts in demos.items():
                hi = self.behaviors_.index(h)
                pairs = self.pairs_of(hi)
                if not len(pairs):
                    continue
                for (A, B), M, g in zip(ts, predictions[h], folds[h]):
                    if g != f:
                        continue
                    out = self.adapt_all(M, B, np.full(len(B), hi))
                    for j, k in pairs:
                        p = B[:, half + 3 * k: half + 3 * k + 3]
                        real = np.linalg.norm(A[:, 3 * j:3 * j + 3] - p, axis=1) <= self.contact_threshold_m
                        miss = np.linalg.norm(out[:, 3 * j:3 * j + 3] - p, axis=1)
                        hits += int(np.sum(miss[real] <= self.contact_threshold_m))
                        frames += int(real.sum())
                        sq += float(np.sum((out[:, 3 * j:3 * j + 3] - A[:, 3 * j:3 * j + 3]) ** 2))
        return [hits / frames if frames else 0.0, sq]

    def _fit_rows(self, demos, predictions, reg):
        """Pairs, placements, discriminants and transitions of ``demos`` with ``reg``."""
        db = self.n_features_b_
        rows = []
        for h, name in enumerate(self.behaviors_):
            trials = demos.get(name, [])
            if not trials:
                continue
            As = [np.asarray(A, dtype=np.float64).reshape(len(A), -1, 3) for A, _ in trials]
            Ps = [np.asarray(B, dtype=np.float64)[:, db // 2:].reshape(len(B), -1, 3)
                  for _, B in trials]
            D = [np.linalg.norm(a[:, :, None] - p[:, None], axis=3) <= self.contact_threshold_m
                 for a, p in zip(As, Ps)]                       # (T, J, K) contact masks
            frames = sum(c.sum(axis=0) for c in D)              # (J, K)
            demo_frac = sum(c.any(axis=0) for c in D) / len(D)
            ok = (demo_frac >= self.min_demo_fraction) & (frames >= self.min_frames)
            Ms = None
            if predictions is not None:
                Ms = [np.asarray(M, dtype=np.float64).reshape(len(M), -1, 3)
                      for M in predictions[name]]
            for j in np.flatnonzero(ok.any(axis=1)):
                k = int(np.argmax(np.where(ok[j], frames[j], -1)))
                c = np.concatenate([m[:, j, k] for m in D])
                a = np.concatenate([x[:, j] for x in As])
                p = np.concatenate([x[:, k] for x in Ps])
                off, W, res = self._placement(p[c], a[c] - p[c], reg)
                answer = a if Ms is None else np.concatenate([x[:, j] for x in Ms])
                err = None if Ms is None else np.mean((answer[c] - a[c]) ** 2, axis=0) + 1e-6
                x = np.hstack([p, answer - p])
                rows.append((h, j, k, off, self._gauss(x[~c], reg), self._gauss(x[c], reg),
                             c.mean(), W, res, err,
                             self._transitions([m[:, j, k] for m in D])))
        n = len(rows)
        self.behavior_ = np.array([r[0] for r in rows], dtype=np.int64)
        self.pairs_all_ = np.array([[r[1], r[2]] for r in rows], dtype=np.int64).reshape(n, 2)
        self.offsets_ = np.array([r[3] for r in rows]).reshape(n, 3)
        self.coefs_ = np.array([r[7] for r in rows]).reshape(n, 3, 3)
        self.resid_ = np.array([r[8] for r in rows]).reshape(n, 3)
        self.means_ = np.array([[r[4][0], r[5][0]] for r in rows]).reshape(n, 2, 6)
        self.covs_ = np.array([[r[4][1], r[5][1]] for r in rows]).reshape(n, 2, 6, 6)
        self.priors_ = np.array([r[6] for r in rows], dtype=np.float64).reshape(n)
        self.err_ = None if predictions is None else np.array([r[9] for r in rows]).reshape(n, 3)
        self.trans_ = np.array([r[10] for r in rows], dtype=np.float64).reshape(n, 2)
        self._prepare()

    @staticmethod
    def _transitions(masks):
        """[p(other -> contact), p(contact -> contact)] per frame over the demonstrations'
        contact masks (add-one smoothed): the contact phase's two-state chain."""
        n = np.zeros((2, 2))
        for c in masks:
            c = np.asarray(c, dtype=int)
            np.add.at(n, (c[:-1], c[1:]), 1)
        return [(n[0, 1] + 1) / (n[0].sum() + 2), (n[1, 1] + 1) / (n[1].sum() + 2)]

    @staticmethod
    def _placement(p, y, reg):
        """Ridge fit y ~ c + (p - mean p) W on the contact frames (penalty ``reg`` per frame)."""
        X = p - p.mean(axis=0)
        W = np.linalg.solve(X.T @ X + reg * len(p) * np.eye(3), X.T @ (y - y.mean(axis=0)))
        res = y - y.mean(axis=0) - X @ W
        return y.mean(axis=0), W, np.mean(res ** 2, axis=0) + 1e-6     # (residual variance, m^2)

    @staticmethod
    def _gauss(x, reg):
        d = x.shape[1]
        if len(x) < 2:   # a class with (almost) no frames: broad, so it never dominates
            return np.zeros(d), np.eye(d)
        return x.mean(axis=0), np.cov(x.T) + reg * np.eye(d)

    def _prepare(self):
        """Per-behaviour index lists and the discriminants' precisions for the per-frame path."""
        self.pairs_ = {h: np.flatnonzero(self.behavior_ == h) for h in range(len(self.behaviors_))}
        self._prec = np.linalg.inv(self.covs_)
        _, logdet = np.linalg.slogdet(self.covs_)
        pr = np.clip(self.priors_, 1e-6, 1 - 1e-6)
        self._prior_odds = np.log(pr) - np.log1p(-pr)
        self._lbias = -0.5 * (logdet[:, 1] - logdet[:, 0])
        self._cols_a = self.pairs_all_[:, 0:1] * 3 + np.arange(3)
        self._cols_p = self.n_features_b_ // 2 + self.pairs_all_[:, 1:2] * 3 + np.arange(3)

    def describe(self, joints_a=None, joints_b=None) -> list:
        """[{behavior, controlled, partner, offset_cm, contact_fraction}] of the fitted pairs."""
        name = lambda names, i: names[i] if names is not None else int(i)  # noqa: E731
        return [{"behavior": self.behaviors_[h], "controlled": name(joints_a, j),
                 "partner": name(joints_b, k),
                 "offset_cm": [round(float(v) * 100, 1) for v in self.offsets_[i]],
                 "contact_fraction": round(float(self.priors_[i]), 3)}
                for i, (h, (j, k)) in enumerate(zip(self.behavior_, self.pairs_all_))]

    def phase(self, B, A, h) -> np.ndarray:
        """p(contact) (T, n_h) of behaviour ``h``'s pairs for partner frames B (T, Db) and the
        model's responses A (T, Da), each frame alone (the discriminant with the contact
        frames' share as prior; :meth:`adapt` with a ``state`` filters it over time)."""
        idx = self.pairs_[h]
        return _sigmoid(self._prior_odds[idx] + self._evidence(B, A, h))

    def phase_track(self, B, A, h) -> np.ndarray:
        """p(contact) (T, n_h) of behaviour ``h``'s pairs as one stream's :meth:`adapt` gives
        it (the phase filter from :meth:`initial_state`; each frame alone without it)."""
        if not (self.phase_filter and self.trans_ is not None):
            return self.phase(B, A, h)
        state = self.initial_state()
        B, A = np.asarray(B, dtype=np.float64), np.asarray(A, dtype=np.float64)
        return np.array([self._filtered(B[t:t + 1], A[t:t + 1], h, state)
                         for t in range(len(B))]).reshape(len(B), -1)

    def initial_state(self) -> np.ndarray:
        """The phase filter's state before a stream's first frame: p(contact) (n,) of every
        pair, the contact frames' share in the demonstrations."""
        return np.clip(self.priors_, 1e-6, 1 - 1e-6).astype(np.float64)

    def _filtered(self, B, A, h, state) -> np.ndarray:
        """One step of the contact phase's two-state forward filter for behaviour ``h``'s
        pairs (``state`` (n,) updated in place): the previous p(contact) through the learned
        transitions, then this frame's evidence. Brief doubts of one frame no longer let the
        hand drop off the partner's, and a run of frames that all lean to contact adds up.
        Returns the larger of that and the frame's own p(contact) (:meth:`phase`): fast onset,
        filtered hold."""
        idx = self.pairs_[h]
        s = state[idx]
        prior = np.clip(s * self.trans_[idx, 1] + (1.0 - s) * self.trans_[idx, 0], 1e-9, 1 - 1e-9)
        e = self._evidence(B, A, h)[0]
        w = _sigmoid(np.log(prior) - np.log1p(-prior) + e)
        state[idx] = w
        # The onset follows the frame's own evidence: the chain's rare entry would hold the
        # first contact frame back by one frame, and an arm that starts moving a frame late
        # arrives late (doc/contact.md section 9). Once in contact the filter holds it through
        # brief doubts.
        return np.maximum(w, _sigmoid(self._prior_odds[idx] + e))

    def _evidence(self, B, A, h) -> np.ndarray:
        """log N(x | contact) - log N(x | other) (T, n_h), x = [p_k, a_j - p_k]."""
        idx = self.pairs_[h]
        p = np.asarray(B, dtype=np.float64)[:, self._cols_p[idx]]          # (T, n, 3)
        a = np.asarray(A, dtype=np.float64)[:, self._cols_a[idx]]
        x = np.concatenate([p, a - p], axis=2)                              # (T, n, 6)
        d0 = x - self.means_[idx, 0]
        d1 = x - self.means_[idx, 1]
        q0 = np.einsum("tni,nij,tnj->tn", d0, self._prec[idx, 0], d0)
        q1 = np.einsum("tni,nij,tnj->tn", d1, self._prec[idx, 1], d1)
        return self._lbias[idx] - 0.5 * (q1 - q0)

    def adapt(self, mean, b, h, variance=None, return_phase=False, state=None):
        """The response ``mean`` (Da,) adapted to the partner frame ``b`` (Db,) for behaviour
        ``h``: each contacting joint pulled to the partner's joint plus the offset, by p(contact)
        (with ``fuse``: fused with the model's error or ``variance`` (Da,)). ``state``: the
        stream's phase filter state (:meth:`initial_state`, updated in place; with
        ``phase_filter`` the phase is then filtered over the frames, else each frame alone).
        Returns a new array (``mean`` is not changed); with ``return_phase`` (array,
        p(contact) (n,) of behaviour ``h``'s pairs, :meth:`pairs_of`)."""
        idx = self.pairs_.get(int(h))
        if idx is None or not len(idx):
            return (mean, np.zeros(0)) if return_phase else mean
        if state is not None and self.phase_filter and self.trans_ is not None:
            w = self._filtered(b[None], np.asarray(mean)[None], h, state)[:, None]
        else:
            w = self.phase(b[None], np.asarray(mean)[None], h)[0][:, None]   # (n, 1)
        out = np.array(mean, dtype=np.float64)
        ca = self._cols_a[idx]
        p = b[self._cols_p[idx]]
        target = p + self.offsets_[idx] + np.einsum("ni,nij->nj", p - self.means_[idx, 1, :3],
                                                    self.coefs_[idx])
        if self.fuse and (variance is not None or self.err_ is not None):
            s_m = (np.asarray(variance, dtype=np.float64)[ca] if self.err_ is None
                   else self.err_[idx])
            target = out[ca] + s_m / (s_m + self.resid_[idx]) * (target - out[ca])
        out[ca] = (1.0 - w) * out[ca] + w * target
        return (out, w[:, 0]) if return_phase else out

    def pairs_of(self, h) -> np.ndarray:
        """(n, 2) [controlled joint, partner joint] indices of behaviour ``h``'s pairs, in the
        order of :meth:`adapt`'s phase."""
        idx = self.pairs_.get(int(h))
        return np.zeros((0, 2), dtype=np.int64) if idx is None else self.pairs_all_[idx]

    def adapt_all(self, mean, B, selected, variance=None) -> np.ndarray:
        """:meth:`adapt` over a whole trial (T, Da) with the selected behaviour per frame (one
        stream: the phase filter runs from :meth:`initial_state`)."""
        out = np.array(mean, dtype=np.float64)
        state = self.initial_state()
        for t in range(len(out)):
            out[t] = self.adapt(out[t], B[t], selected[t],
                                None if variance is None else variance[t], state=state)
        return out

    def to_arrays(self) -> tuple:
        arrays = {"behavior": self.behavior_, "pairs": self.pairs_all_, "offsets": self.offsets_,
                  "coefs": self.coefs_, "resid": self.resid_,
                  "means": self.means_, "covs": self.covs_, "priors": self.priors_}
        if self.err_ is not None:
            arrays["err"] = self.err_
        if self.trans_ is not None:
            arrays["trans"] = self.trans_
        params = self.get_params()        # the model file's key is "radius" (compatibility)
        info = {"params": {"radius": params.pop("contact_threshold_m"), **params},
                "n_features_a": self.n_features_a_,
                "n_features_b": self.n_features_b_, "reg_chosen": self.reg_}
        return arrays, info

    @classmethod
    def from_arrays(cls, arrays, info, behaviors) -> "ContactModel":
        """Rebuild from :meth:`to_arrays`; every array's shape, range and finiteness is checked
        (ValueError naming the array)."""
        params = dict(info["params"])
        if "radius" in params:              # the model file's name of contact_threshold_m
            params["contact_threshold_m"] = params.pop("radius")
        m = cls(**params)
        m.behaviors_ = list(behaviors)
        m.n_features_a_, m.n_features_b_ = int(info["n_features_a"]), int(info["n_features_b"])
        missing = [k for k in cls.ARRAYS if k not in arrays]
        if missing:
            raise ValueError(f"contact: array 'contact/{missing[0]}' is missing")
        beh = np.asarray(arrays["behavior"])
        n = beh.shape[0] if beh.ndim == 1 else -1
        shapes = {"behavior": (n,), "pairs": (n, 2), "offsets": (n, 3), "coefs": (n, 3, 3),
                  "resid": (n, 3),
                  "means": (n, 2, 6),
                  "covs": (n, 2, 6, 6), "priors": (n,)}
        for k, shp in shapes.items():
            a = np.asarray(arrays[k])
            if n < 0 or a.shape != shp or not np.all(np.isfinite(a)):
                raise ValueError(f"contact: array 'contact/{k}' must be finite {shp}, got {a.shape}")
        pairs = np.asarray(arrays["pairs"])
        if (n and (beh.min() < 0 or beh.max() >= len(m.behaviors_) or pairs.min() < 0
                   or pairs[:, 0].max() >= m.n_features_a_ // 3
                   or pairs[:, 1].max() >= m.n_features_b_ // 6)):
            raise ValueError("contact: array 'contact/pairs' or 'contact/behavior' out of range")
        if np.any(np.linalg.eigvalsh(np.asarray(arrays["covs"])) <= 0):
            raise ValueError("contact: array 'contact/covs' is not positive definite")
        pri = np.asarray(arrays["priors"])
        if np.any((pri < 0) | (pri > 1)):
            raise ValueError("contact: array 'contact/priors' must be in [0, 1]")
        m.behavior_, m.pairs_all_ = beh.astype(np.int64), pairs.astype(np.int64)
        m.offsets_, m.means_ = np.asarray(arrays["offsets"], float), np.asarray(arrays["means"], float)
        m.coefs_, m.resid_ = np.asarray(arrays["coefs"], float), np.asarray(arrays["resid"], float)
        if np.any(m.resid_ <= 0):
            raise ValueError("contact: array 'contact/resid' must be positive variances")
        m.covs_, m.priors_ = np.asarray(arrays["covs"], float), pri.astype(float)
        m.err_ = None
        if "err" in arrays:
            err = np.asarray(arrays["err"])
            if err.shape != (n, 3) or not np.all(np.isfinite(err)) or np.any(err <= 0):
                raise ValueError(f"contact: array 'contact/err' must be positive finite {(n, 3)}, "
                                 f"got {err.shape}")
            m.err_ = err.astype(float)
        m.reg_ = info.get("reg_chosen", m.reg)
        m.reg_scores_ = None
        m.trans_ = None            # files before the phase filter: each frame alone
        if "trans" in arrays:
            tr = np.asarray(arrays["trans"])
            if tr.shape != (n, 2) or not np.all(np.isfinite(tr)) or np.any((tr <= 0) | (tr >= 1)):
                raise ValueError(f"contact: array 'contact/trans' must be probabilities in (0, 1) "
                                 f"{(n, 2)}, got {tr.shape}")
            m.trans_ = tr.astype(float)
        m._prepare()
        return m

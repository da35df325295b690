"""Hyper-parameters from the data: :class:`InteractionModelCV`, a ``*CV`` estimator (like
scikit-learn's ``GridSearchCV``) that chooses a method's model size by inner cross-validation
over the training trials' groups, then refits on all of them.

    from interaction_learning.tuning import InteractionModelCV
    cv = InteractionModelCV("hmm_ppca_im", grid={"coupling_ridge": [300.0, 3000.0]}, n_jobs=2)
    cv.fit(demos, groups=groups)          # demos {behaviour: [(A, B), ...]}, groups alike
    cv.best_params_, cv.best_score_, cv.library_   # the refitted InteractionLibrary

* Folds: leave-one-group-out over ``groups`` (persons or pairs where known) when there are at
  least two groups, at most ``max_folds`` (groups are dealt round-robin, in sorted order, into
  that many folds); otherwise (one group or none) each behaviour's trials in recording order
  are cut into ``max_folds`` consecutive blocks, the k-th blocks of all behaviours forming fold
  k (like ``evaluate_real --split block5``: neighbouring repetitions are held out together).
* Score: the pooled RMSE (cm for position features, the answers' units x 100 otherwise) over
  the held-out trials' active frames, as :func:`evaluation.evaluate` computes it, with the
  library's behaviour selection running (the model must also recognise). The grid point with
  the lowest score wins; ties go to the earlier point of the grid (deterministic).
* Grid: ``grid`` {param: [values]} (every combination, at most ``max_points``), default
  :data:`DEFAULT_GRIDS` for the method (bounded: 2-4 points of the sizes that matter:
  states / frames per state, latent dimensions, ridge, smoothing, tau, mixture components).
* Parallel: the (grid point, fold) fits run through joblib (``n_jobs``; the default backend is
  processes on this machine's cores). The results are gathered in task order and every fit is
  seeded, so any ``n_jobs`` and any backend give the same choice and scores as a serial run.
  On a cluster: ``scheduler="tcp://HOST:PORT"`` (a Dask scheduler; the fits are its tasks,
  the trials sent to each worker once), or joblib's own backends without code changes, e.g.
  ``with joblib.parallel_config(backend="dask"): cv.fit(demos, groups)`` (with a
  ``dask.distributed.Client`` running) or ``backend="ray"`` after ``ray.util.joblib.register_ray()``.

No rclpy. The method is anything :func:`evaluation.make_method` builds (the project's
algorithms and the baselines alike), so baselines are tuned the same way when asked.
"""
from __future__ import annotations

import itertools
import time

import numpy as np

from .evaluation import Trial
from .methods import make_method
from .scoring import recognition, trial_errors
from .features import own_channels

__all__ = ["InteractionModelCV", "DEFAULT_GRIDS", "cv_folds", "expand_grid", "TunedMethod",
           "tuned_factories"]

# Bounded default grids (2-4 points each): the model sizes of each method.
DEFAULT_GRIDS = {
    "hmm_ppca_im": {"frames_per_state": [3.0, 5.0], "coupling_ridge": [1000.0, 10000.0]},
    "pm_im": {"n_states": [10, 20, 30]},
    "ppca_im": {"tau": [5, 20], "n_components": [3, 7]},
    "gmr": {"n_components": [3, 6], "tau": [5, 20]},
    "ridge": {"alpha": [1.0, 100.0, 10000.0]},
    "nn": {"tau": [5, 10, 20]},
    "promp": {"n_basis": [8, 12]},
}


def expand_grid(grid: dict, max_points: int = 16) -> list:
    """Every combination of ``grid`` {param: [values]} as a list of dicts, in the grid's order
    (the last parameter varies fastest). ValueError beyond ``max_points`` or for an empty list."""
    keys = list(grid)
    for k in keys:
        if not isinstance(grid[k], (list, tuple)) or not grid[k]:
            raise ValueError(f"grid: {k} needs a non-empty list of values, got {grid[k]!r}")
    points = [dict(zip(keys, vals)) for vals in itertools.product(*(grid[k] for k in keys))]
    if len(points) > max_points:
        raise ValueError(f"grid of {len(points)} points, more than max_points={max_points}")
    return points


def cv_folds(behaviors, groups=None, max_folds: int = 3) -> list:
    """[(train indices, test indices)] over trials with ``behaviors[i]`` and ``groups[i]``
    (None or all equal: blocks of consecutive trials per behaviour); deterministic."""
    n = len(behaviors)
    keys = None if groups is None else [None if g is None else str(g) for g in groups]
    distinct = sorted({g for g in keys if g is not None}) if keys else []
    if len(distinct) >= 2 and all(g is not None for g in keys):
        k = min(max_folds, len(distinct))
        fold_of_group = {g: i % k for i, g in enumerate(distinct)}
        fold = [fold_of_group[g] for g in keys]
    else:
        k = max_folds
        fold = [0] * n
        by = {}
        for i, b in enumerate(behaviors):
            by.setdefault(b, []).append(i)
        for idx in by.values():
            for j, i in enumerate(idx):
                fold[i] = j * k // len(idx)
    out = []
    for f in range(k):
        test = [i for i in range(n) if fold[i] == f]
        train = [i for i in range(n) if fold[i] != f]
        if test and train:
            out.append((train, test))
    if not out:
        raise ValueError("inner cross-validation needs at least two trials to split")
    return out


def _score_task(method, params, window, hysteresis, seed, train, test, features="positions"):
    """Fit on ``train`` {behaviour: [(A, B)]} and score on ``test`` [(behaviour, A, B,
    active)]: (sum of squared cm, count, correct frames, frames). Runs in a worker."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # tau / states lowered for short data
        meth = make_method(method, params, window, hysteresis, seed).fit(train)
    sq = n = correct = frames = 0
    for beh, A, B, active in test:
        tr = Trial(beh, A, B, active=active)
        mean, sel = meth.run(B)
        e = trial_errors(np.asarray(mean), tr, features)
        sq += e["sq_cm"] if features == "positions" else e["sq_rad"] * 1e4
        n += e["n_cm"] if features == "positions" else e["n_rad"]
        if sel is not None:
            r = recognition(sel, meth.behaviors, beh, tr.active_slice(), 10.0)
            correct += r["correct"]
            frames += r["frames"]
    return float(sq), int(n), int(correct), int(frames)


def _score_split(data, method, params, train, test):
    """:func:`_score_task` of one (grid point, fold): ``data`` = (behaviours, (A, B) pairs,
    active ranges, window, hysteresis, seed, features) of every trial, shared by all tasks;
    ``train`` / ``test`` the fold's trial indices."""
    beh, AB, act, window, hysteresis, seed, features = data
    tr = {}
    for i in train:
        tr.setdefault(beh[i], []).append(AB[i])
    te = [(beh[i], AB[i][0], AB[i][1], act[i]) for i in test]
    return _score_task(method, params, window, hysteresis, seed, tr, te, features)


class InteractionModelCV:
    """Choose ``method``'s hyper-parameters by inner cross-validation, then refit (module
    docstring). ``params``: fixed constructor arguments under every grid point; ``grid``:
    None = :data:`DEFAULT_GRIDS`; ``n_jobs``: joblib workers (1 = serial, -1 = every core);
    ``progress(str)``: one line per grid point. Fitted: ``best_params_``, ``best_score_`` (RMSE
    cm), ``cv_results_`` (a list of {"params", "rmse_cm", "recognition"} per point),
    ``n_folds_``, ``method_`` (the refitted :class:`evaluation.Method`), ``library_`` (its
    InteractionLibrary for the project's algorithms, else None), ``seconds_``.

    ``contact_model`` (a dict of :class:`~interaction_learning.contact.ContactModel`
    arguments): the refitted library gets a contact model (``fit(..., a_maps=)``); the grid
    is scored on the model's own answers (the contact model moves only the contacting joint
    in the contact phases, and needs no size of its own). ``calibration`` (a dict of
    :class:`~interaction_learning.recalibration.ResponseCalibration` arguments): the refitted
    library recalibrates its answers (learnt from ``groups``); the grid is scored without it.

    ``scheduler``: a Dask scheduler's address (or a ``distributed.Client``): the (grid point,
    fold) fits run as tasks on that cluster instead of joblib's workers (``n_jobs`` is then
    unused), the same choice and scores (:mod:`interaction_learning.cluster`)."""

    def __init__(self, method="hmm_ppca_im", grid=None, params=None, max_folds=3, max_points=16,
                 n_jobs=1, window=10, hysteresis=2.0, seed=0, features="positions", progress=None,
                 contact_model=None, scheduler=None, calibration=None):
        self.method = method
        self.scheduler = scheduler
        self.contact_model = contact_model
        self.calibration = calibration
        self.features = features
        self.grid = grid
        self.params = params
        self.max_folds = max_folds
        self.max_points = max_points
        self.n_jobs = n_jobs
        self.window = window
        self.hysteresis = hysteresis
        self.seed = seed
        self.progress = progress

    def _grid(self):
        grid = DEFAULT_GRIDS.get(self.method, {}) if self.grid is None else self.grid
        return expand_grid(grid, self.max_points) if grid else [{}]

    def fit(self, demos: dict, groups: dict | None = None, active: dict | None = None,
            a_maps: dict | None = None):
        """``demos`` {behaviour: [(A, B), ...]}; ``groups`` {behaviour: [group per trial]} (None:
        blocks of trials); ``active`` {behaviour: [(start, stop) or None per trial]} (None: all
        frames are scored); ``a_maps``: for the contact model (see the class docstring)."""
        from joblib import Parallel, delayed
        t0 = time.perf_counter()
        say = self.progress or (lambda s: None)
        beh, AB, grp, act = [], [], [], []
        for b in sorted(demos):
            for k, (A, B) in enumerate(demos[b]):
                beh.append(b)
                B = np.asarray(B, dtype=np.float64)
                if self.contact_model is not None:
                    B = own_channels(B)              # the grid scores the model alone
                AB.append((np.asarray(A, dtype=np.float64), B))
                grp.append(None if groups is None else groups[b][k])
                act.append(None if active is None else active[b][k])
        folds = cv_folds(beh, None if groups is None else grp, self.max_folds)
        points = self._grid()
        fixed = dict(self.params or {})
        data = (beh, AB, act, self.window, self.hysteresis, self.seed, self.features)
        calls = [(self.method, dict(fixed, **p), train, test) for p in points for train, test in folds]
        where = (f"n_jobs={self.n_jobs}" if self.scheduler is None else
                 f"on the Dask scheduler {self.scheduler}")
        say(f"[tune] {self.method}: {len(points)} grid points x {len(folds)} folds "
            f"({'groups' if groups is not None and len(set(grp)) >= 2 else 'blocks of trials'}), "
            + where)
        if self.scheduler is None:
            out = Parallel(n_jobs=self.n_jobs)(delayed(_score_split)(data, *c) for c in calls)
        else:
            from .cluster import connect, ordered_results
            with connect(self.scheduler) as client:
                out = list(ordered_results(client, _score_split,
                                           client.scatter(data, broadcast=True), calls))
        self.cv_results_ = []
        nf = len(folds)
        for j, p in enumerate(points):
            rs = out[j * nf:(j + 1) * nf]
            sq, n = sum(r[0] for r in rs), sum(r[1] for r in rs)
            c, f = sum(r[2] for r in rs), sum(r[3] for r in rs)
            entry = {"params": p, "rmse_cm": float(np.sqrt(sq / n)) if n else float("inf"),
                     "recognition": (c / f) if f else None}
            self.cv_results_.append(entry)
            rec = "" if entry["recognition"] is None else f", recognition {100 * entry['recognition']:.0f} %"
            say(f"[tune] {self.method} {p}: {entry['rmse_cm']:.2f} cm{rec}")
        best = min(range(len(points)), key=lambda j: (self.cv_results_[j]["rmse_cm"], j))
        self.best_params_ = dict(points[best])
        self.best_score_ = self.cv_results_[best]["rmse_cm"]
        self.n_folds_ = nf
        say(f"[tune] {self.method}: chose {self.best_params_} ({self.best_score_:.2f} cm inner CV)")
        final = make_method(self.method, dict(fixed, **self.best_params_), self.window,
                            self.hysteresis, self.seed, report=say,
                            contact_model=self.contact_model, calibration=self.calibration)
        if self.contact_model is None and self.calibration is None:
            self.method_ = final.fit(
                {b: [AB[i] for i in range(len(beh)) if beh[i] == b] for b in sorted(demos)})
        else:
            self.method_ = final.fit({b: demos[b] for b in sorted(demos)}, a_maps=a_maps,
                                     groups=groups, actives=active)
        state = self.method_._state
        self.library_ = state if hasattr(state, "online") else None
        self.seconds_ = time.perf_counter() - t0
        return self

    def run(self, B, a_map=None):
        return self.method_.run(B, a_map=a_map)

    def tuning_record(self) -> dict:
        """What a model file records under ``provenance.tuning``."""
        return {"method": self.method, "chosen": self.best_params_, "rmse_cm": self.best_score_,
                "folds": self.n_folds_, "grid": [r["params"] for r in self.cv_results_],
                "scores_cm": [r["rmse_cm"] for r in self.cv_results_]}


class TunedMethod:
    """An :class:`evaluation.Method`-like object whose ``fit(demos, groups, active)`` runs an
    :class:`InteractionModelCV` (for ``evaluate(..., factories=...)``)."""

    wants_groups = True

    def __init__(self, name, **cv_args):
        self.name = name
        self.cv_args = cv_args
        self.behaviors = []
        self.cv_ = None

    def fit(self, demos, groups=None, active=None, a_maps=None):
        self.cv_ = InteractionModelCV(self.name, **self.cv_args).fit(demos, groups, active, a_maps)
        self.behaviors = list(self.cv_.method_.behaviors)
        return self

    def run(self, B, frames_ahead=0, a_map=None):
        return self.cv_.method_.run(B, frames_ahead=frames_ahead, a_map=a_map)

    def run_contact(self, B, a_map=None):
        return self.cv_.method_.run_contact(B, a_map)

    @property
    def anticipates(self) -> bool:
        return self.cv_.method_.anticipates

    def record(self) -> dict:
        return self.cv_.tuning_record()


def tuned_factories(methods, grids=None, params=None, n_jobs=1, max_folds=3, features="positions",
                    window=10, hysteresis=2.0, seed=0, contact_model=None, scheduler=None,
                    calibration=None):
    """{method: factory(report) -> TunedMethod} for ``evaluation.evaluate(factories=...)``;
    ``grids`` {method: grid} (absent: :data:`DEFAULT_GRIDS`; a method without a grid is left
    out: it keeps its fixed values); ``scheduler``: each grid on that Dask cluster."""
    grids = grids or {}
    out = {}
    for m in methods:
        grid = grids.get(m, DEFAULT_GRIDS.get(m))
        if not grid:
            continue
        out[m] = (lambda report, m=m, grid=grid: TunedMethod(
            m, grid=grid, params=(params or {}).get(m), n_jobs=n_jobs, max_folds=max_folds,
            features=features, window=window, hysteresis=hysteresis, seed=seed, progress=report,
            contact_model=contact_model, scheduler=scheduler, calibration=calibration))
    return out

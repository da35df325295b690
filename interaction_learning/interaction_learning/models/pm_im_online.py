"""The online side of PM-IM: :class:`ForwardFilter` steps several fitted path-map HMMs of one
size at once (the stacked forward filter of :mod:`.hmm` with the partner's emissions evaluated
by one GEMV), :class:`PMIMStepper` groups a library's behaviours by state count.

Both copy what they need from the fitted HMMs once, at construction (stacked start and
transition probabilities, the partner's emission coefficients, the controlled agent's and the
partner's emission moments): stepping reads only those.
"""
from __future__ import annotations

import numpy as np

from .base import Stepper, check_frames_ahead
from .hmm import StackedFilter
from .quadratic_emission import QuadraticFormEmission, full_covariance_emission

__all__ = ["ForwardFilter", "PMIMStepper", "posterior_response", "RESPONSES"]

RESPONSES = ("mean", "map", "map_interp")


def posterior_response(post: np.ndarray, response: str, means: np.ndarray, second: np.ndarray):
    """The controlled agent's response (T, Da) and per-joint variance (T, Da) from state
    posteriors ``post`` (T, N) by rule ``response``: "mean" (posterior mean), "map" (the most
    likely state) or "map_interp" (the two most likely states weighted by their posterior);
    ``means`` (N, Da) and second moments ``second`` (N, Da) of the states' emissions."""
    post = np.atleast_2d(post)
    if response == "map":
        w = np.zeros_like(post)
        w[np.arange(len(post)), np.argmax(post, axis=1)] = 1.0
    elif response == "map_interp":
        top2 = np.argsort(post, axis=1)[:, -2:]
        w = np.zeros_like(post)
        rows = np.arange(len(post))[:, None]
        w[rows, top2] = post[rows, top2]
        w /= w.sum(axis=1, keepdims=True)
    elif response == "mean":
        w = post
    else:
        raise ValueError(f"response must be one of {RESPONSES}, got {response!r}")
    mean = w @ means
    second = w @ second
    return mean, np.maximum(second - mean ** 2, 0.0)


class ForwardFilter(StackedFilter):
    """Online forward filtering of several PathMapHMMs at once (one behaviour each).

    All behaviours must share the number of states and the agents' dimensions. One ``step(b)``
    evaluates every state's p_B(b | s) of every behaviour with a single matrix-vector product,
    then one O(N^2) forward update per behaviour, batched. The product runs in
    ``emission_dtype`` (float32 by default: half the bytes of the memory-bound product; the
    constants, the forward recursion and everything after it stay float64) and, for full
    covariances, in the smaller of two exact forms: the quadratic form of each precision
    (:class:`QuadraticFormEmission`, expanded around the mean state) or the precision as the
    floor minus a low-rank correction (:class:`LowRankEmission`: states that own few frames,
    the paper's 55-70 states on ~120 frames, have scatters of rank 2-8). ``emission_rank_tol``
    is the relative weight below which the low-rank form drops an eigen-direction (default
    1e-8: at most 1e-8 times the floor's Mahalanobis term, 1e-6 nat on the sample bags, below
    float32's rounding); ``None`` always uses the quadratic form. Preallocated: no per-frame
    allocation beyond small temporaries.
    """

    def __init__(self, models, emission_dtype=np.float32, emission_rank_tol=1e-8):
        models = list(models)
        if not models:
            raise ValueError("ForwardFilter needs at least one model")
        N = models[0].n_states
        db = models[0].n_features_b_
        ctype = models[0].covariance_type
        for m in models:
            if not hasattr(m, "transmat_"):
                raise RuntimeError("this PathMapHMM is not fitted yet: call fit() first")
            if (m.n_states, m.n_features_b_, m.covariance_type) != (N, db, ctype):
                raise ValueError("all behaviours in one ForwardFilter need the same n_states, "
                                 "opponent dimension and covariance type")
        self.models = models
        H = len(models)
        self.n_behaviors, self.n_states = H, N
        em = [m.emission_b_ for m in models]
        means = np.concatenate([e.means for e in em])
        precisions = np.concatenate([e.precisions for e in em])
        log_norm = np.concatenate([e.log_norm for e in em])
        if ctype == "full":
            self.emission = full_covariance_emission(
                means, np.concatenate([m.covars_b_ for m in models]), precisions, log_norm,
                dtype=emission_dtype, rank_tol=emission_rank_tol)
        else:
            self.emission = QuadraticFormEmission(means, precisions, log_norm, dtype=emission_dtype)
        super().__init__(np.stack([m.startprob_ for m in models]),       # (H, N)
                         np.stack([m.transmat_ for m in models]))        # (H, N, N)
        # Posterior-mean response: E[a] = alpha mu, E[a^2] = alpha (var + mu^2), per behaviour.
        self._mean_a = np.stack([m.means_a_ for m in models])                       # (H, N, Da)
        self._second_a = np.stack([m.emission_a_.variances + m.means_a_ ** 2 for m in models])
        self._rules = [m.response for m in models]        # each HMM's default response rule
        # The partner's emission moments for its forecast.
        self._mean_b = np.stack([m.means_b_ for m in models])                       # (H, N, Db)
        self._second_b = np.stack([m.emission_b_.variances + m.means_b_ ** 2 for m in models])
        # Both emissions answer in one reused buffer, ``_out``: its (H, N) view made once.
        self._log_b = self.emission._out.reshape(H, N)

    @property
    def bytes_per_step(self) -> int:
        """Bytes one step and one behaviour's response stream: the emission coefficients, the
        transition matrices and the response moments (what bounds the step from below)."""
        return int(self.emission.bytes_per_frame + self._trans.nbytes + self._mean_a[0].nbytes
                   + self._second_a[0].nbytes)

    def emission_log_prob(self, b: np.ndarray) -> np.ndarray:
        """log p_B(b | s) for every behaviour and state, (H, N) (a view of a reused buffer)."""
        return self.emission(b).reshape(self.n_behaviors, self.n_states)

    def step(self, b: np.ndarray) -> np.ndarray:
        """Absorb one opponent frame; returns log p(b_t | b_<t) per behaviour (H,), in a buffer
        the next step overwrites (``last_log_increment``)."""
        self.emission(b)
        return self.update(self._log_b)

    def response(self, h: int, response: str | None = None, frames_ahead: int = 0):
        """Response of behaviour h from its filtered posterior propagated ``frames_ahead`` steps
        (0: the current posterior): (mean (Da,), var (Da,))."""
        w = self.posterior_ahead(h, frames_ahead)
        rule = response or self._rules[h]
        if rule == "mean":
            mean = w @ self._mean_a[h]
            var = w @ self._second_a[h]
            var -= mean * mean
            return mean, np.maximum(var, 0.0, out=var)
        mean, var = posterior_response(w[None], rule, self._mean_a[h], self._second_a[h])
        return mean[0], var[0]

    def forecast(self, h: int, steps: int):
        """The partner's predicted frames 1..steps ahead of behaviour h: the posterior
        propagated step by step, then the mixture of the states' partner emissions (means
        (steps, Db), per-dimension variances (steps, Db), law of total variance)."""
        return super().forecast(h, steps, self._mean_b[h], self._second_b[h])


class PMIMStepper(Stepper):
    """Online PM-IM over all behaviours: batched forward filters (one :class:`ForwardFilter`
    per group of behaviours with the same state count); ``step`` returns the per-frame
    predictive log-likelihoods ``log p(b_t | b_<t, h)``."""

    RUNTIME_ATTRS = {"response": "response_rule"}

    def __init__(self, behaviors, estimators, response: str):
        self.behaviors = list(behaviors)
        self.response_rule = response
        groups = {}
        for h, m in enumerate(estimators):
            groups.setdefault(m.n_states, []).append(h)
        self._filters = [(np.array(idx), ForwardFilter([estimators[h] for h in idx]))
                         for idx in groups.values()]
        self._where = {int(h): (g, j) for g, (idx, _) in enumerate(self._filters)
                       for j, h in enumerate(idx)}
        self._inc = np.empty(len(estimators))

    def reset(self) -> None:
        for _, f in self._filters:
            f.reset()

    def step(self, b: np.ndarray) -> np.ndarray:
        for idx, f in self._filters:
            self._inc[idx] = f.step(b)
        return self._inc

    def response(self, h: int, frames_ahead: int = 0):
        g, j = self._where[h]
        return self._filters[g][1].response(j, self.response_rule, check_frames_ahead(frames_ahead))

    def forecast(self, h: int, steps: int):
        g, j = self._where[h]
        return self._filters[g][1].forecast(j, check_frames_ahead(steps))

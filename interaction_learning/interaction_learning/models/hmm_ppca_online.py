"""The online side of HMM-PPCA-IM: the frozen view of a fitted model that inference reads
(:class:`HMMPPCAOnline`, built once, read-only arrays), the offline run over a trial and the
per-frame :class:`HMMPPCAStepper`.

Per frame: the partner features b* in raw units are standardised (``b* inv - shift``); every
state's marginal ``b* | s ~ N(mu_b, W_b W_b^T + sigma^2 I)`` is evaluated by Woodbury / low rank
(one stacked GEMV for all states of all behaviours, O(q D_b) per state), the block forward
filter (:class:`~.hmm.BlockFilter`) updates each behaviour's posterior, and a behaviour's
response mixes its states' answers with the (smoothed) posterior weights.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .base import Stepper, check_frames_ahead
from .hmm import BlockFilter, TransitionPowers, forecast_moments
from .numerics import LOG_2PI

__all__ = ["partner_features", "HMMPPCAOnline", "HMMPPCAStepper", "smoothed"]


def partner_features(B: np.ndarray, lag: int, n_lags: int = 1) -> np.ndarray:
    """``b*_t = [b_t, b_t - b_{t-lag}, ..., b_t - b_{t-n_lags lag}]`` (primed: frames before
    the first repeat it); ``lag`` or ``n_lags`` 0 = B alone."""
    if lag == 0 or n_lags == 0:
        return B
    span = lag * n_lags
    P = np.concatenate([np.repeat(B[:1], span, axis=0), B], axis=0)
    T = len(B)
    return np.concatenate([B] + [B - P[span - k * lag: span - k * lag + T]
                                 for k in range(1, n_lags + 1)], axis=1)


def smoothed(post, lam):
    """The response's state weights: the filtered posteriors (T, S) smoothed over frames,
    ``w_t = lam w_{t-1} + (1 - lam) alpha_t`` (the first frame's weights are its posterior)."""
    lam = float(lam)
    if lam == 0.0:
        return post
    w = np.empty_like(post)
    w[0] = post[0]
    for t in range(1, len(post)):
        w[t] = lam * w[t - 1] + (1.0 - lam) * post[t]
    return w


@dataclass(frozen=True)
class HMMPPCAOnline:
    """What inference reads of a fitted HMM-PPCA-IM, computed once (:meth:`from_model`).

    The partner's marginal per state works on raw b*: the standardised
    ``d = b* inv_scale_b - shift_b - mu_b``; ``y_s = P_s d`` the latent (``P`` = M^-1 W_b^T
    stacked (S q, Db*)). Responses in data units: per state ``resp_mu + resp_Wa y`` (the PPCA
    conditional; zero coupling for ``state_mean``) or ``lin_K b* + lin_c`` (``linear``), with
    per-state variances ``resp_var``; ``fc_mean``/``fc_second``: the partner's moments per
    state for the forecast."""

    behaviors: tuple
    n_features_a: int
    n_features_b: int
    velocity_lag: int
    n_lags: int
    response_model: str
    n_states: np.ndarray
    starts: np.ndarray
    startprob: np.ndarray
    transmat: np.ndarray
    inv_scale_b: np.ndarray
    shift_b: np.ndarray
    P: np.ndarray
    P_mu: np.ndarray
    M: np.ndarray
    mu_b: np.ndarray
    mu_b_sq: np.ndarray
    s2: np.ndarray
    const: np.ndarray
    q: int
    resp_mu: np.ndarray
    resp_Wa: np.ndarray
    resp_var: np.ndarray
    lin_K: np.ndarray | None
    lin_c: np.ndarray | None
    fc_mean: np.ndarray
    fc_second: np.ndarray

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.view()
                v.flags.writeable = False
                object.__setattr__(self, f.name, v)

    @classmethod
    def from_model(cls, m) -> "HMMPPCAOnline":
        """The view of a fitted HMMPPCAIM ``m`` (its fitted arrays, ending in ``_``)."""
        da, db = m.n_features_a_, m.n_features_b_
        S, D, q = m.components_.shape
        Wb = m.components_[:, da:, :]                   # (S, Db*, q)
        Wa = m.components_[:, :da, :]
        s2 = m.noise_variance_
        Db = D - da
        M = np.einsum("sdq,sdr->sqr", Wb, Wb) + s2[:, None, None] * np.eye(q)
        Minv = np.linalg.inv(M)
        P = np.einsum("sqr,sdr->sqd", Minv, Wb)              # M^-1 W_b^T  (S, q, Db*)
        logdet = (Db - q) * np.log(s2) + np.linalg.slogdet(M)[1]
        mu_b = m.means_[:, da:]
        inv_scale_b = 1.0 / m.scale_[da:]
        shift_b = m.offset_[da:] * inv_scale_b
        # response: per state mean = mu_a + Wa y ; var = s2 + s2 diag(Wa Minv Wa^T) (std units)
        sa = m.scale_[:da]
        resp_Wa = Wa * sa[None, :, None]                 # (S, da, q) data units
        resp_mu = m.means_[:, :da] * sa + m.offset_[:da]
        resp_var = (s2[:, None] + s2[:, None] * np.einsum("saq,sqr,sar->sa", Wa, Minv, Wa)) * sa ** 2
        lin_K = lin_c = None
        if m.response_model == "state_mean":
            # no coupling: each state's mean of a, with its marginal variance
            resp_Wa = np.zeros_like(resp_Wa)
            resp_var = (s2[:, None] + np.einsum("saq,saq->sa", Wa, Wa)) * sa ** 2
        if m.response_model == "linear":
            K = m.linear_coef_                              # (S, da, Db*+1) std units
            # a_raw = sa * (K_b (b* inv - shift) + c) + off_a
            lin_K = K[:, :, :-1] * inv_scale_b[None, None, :] * sa[None, :, None]
            lin_c = (K[:, :, -1] - np.einsum("sad,d->sa", K[:, :, :-1], shift_b)) * sa + m.offset_[:da]
            resp_var = m.linear_var_ * sa ** 2
        cols = slice(da, da + db)
        sc, off = m.scale_[cols], m.offset_[cols]
        fc_mean = m.means_[:, cols] * sc + off
        Wp = m.components_[:, cols, :]
        fc_second = (np.einsum("sdq,sdq->sd", Wp, Wp) + s2[:, None]) * sc ** 2 + fc_mean ** 2
        lag = int(m.velocity_lag)
        return cls(behaviors=tuple(m.behaviors_), n_features_a=int(da), n_features_b=int(db),
                   velocity_lag=lag, n_lags=int(m.n_lags), response_model=m.response_model,
                   n_states=m.n_states_, starts=np.r_[0, np.cumsum(m.n_states_)[:-1]],
                   startprob=m.startprob_, transmat=m.transmat_, inv_scale_b=inv_scale_b,
                   shift_b=shift_b, P=np.ascontiguousarray(P.reshape(S * q, Db)),
                   P_mu=np.einsum("sqd,sd->sq", P, mu_b).reshape(S * q), M=M,
                   mu_b=np.ascontiguousarray(mu_b), mu_b_sq=np.einsum("sd,sd->s", mu_b, mu_b),
                   s2=s2, const=-0.5 * (Db * LOG_2PI + logdet), q=q, resp_mu=resp_mu,
                   resp_Wa=resp_Wa, resp_var=resp_var, lin_K=lin_K, lin_c=lin_c,
                   fc_mean=fc_mean, fc_second=fc_second)

    def block(self, h: int) -> slice:
        """Behaviour h's states."""
        return slice(self.starts[h], self.starts[h] + self.n_states[h])

    def features(self, B) -> np.ndarray:
        """Partner features b* of a trial B (T, Db) (primed, as online)."""
        return partner_features(np.asarray(B, dtype=np.float64), self.velocity_lag, self.n_lags)

    def emissions(self, X):
        """log p(b*_t | s) for rows of *standardised* b* X (T, Db*) -> (T, S); also latents."""
        S, q = len(self.s2), self.q
        Y = (X @ self.P.T - self.P_mu).reshape(len(X), S, q)
        U = np.einsum("sqr,tsr->tsq", self.M, Y)
        sq = np.einsum("td,td->t", X, X)[:, None] - 2.0 * X @ self.mu_b.T + self.mu_b_sq
        quad = (sq - np.einsum("tsq,tsq->ts", U, Y)) / self.s2
        return self.const - 0.5 * quad, Y

    def responses(self, post, Y, X):
        """Posterior-weighted means and variances over states for each behaviour.
        post (T, S) filtered state posteriors (each behaviour's block sums to 1)."""
        if self.response_model == "linear":
            Xr = X / self.inv_scale_b + self.shift_b / self.inv_scale_b
            m = np.einsum("sad,td->tsa", self.lin_K, Xr) + self.lin_c
        else:
            m = self.resp_mu + np.einsum("saq,tsq->tsa", self.resp_Wa, Y)    # (T, S, da)
        H, T = len(self.behaviors), len(post)
        means = np.empty((T, H, m.shape[2]))
        vars_ = np.empty((T, H, m.shape[2]))
        for h in range(H):
            sl = self.block(h)
            w = post[:, sl, None]
            mh = np.sum(w * m[:, sl], axis=1)
            second = np.sum(w * (self.resp_var[sl] + m[:, sl] ** 2), axis=1)
            means[:, h] = mh
            vars_[:, h] = np.maximum(second - mh ** 2, 0.0)
        return means, vars_

    def predict(self, B, response_smoothing):
        """Offline run over one partner trial B (T, Db), the same maths as the stepper
        (see :meth:`HMMPPCAIM.predict`)."""
        B = np.asarray(B, dtype=np.float64)
        if B.ndim != 2 or B.shape[1] != self.n_features_b:
            raise ValueError(f"B must be (T, {self.n_features_b}), got {B.shape}")
        X = self.features(B) * self.inv_scale_b - self.shift_b
        L, Y = self.emissions(X)
        T = len(X)
        post = np.empty_like(L)
        lls = np.empty((T, len(self.behaviors)))
        f = BlockFilter(self.startprob, self.transmat, self.starts)
        for t in range(T):
            lls[t] = f.update(L[t])
            post[t] = f.alpha
        means, vars_ = self.responses(smoothed(post, response_smoothing), Y, X)
        return {"log_likelihoods": lls, "mean": means, "variance": vars_, "posterior": post}


class HMMPPCAStepper(Stepper):
    """Online filter of HMM-PPCA-IM over a frozen :class:`HMMPPCAOnline`: ``step(b)`` -> (H,)
    log p(b*_t | b*_<t, h); ``response(h)`` -> (mean (Da,), variance (Da,)) after the last
    step."""

    RUNTIME_ATTRS = {"response_smoothing": "_smoothing"}

    def __init__(self, view: HMMPPCAOnline, response_smoothing: float):
        self.view = view
        self.behaviors = list(view.behaviors)
        self.lag = view.velocity_lag
        self.n_lags = view.n_lags if self.lag > 0 else 0
        self.db = view.n_features_b
        self._span = max(self.lag * self.n_lags, 1)
        self._hist = np.zeros((self._span, self.db))          # ring of the last span frames
        self._pos = 0                                         # slot of the oldest frame
        self._x = np.zeros(view.inv_scale_b.shape[0])
        self._filter = BlockFilter(view.startprob, view.transmat, view.starts)
        self._powers = [None] * len(self.behaviors)            # per behaviour, on first use
        self._smoothing = float(response_smoothing)
        self._Y = None
        self.reset()

    def reset(self) -> None:
        self._count = 0
        self._pos = 0
        self._filter.reset()
        self._Y = None
        self._w = None                                        # the response's state weights

    def step(self, b: np.ndarray) -> np.ndarray:
        b = np.asarray(b, dtype=np.float64)
        if b.shape != (self.db,):
            raise ValueError(f"frame must have {self.db} features, got shape {b.shape}")
        if not np.all(np.isfinite(b)):
            raise ValueError("frame contains NaN or inf")
        db, v = self.db, self.view
        x = self._x
        x[:db] = b
        if self.n_lags > 0:
            if self._count == 0:
                self._hist[:] = b
            span, pos = self._span, self._pos
            for k in range(1, self.n_lags + 1):          # b_{t-k lag} sits k lag slots back
                x[k * db:(k + 1) * db] = b - self._hist[(pos - k * self.lag) % span]
            self._hist[pos] = b
            self._pos = (pos + 1) % span
        self._count += 1
        x *= v.inv_scale_b
        x -= v.shift_b
        L, self._Y = v.emissions(x[None, :])
        ll = self._filter.update(L[0]).copy()
        alpha = self._filter.alpha
        lam = self._smoothing
        if self._w is None or lam == 0.0:
            self._w = alpha.copy()
        else:
            self._w *= lam
            self._w += (1.0 - lam) * alpha
        return ll

    def _powers_of(self, h: int) -> TransitionPowers:
        p = self._powers[h]
        if p is None:
            sl = self.view.block(h)
            p = self._powers[h] = TransitionPowers(self.view.transmat[sl, sl])
        return p

    def forecast(self, h: int, steps: int):
        """The partner's frames 1..steps ahead under behaviour h: the filtered posterior of h's
        block propagated step by step, the states' partner means and variances (the first Db
        columns of each state's PPCA, in data units) mixed (law of total variance)."""
        if self._Y is None:
            raise RuntimeError("forecast() before the first step()")
        steps = check_frames_ahead(steps)
        v = self.view
        sl = v.block(h)
        return forecast_moments(self._filter.alpha[sl], v.transmat[sl, sl], steps,
                                v.fc_mean[sl], v.fc_second[sl])

    def response(self, h: int, frames_ahead: int = 0):
        if self._Y is None:
            raise RuntimeError("response() before the first step()")
        v = self.view
        sl = v.block(h)
        w = self._w[sl]
        k = check_frames_ahead(frames_ahead)
        if k:
            w = w @ self._powers_of(h).power(k)
        if v.response_model == "linear":
            xr = (self._x + v.shift_b) / v.inv_scale_b     # the last frame's raw b*
            ms = v.lin_K[sl] @ xr + v.lin_c[sl]
        else:
            ms = v.resp_mu[sl] + np.einsum("saq,sq->sa", v.resp_Wa[sl], self._Y[0, sl])
        mean = w @ ms
        var = np.maximum(w @ (v.resp_var[sl] + ms ** 2) - mean ** 2, 0.0)
        return mean, var

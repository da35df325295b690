"""The hidden-Markov-model layer shared by PM-IM and HMM-PPCA-IM (in the spirit of hmmlearn's
``base``): forward, backward, the E-step (state posteriors and expected counts), the EM loop and
the online forward filters, written once; an algorithm plugs in its emissions as per-frame,
per-state log-likelihoods (PM-IM: the path map's per-agent Gaussians; HMM-PPCA-IM: each state's
PPCA) and its own M-step.

Two implementations of the offline passes, as hmmlearn offers: ``*_scaling`` (one sequence at a
time, per-frame normalisers with the emissions shifted by their per-frame maximum, a step that
still underflows redone in log space; PM-IM) and ``*_log`` (all sequences at once, padded to the
longest, in log space; HMM-PPCA-IM). Two online filters: :class:`StackedFilter` for H HMMs of
the same size stacked (H, N) (PM-IM's batched filters) and :class:`BlockFilter` for HMMs of
any sizes side by side in one block-diagonal transition matrix (HMM-PPCA-IM).
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.special import logsumexp

__all__ = ["forward_scaling", "backward_scaling", "e_step_scaling", "e_step_log", "viterbi", "run_em",
           "StackedFilter", "BlockFilter", "TransitionPowers", "propagate", "forecast_moments",
           "counts_from_responsibilities"]


# -- offline passes, scaling implementation (one sequence) ---------------------------------------
def forward_scaling(log_b, startprob, transmat, log_start, log_trans):
    """Scaled forward pass over one sequence of emission log-likelihoods ``log_b`` (T, N):
    (alpha (T, N) normalised per frame, log c (T,) per-frame log p(x_t | x_<t), the shifted
    emissions exp(log_b - m) (T, N), their shifts m (T,))."""
    T, N = log_b.shape
    m = log_b.max(axis=1)
    emis = np.exp(log_b - m[:, None])
    alpha = np.empty((T, N))
    logc = np.empty(T)
    a = startprob * emis[0]
    for t in range(T):
        if t > 0:
            a = (alpha[t - 1] @ transmat) * emis[t]
        c = a.sum()
        if not (c > 1e-300 and np.isfinite(c)):
            # Underflow: redo this step in log space.
            prev = log_start if t == 0 else logsumexp(
                np.log(np.maximum(alpha[t - 1], 1e-320))[:, None] + log_trans, axis=0)
            la = prev + log_b[t] - m[t]
            c_log = logsumexp(la)
            a = np.exp(la - c_log)
            alpha[t] = a
            logc[t] = c_log + m[t]
            continue
        alpha[t] = a / c
        logc[t] = np.log(c) + m[t]
    return alpha, logc, emis, m


def backward_scaling(emis, logc, m, transmat):
    """Backward pass with the forward pass's scaling constants:
    ``beta_t = A (emis_{t+1} beta_{t+1}) / c_{t+1}``; returns (beta (T, N), c (T,)), c the
    per-step normalisers in max-shifted units."""
    L, N = emis.shape
    c = np.maximum(np.exp(logc - m), 1e-300)
    beta = np.empty((L, N))
    beta[-1] = 1.0
    for t in range(L - 2, -1, -1):
        beta[t] = transmat @ (emis[t + 1] * beta[t + 1]) / c[t + 1]
    return beta, c


def e_step_scaling(log_b, lengths, startprob, transmat, log_start, log_trans):
    """Forward-backward over the sequences of ``lengths`` concatenated in ``log_b`` (sum T, N):
    (total log-likelihood, responsibilities (sum T, N), start counts (N,), transition counts
    (N, N))."""
    T, N = log_b.shape
    W = np.empty((T, N))
    start_counts = np.zeros(N)
    trans_counts = np.zeros((N, N))
    total = 0.0
    pos = 0
    for L in lengths:
        alpha, logc, emis, m = forward_scaling(log_b[pos:pos + L], startprob, transmat,
                                               log_start, log_trans)
        total += logc.sum()
        beta, c = backward_scaling(emis, logc, m, transmat)
        gamma = alpha * beta
        gamma /= gamma.sum(axis=1, keepdims=True)
        W[pos:pos + L] = gamma
        start_counts += gamma[0]
        if L > 1:
            # xi summed over t: alpha_t^T (emis_{t+1} beta_{t+1} / c_{t+1}) * A
            right = emis[1:] * beta[1:] / c[1:, None]
            trans_counts += (alpha[:-1].T @ right) * transmat
        pos += L
    return total, W, start_counts, trans_counts


# -- offline passes, log implementation (all sequences at once) ----------------------------------
def e_step_log(log_b, lengths, log_start, log_trans):
    """Forward-backward in log space for all sequences at once (padded to the longest):
    ``log_b`` (sum T, N) the sequences concatenated; returns (total log-likelihood,
    responsibilities (sum T, N), start counts (N,), transition counts (N, N))."""
    lengths = np.asarray(lengths)
    K, Tm, n = len(lengths), int(lengths.max()), log_b.shape[1]
    L = np.zeros((K, Tm, n))
    valid = np.arange(Tm)[None, :] < lengths[:, None]           # (K, Tm)
    L[valid] = log_b
    la = np.empty((K, Tm, n))
    la[:, 0] = log_start + L[:, 0]
    for t in range(1, Tm):
        nxt = L[:, t] + logsumexp(la[:, t - 1, :, None] + log_trans[None], axis=1)
        la[:, t] = np.where(valid[:, t, None], nxt, la[:, t - 1])
    lb = np.zeros((K, Tm, n))
    for t in range(Tm - 2, -1, -1):
        nxt = logsumexp(log_trans[None] + (L[:, t + 1] + lb[:, t + 1])[:, None, :], axis=2)
        lb[:, t] = np.where(valid[:, t + 1, None], nxt, 0.0)
    last = la[np.arange(K), lengths - 1]
    ll = logsumexp(last, axis=1)                                 # (K,)
    G = np.exp(la + lb - ll[:, None, None])
    G /= G.sum(axis=2, keepdims=True)
    trans = np.zeros((n, n))
    if Tm > 1:
        x = (la[:, :-1, :, None] + log_trans[None, None] + (L[:, 1:] + lb[:, 1:])[:, :, None, :]
             - ll[:, None, None, None])
        x = np.where(valid[:, 1:, None, None], x, -np.inf)
        trans = np.exp(x).sum(axis=(0, 1))
    return float(ll.sum()), G[valid], G[:, 0].sum(axis=0), trans


def counts_from_responsibilities(G, lengths):
    """Start and transition counts (N,), (N, N) of hard or soft initial responsibilities G
    (sum T, N) of the sequences of ``lengths`` (``g_t^T g_{t+1}`` summed)."""
    n = G.shape[1]
    starts = np.zeros(n)
    trans = np.zeros((n, n))
    off = 0
    for L in lengths:
        g = G[off: off + L]
        starts += g[0]
        trans += g[:-1].T @ g[1:]
        off += L
    return starts, trans


def viterbi(log_b, log_start, log_trans):
    """The most likely state path (T,) of one sequence of emission log-likelihoods ``log_b``
    (T, N), and its log-probability."""
    T, N = log_b.shape
    delta = log_start + log_b[0]
    back = np.empty((T, N), dtype=np.int64)
    for t in range(1, T):
        cand = delta[:, None] + log_trans
        back[t] = np.argmax(cand, axis=0)
        delta = cand[back[t], np.arange(N)] + log_b[t]
    path = np.empty(T, dtype=np.int64)
    path[-1] = int(np.argmax(delta))
    for t in range(T - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path, float(delta.max())


# -- the EM loop ---------------------------------------------------------------------------------
def run_em(e_step, m_step, n_iter, tol, frames=1.0, snapshot=None, restore=None, report=None,
           name="Baum-Welch", objective="objective"):
    """Expectation-maximisation: ``e_step() -> (objective, statistics)`` of the current
    parameters, ``m_step(statistics)`` updates them. Converged when the objective gains less
    than ``tol`` per frame (``frames``) and not less than zero; with ``snapshot``/``restore``
    (get and set the parameters) the loop checks monotonicity: a drop beyond round-off
    (1e-10 relative) restores the previous parameters with a warning and stops, a smaller drop
    counts as converged. ``report(iteration, objective, statistics)`` after every E-step.
    Returns (objective per iteration, converged, the last E-step's statistics)."""
    history, converged, previous, stats = [], False, None, None
    for it in range(int(n_iter)):
        obj, stats = e_step()
        if report is not None:
            report(it, obj, stats)
        if history:
            gain = (obj - history[-1]) / frames
            roundoff = 0.0
            if restore is not None:
                roundoff = 1e-10 * max(1.0, abs(obj)) / frames
                if gain < -roundoff:
                    # Cannot happen with exact M-steps: keep the better model and say so.
                    warnings.warn(f"{name}: {objective} went down by {-gain * frames:.3g} at "
                                  f"iteration {it + 1}; keeping the previous parameters",
                                  RuntimeWarning, stacklevel=3)
                    restore(previous)
                    break
            if -roundoff <= gain < tol:
                history.append(obj)
                converged = True
                break
        history.append(obj)
        if snapshot is not None:
            previous = snapshot()
        m_step(stats)
    return np.asarray(history), converged, stats


# -- online filters ------------------------------------------------------------------------------
class TransitionPowers:
    """Powers A^k of a transition matrix (or a stack of them, (..., N, N)), computed once per k
    and kept: propagating a filtered posterior k steps ahead is then one vector-matrix product
    per frame (``propagate``), whatever k is."""

    def __init__(self, transmat: np.ndarray):
        self.transmat = np.asarray(transmat, dtype=np.float64)
        self._powers = {}

    def power(self, k: int) -> np.ndarray:
        P = self._powers.get(k)
        if P is None:
            P = self._powers[k] = np.linalg.matrix_power(self.transmat, k)
        return P

    def propagate(self, alpha: np.ndarray, k: int) -> np.ndarray:
        """alpha A^k (alpha (..., N) against A (..., N, N))."""
        return alpha if k == 0 else (alpha[..., None, :] @ self.power(k))[..., 0, :]


def propagate(alpha, transmat, steps):
    """The state distributions 1..steps frames ahead of ``alpha`` (N,): (steps, N)."""
    W = np.empty((steps, len(alpha)))
    w = alpha
    for i in range(steps):
        w = W[i] = w @ transmat
    return W


def forecast_moments(alpha, transmat, steps, means, second):
    """Mean and per-dimension variance (steps, D) of the mixture of the states' emissions
    (``means`` (N, D), second moments ``second`` (N, D)) 1..steps frames ahead of ``alpha``
    (law of total variance)."""
    W = propagate(alpha, transmat, steps)
    mean = W @ means
    var = W @ second - mean * mean
    return mean, np.maximum(var, 0.0, out=var)


class StackedFilter:
    """Forward filtering of H HMMs of N states each, stacked: ``startprob`` (H, N), ``transmat``
    (H, N, N). ``update(log_b)`` absorbs one frame's emission log-likelihoods (H, N) and
    returns log p(x_t | x_<t) per HMM (H,) in a buffer the next update overwrites; scaled, with
    the log-space fallback for an HMM whose step underflows. Preallocated: no per-frame
    allocation beyond small temporaries."""

    def __init__(self, startprob, transmat):
        self._start = np.asarray(startprob, dtype=np.float64)
        self._trans = np.asarray(transmat, dtype=np.float64)
        H, N = self._start.shape
        with np.errstate(divide="ignore"):
            self._log_start = np.log(self._start)
            self._log_trans = np.log(self._trans)
        self._powers = TransitionPowers(self._trans)
        self.alpha = np.empty((H, N))
        self._pred = np.empty((H, 1, N))
        self._emis = np.empty((H, N))
        self._max = np.empty((H, 1))
        self._c = np.empty(H)
        self.last_log_increment = np.zeros(H)
        # Views made once (a slice per step costs as much as a small ufunc).
        self._alpha_row, self._pred_row = self.alpha[:, None, :], self._pred[:, 0, :]
        self._max_col, self._c_col = self._max[:, 0], self._c[:, None]
        self.t = 0

    def reset(self) -> None:
        self.t = 0

    def update(self, log_b: np.ndarray) -> np.ndarray:
        m, emis, c, a = self._max, self._emis, self._c, self._pred_row
        np.max(log_b, axis=1, keepdims=True, out=m)
        np.subtract(log_b, m, out=emis)
        np.exp(emis, out=emis)
        if self.t == 0:
            a[:] = self._start
        else:
            np.matmul(self._alpha_row, self._trans, out=self._pred)
        a *= emis
        np.sum(a, axis=1, out=c)
        inc = self.last_log_increment
        if c.min() > 1e-300:
            np.log(c, out=inc)
            inc += self._max_col
        else:  # underflow (or NaN): this step in log space for those HMMs
            bad = ~(c > 1e-300)
            np.log(np.maximum(c, 1e-300), out=inc)
            inc += self._max_col
            for h in np.flatnonzero(bad):
                prev = self._log_start[h] if self.t == 0 else logsumexp(
                    np.log(np.maximum(self.alpha[h], 1e-320))[:, None] + self._log_trans[h], axis=0)
                la = prev + log_b[h]
                inc[h] = logsumexp(la)
                a[h] = np.exp(la - inc[h])
                c[h] = 1.0
        np.divide(a, self._c_col, out=self.alpha)
        self.t += 1
        return inc

    def posterior_ahead(self, h: int, frames_ahead: int = 0) -> np.ndarray:
        """HMM h's filtered posterior propagated ``frames_ahead`` steps through its transitions,
        alpha_t A^k (N,): the state distribution k frames ahead given the frames so far. k = 0
        is the filtered posterior itself (the same array, no copy)."""
        w = self.alpha[h]
        return w if frames_ahead == 0 else w @ self._powers.power(frames_ahead)[h]

    def forecast(self, h: int, steps: int, means, second):
        """HMM h's emission mixture 1..steps frames ahead (:func:`forecast_moments`)."""
        return forecast_moments(self.alpha[h], self._trans[h], steps, means, second)


class BlockFilter:
    """Forward filter over several HMMs' states side by side (S states in all): ``transmat``
    (S, S) block-diagonal, ``startprob`` (S,) summing to 1 per block, ``starts`` the first state
    of each block. ``update(L)`` absorbs per-state emission log-likelihoods (S,) and returns
    (H,) log p(x_t | x_<t) per HMM (a reused buffer); a block whose scaled mass underflows is
    redone in log space (restarted from its start distribution if no reachable state explains
    the frame)."""

    def __init__(self, startprob, transmat, starts):
        self.A = transmat
        self.AT = np.ascontiguousarray(transmat.T)
        self.pi = startprob
        self.starts = np.asarray(starts)
        self.H = len(self.starts)
        sizes = np.diff(np.r_[self.starts, len(startprob)])
        self.block = np.repeat(np.arange(self.H), sizes)
        self.alpha = np.zeros_like(self.pi)
        self.first = True
        self._ll = np.empty(self.H)

    def reset(self):
        self.first = True

    def update(self, L):
        prior = self.pi if self.first else self.AT @ self.alpha
        m = np.maximum.reduceat(L, self.starts)
        e = np.exp(L - m[self.block])
        p = prior * e
        c = np.add.reduceat(p, self.starts)
        ok = c > 1e-250
        if not ok.all():                     # underflow in a block: redo it in log space
            return self._log_space(L, prior)
        self.alpha = p / c[self.block]
        self.first = False
        np.log(c, out=self._ll)
        self._ll += m
        return self._ll

    def _log_space(self, L, prior):
        with np.errstate(divide="ignore"):
            lp = np.log(prior) + L
        alpha = np.empty_like(lp)
        out = np.empty(self.H)
        for h in range(self.H):
            sl = slice(self.starts[h], self.starts[h + 1] if h + 1 < self.H else len(L))
            mx = np.max(lp[sl])
            if not np.isfinite(mx):          # no reachable state explains it: restart the block
                lp[sl] = np.log(self.pi[sl] + 1e-300) + L[sl]
                mx = np.max(lp[sl])
            s = np.sum(np.exp(lp[sl] - mx))
            out[h] = mx + np.log(s)
            alpha[sl] = np.exp(lp[sl] - out[h])
        self.alpha = alpha
        self.first = False
        self._ll[:] = out
        return self._ll

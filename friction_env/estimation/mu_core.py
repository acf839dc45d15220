"""Compiled Bayesian multiple-hypothesis friction identification (report eqs. 4-7).

Normalised force vector (eq. 4): F = [Fx_fl/Fz_fl, Fx_fr/Fz_fr, Fx_rl/Fz_rl, Fx_rr/Fz_rr,
Fy_f/(Fz_fl + Fz_fr), Fy_r/(Fz_rl + Fz_rr)]; the tyre model T evaluated at the EKF's slips,
slip angles, speeds and normal-force estimates gives the same vector for each hypothesis.
Gaussian likelihood with weight matrix P (eq. 5; diagonal here, as in the report), Bayes'
rule (eq. 6) with a floor eps on every probability, weighted mean (eq. 7) and the posterior
standard deviation. The Gaussian normalising constant is the same for every hypothesis and
cancels in eq. 6; the update is done in log space for range safety.

Mode 1 (beyond the report, "excitation-aware"): the slips fed to T are themselves estimates
with a standard deviation (from the EKF covariance). The variance of component k is inflated
by the slip uncertainty propagated through the force curves,
``P_k + mean_j[(dT_jk/ds)^2 sigma_s^2 + (dT_jk/dtan(a))^2 sigma_ta^2]``: one variance for all
hypotheses, so the comparison carries no |P_j| bias (per-hypothesis variances would favour the
flatter low-mu curves). In the linear region of Fig. 9 (small
slip, steep curves, hypotheses alike) a component then carries little weight; past the peak
(flat curves, hypotheses apart) it keeps the report's weight. So small-input maneuvers, where
an uncertain slip decides which curve fits, drag the posterior less.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..physics.surfaces import surface_force_tan, surface_peak
from ..physics.tires import tire_force_tan, tire_force_tan_hyps

MODE_FIXED = 0
MODE_EXCITATION = 1
MODE_INTERVAL = 2
#: interval mode: half-width of each wheel's slip interval in slip standard deviations
SLIP_INTERVAL_SIGMAS = 2.0


@jit
def model_vector(kind, tp, mu, s, ta, fz, v, out):
    """Normalised tyre-model force vector T(s, alpha, Fz, v, mu) (eq. 4) into out (6,)."""
    fyf = 0.0
    fyr = 0.0
    for i in range(4):
        fx, fy, _mz = tire_force_tan(kind, tp, s[i], ta[i], fz[i], v[i], mu)
        out[i] = fx / fz[i] if fz[i] > 0.0 else 0.0
        if i < 2:
            fyf += fy
        else:
            fyr += fy
    zf = fz[0] + fz[1]
    zr = fz[2] + fz[3]
    out[4] = fyf / zf if zf > 0.0 else 0.0
    out[5] = fyr / zr if zr > 0.0 else 0.0


@jit
def bayes_update(prob, loglik, eps):
    """Eq. (6) with the floor: prob <- normalise(lik * prob), then every probability is held
    at >= eps by taking the deficit proportionally from those above the floor."""
    J = prob.shape[0]
    mx = -np.inf
    for j in range(J):
        if loglik[j] > mx:
            mx = loglik[j]
    tot = 0.0
    for j in range(J):
        prob[j] = prob[j] * math.exp(loglik[j] - mx)
        tot += prob[j]
    if not (tot > 0.0) or not math.isfinite(tot):
        return False
    for j in range(J):
        prob[j] /= tot
    # exact floor
    for _ in range(J):
        n_low = 0
        above = 0.0
        for j in range(J):
            if prob[j] <= eps:
                n_low += 1
            else:
                above += prob[j]
        if n_low == 0:
            break
        scale = (1.0 - n_low * eps) / above
        changed = False
        for j in range(J):
            if prob[j] <= eps:
                prob[j] = eps
            else:
                pj = prob[j] * scale
                if pj <= eps:
                    changed = True
                prob[j] = pj
        if not changed:
            break
    return True


@jit
def posterior_moments(prob, hyps):
    """(mean (eq. 7), standard deviation) of the posterior over the hypotheses."""
    mu_hat = 0.0
    for j in range(hyps.shape[0]):
        mu_hat += prob[j] * hyps[j]
    var = 0.0
    for j in range(hyps.shape[0]):
        var += prob[j] * (hyps[j] - mu_hat) ** 2
    return mu_hat, math.sqrt(var)


@jit
def credible_set(prob, hyps, mass):
    """(lo, hi): the smallest set of hypotheses holding >= mass of the posterior, padded by half
    the local grid step on each side."""
    J = hyps.shape[0]
    order = np.argsort(-prob)
    acc = 0.0
    lo_j = J
    hi_j = -1
    for n in range(J):
        j = order[n]
        acc += prob[j]
        lo_j = min(lo_j, j)
        hi_j = max(hi_j, j)
        if acc >= mass:
            break
    step_lo = (hyps[1] - hyps[0]) if lo_j == 0 else (hyps[lo_j] - hyps[lo_j - 1])
    step_hi = (hyps[J - 1] - hyps[J - 2]) if hi_j == J - 1 else (hyps[hi_j + 1] - hyps[hi_j])
    return hyps[lo_j] - 0.5 * step_lo, hyps[hi_j] + 0.5 * step_hi


#: shape code of the configured tyre (the report's hypothesis family) in a shape set
SHAPE_TYRE = -1


class MuModel(NamedTuple):
    """The constants of one identification (:func:`mu_model` builds it from the config's values)."""

    hyps: np.ndarray  #: (J,) friction hypotheses, strictly increasing
    kind: int  #: tyre model kind (friction_env.physics.tires)
    tp: np.ndarray  #: the tyre model's parameters
    pinv: np.ndarray  #: (6,) inverse weights, 1 / diag(P) of eq. (5)
    eps: float  #: probability floor of eq. (6)
    mode: int  #: MODE_FIXED, MODE_EXCITATION or MODE_INTERVAL
    shapes: np.ndarray  #: (S,) int64 curve families: SHAPE_TYRE or a library surface index


class MuEvidence(NamedTuple):
    """One sample's evidence for :func:`mu_update_ws`, per wheel (4,) unless stated."""

    fhat: np.ndarray  #: (6,) EKF forces [Fx x4, Fy_f, Fy_r] [N]
    s: np.ndarray  #: slips
    ta: np.ndarray  #: tan(slip angle)
    fz: np.ndarray  #: normal-force estimates [N]
    v: np.ndarray  #: wheel-centre speeds [m/s]
    use: np.ndarray  #: (6,) bool: which force components enter
    sig_s: np.ndarray  #: slip standard deviations (modes 1, 2)
    sig_ta: np.ndarray  #: tan(slip angle) standard deviations (modes 1, 2)
    locked: np.ndarray  #: bool: wheels whose Fx is not observable (robust identification)


class MuScratch(NamedTuple):
    """Scratch arrays of :func:`mu_update_ws` (:func:`mu_scratch`)."""

    MS: np.ndarray  #: (6, J, 4) per-hypothesis wheel forces and their perturbed values
    MJ: np.ndarray  #: (4, J) one wheel's forces over the hypotheses
    LH: np.ndarray  #: (2, J S, 4) interval mode: the force ranges
    pks: np.ndarray  #: (S, 4) each library curve's peak at each wheel's speed
    SM: np.ndarray  #: (5, 6) small vectors (normalised forces, variances)


def mu_model(hyps, kind, tp, pinv, eps, mode, shapes) -> MuModel:
    """The identification's constants with the dtypes the compiled update is typed for."""
    return MuModel(np.ascontiguousarray(hyps, dtype=np.float64), int(kind), np.ascontiguousarray(tp, dtype=np.float64),
                   np.ascontiguousarray(pinv, dtype=np.float64), float(eps), int(mode),
                   np.ascontiguousarray(shapes, dtype=np.int64))


def mu_scratch(n_hyp: int, n_shapes: int) -> MuScratch:
    """Scratch arrays for :func:`mu_update_ws` (allocated once per estimator; the estimator's
    workspace holds them)."""
    return MuScratch(np.zeros((6, n_hyp, 4)), np.zeros((4, n_hyp)), np.zeros((2, n_hyp * n_shapes, 4)),
                     np.zeros((n_shapes, 4)), np.zeros((5, 6)))


@jit
def mu_update(prob, joint, model, ev, do_update, temper, T, loglik):
    """:func:`mu_update_ws` with its scratch allocated here (tests, one-off calls)."""
    J = model.hyps.shape[0]
    S = model.shapes.shape[0]
    scr = MuScratch(np.zeros((6, J, 4)), np.zeros((4, J)), np.zeros((2, J * S, 4)), np.zeros((S, 4)),
                    np.zeros((5, 6)))
    return mu_update_ws(prob, joint, model, ev, do_update, temper, T, loglik, scr)


@jit
def mu_update_ws(prob, joint, model, ev, do_update, temper, T, loglik, scr):
    """One identification step (scr: :func:`mu_scratch`, no allocation here). model: the
    :class:`MuModel`; ev: the sample's :class:`MuEvidence` — fhat: EKF forces
    [Fx x4, Fy_f, Fy_r] [N]; use: which of the
    six components enter (a bad wheel is left out); sig_s, sig_ta: standard deviations of the
    slip and tan(slip angle) estimates (modes 1 and 2); locked (4,): wheels whose Fx is not
    observable (robust identification: pooled per axle, or over the car when both axles have
    one). do_update: False computes the fit only; temper: the log-likelihood's weight (robust
    identification: successive EKF force-estimate errors are correlated, so each sample counts
    as a fraction of an independent one). T (J S, 6) and loglik (J S,) receive each
    hypothesis's model forces and log-likelihood.

    Shapes (beyond the report): ``shapes`` (S,) lists curve families — ``SHAPE_TYRE`` (the
    configured tyre at friction mu, the report's family) or a library surface index k (its
    Burckhardt curve scaled to peak mu at the wheel's speed: ``F_k(s, v) mu / peak_k(v)``). The
    hypotheses are the pairs (mu_j, shape_k), row ``k J + j`` of T (J S, 6), loglik (J S,) and of
    the joint posterior ``joint`` (J S,); ``prob`` (J,) receives its mu marginal. With S = 1 the
    joint *is* prob (the caller passes the same array) and this is the report's update.

    Returns (mu_hat, mu_std, updated, fit, best_row) with fit the best hypothesis's mean squared
    normalised residual per component used."""
    hyps, kind, tp, pinv = model.hyps, model.kind, model.tp, model.pinv
    eps, mode, shapes = model.eps, model.mode, model.shapes
    fhat, s, ta, fz, v = ev.fhat, ev.s, ev.ta, ev.fz, ev.v
    use, sig_s, sig_ta, locked = ev.use, ev.sig_s, ev.sig_ta, ev.locked
    J = hyps.shape[0]
    S = shapes.shape[0]
    MS, MJ, LH, pks, SM = scr.MS, scr.MJ, scr.LH, scr.pks, scr.SM
    fn = SM[0]
    for i in range(4):
        fn[i] = fhat[i] / fz[i] if fz[i] > 0.0 else 0.0
    zf = fz[0] + fz[1]
    zr = fz[2] + fz[3]
    fn[4] = fhat[4] / zf if zf > 0.0 else 0.0
    fn[5] = fhat[5] / zr if zr > 0.0 else 0.0
    fxb = MS[0]  # (J, 4) each tyre hypothesis's wheel forces, kept for the excitation-aware slopes
    fyb = MS[1]
    fxj = MJ[0]  # (J,) one wheel's forces over the hypotheses (tire_force_tan_hyps)
    fyj = MJ[1]
    fxk = MJ[2]
    fyk = MJ[3]
    have_tyre = False
    nx = SM[1]  # a library curve's normalised forces at its own peak, per wheel (first 4 entries)
    ny = SM[2]
    # pks (S, 4): each library curve's peak at each wheel's speed (reused by the interval mode)
    for kk in range(S):
        o = kk * J
        if shapes[kk] == SHAPE_TYRE:
            have_tyre = True
            for i in range(4):
                tire_force_tan_hyps(kind, tp, s[i], ta[i], fz[i], v[i], hyps, fxj, fyj)
                for j in range(J):
                    fxb[j, i] = fxj[j]
                    fyb[j, i] = fyj[j]
            for j in range(J):
                fyf = 0.0
                fyr = 0.0
                for i in range(4):
                    fx = fxb[j, i]
                    fy = fyb[j, i]
                    T[o + j, i] = fx / fz[i] if fz[i] > 0.0 else 0.0  # eq. (4), as model_vector
                    if i < 2:
                        fyf += fy
                    else:
                        fyr += fy
                T[o + j, 4] = fyf / zf if zf > 0.0 else 0.0
                T[o + j, 5] = fyr / zr if zr > 0.0 else 0.0
        else:
            # a library curve is linear in its peak: evaluate it once per wheel at its own peak,
            # then scale to each hypothesis's peak
            ks = shapes[kk]
            for i in range(4):
                fx, fy, _mz = surface_force_tan(ks, s[i], ta[i], fz[i], v[i])
                pk, _ps = surface_peak(ks, v[i])
                pks[kk, i] = pk
                nx[i] = fx / pk
                ny[i] = fy / pk
            for j in range(J):
                for i in range(4):
                    T[o + j, i] = nx[i] * hyps[j] / fz[i] if fz[i] > 0.0 else 0.0
                fyf = (ny[0] + ny[1]) * hyps[j]
                fyr = (ny[2] + ny[3]) * hyps[j]
                T[o + j, 4] = fyf / zf if zf > 0.0 else 0.0
                T[o + j, 5] = fyr / zr if zr > 0.0 else 0.0
    # interval mode: each wheel's Fx component over the slip interval s +- SLIP_INTERVAL_SIGMAS sig_s
    # (the range of the curve sampled at both ends and the centre): a hypothesis is penalised only
    # by the distance of the measured force from that range
    n_rng = J * S if mode == MODE_INTERVAL else 1  # the ranges are only needed in interval mode
    lo = LH[0, :n_rng]
    hi = LH[1, :n_rng]
    if mode == MODE_INTERVAL:
        for i in range(4):
            s_a = max(s[i] - SLIP_INTERVAL_SIGMAS * sig_s[i], -1.0)
            s_b = min(s[i] + SLIP_INTERVAL_SIGMAS * sig_s[i], 1.0)
            for kk in range(S):
                o = kk * J
                if shapes[kk] == SHAPE_TYRE:
                    tire_force_tan_hyps(kind, tp, s_a, ta[i], fz[i], v[i], hyps, fxj, fyj)
                    tire_force_tan_hyps(kind, tp, s_b, ta[i], fz[i], v[i], hyps, fxk, fyk)
                    for j in range(J):
                        fa = fxj[j]
                        fb = fxk[j]
                        ta_n = fa / fz[i] if fz[i] > 0.0 else 0.0
                        tb_n = fb / fz[i] if fz[i] > 0.0 else 0.0
                        lo[o + j, i] = min(ta_n, tb_n, T[o + j, i])
                        hi[o + j, i] = max(ta_n, tb_n, T[o + j, i])
                else:
                    ks = shapes[kk]
                    pk = pks[kk, i]
                    fa, _fya, _ma = surface_force_tan(ks, s_a, ta[i], fz[i], v[i])
                    fb, _fyb, _mb = surface_force_tan(ks, s_b, ta[i], fz[i], v[i])
                    for j in range(J):
                        ta_n = fa / pk * hyps[j] / fz[i] if fz[i] > 0.0 else 0.0
                        tb_n = fb / pk * hyps[j] / fz[i] if fz[i] > 0.0 else 0.0
                        lo[o + j, i] = min(ta_n, tb_n, T[o + j, i])
                        hi[o + j, i] = max(ta_n, tb_n, T[o + j, i])
    # per-component variance: the report's P, plus (modes 1, 2) the slip and slip-angle
    # uncertainty propagated through the configured tyre's force curves, averaged over the
    # hypotheses so that every hypothesis sees the same variance (no |P_j| term to bias the comparison)
    var = SM[3]
    for k in range(6):
        var[k] = 1.0 / pinv[k]
    if mode == MODE_EXCITATION or mode == MODE_INTERVAL:
        # one-sided differences of each wheel's own force only (the other wheels' forces do not
        # depend on its slip): component i (Fx_i / Fz_i) and its axle's lateral component
        add = SM[4]
        for k in range(6):
            add[k] = 0.0
        hs = 1e-4
        if not have_tyre:
            for i in range(4):
                tire_force_tan_hyps(kind, tp, s[i], ta[i], fz[i], v[i], hyps, fxj, fyj)
                for j in range(J):
                    fxb[j, i] = fxj[j]
                    fyb[j, i] = fyj[j]
        # the configured tyre at slip + hs and at tan(alpha) + hs, every hypothesis, per wheel
        fx1b = MS[2]
        fy1b = MS[3]
        fx2b = MS[4]
        fy2b = MS[5]
        for i in range(4):
            tire_force_tan_hyps(kind, tp, s[i] + hs, ta[i], fz[i], v[i], hyps, fxj, fyj)
            tire_force_tan_hyps(kind, tp, s[i], ta[i] + hs, fz[i], v[i], hyps, fxk, fyk)
            for j in range(J):
                fx1b[j, i] = fxj[j]
                fy1b[j, i] = fyj[j]
                fx2b[j, i] = fxk[j]
                fy2b[j, i] = fyk[j]
        for j in range(J):
            for i in range(4):
                fx0 = fxb[j, i]
                fy0 = fyb[j, i]
                fx1 = fx1b[j, i]
                fy1 = fy1b[j, i]
                fx2 = fx2b[j, i]
                fy2 = fy2b[j, i]
                zi = fz[i]
                za = zf if i < 2 else zr
                ka = 4 if i < 2 else 5
                if zi > 0.0:  # interval mode: the slip enters Fx through the interval instead
                    gs = 0.0 if mode == MODE_INTERVAL else ((fx1 - fx0) / zi / hs * sig_s[i]) ** 2
                    add[i] += gs + ((fx2 - fx0) / zi / hs * sig_ta[i]) ** 2
                if za > 0.0:
                    add[ka] += ((fy1 - fy0) / za / hs * sig_s[i]) ** 2 + ((fy2 - fy0) / za / hs * sig_ta[i]) ** 2
        for k in range(6):
            var[k] += add[k] / J
    uu = np.empty(6, np.bool_)
    for k in range(6):
        uu[k] = use[k]
    lf = locked[0] or locked[1]
    lr = locked[2] or locked[3]
    if lf or lr:
        # pool the unobservable wheels' Fx: per axle, or the whole car when both axles have one
        g0, g1 = (0, 4) if (lf and lr) else ((0, 2) if lf else (2, 4))
        wsum = 0.0
        fsum = 0.0
        first = -1
        for i in range(g0, g1):
            if use[i]:
                wsum += fz[i]
                fsum += fhat[i]
                if first < 0:
                    first = i
                else:
                    uu[i] = False
        if first >= 0 and wsum > 0.0:
            fn[first] = fsum / wsum
            for r in range(J * S):
                tsum = 0.0
                lsum = 0.0
                hsum = 0.0
                for i in range(g0, g1):
                    if use[i]:
                        tsum += T[r, i] * fz[i]
                        if mode == MODE_INTERVAL:
                            lsum += lo[r, i] * fz[i]
                            hsum += hi[r, i] * fz[i]
                T[r, first] = tsum / wsum
                if mode == MODE_INTERVAL:
                    lo[r, first] = lsum / wsum
                    hi[r, first] = hsum / wsum
    n_used = 0
    best = np.inf
    best_row = 0
    for r in range(J * S):
        acc = 0.0
        for k in range(6):
            if uu[k]:
                if mode == MODE_INTERVAL and k < 4:
                    d = fn[k] - min(max(fn[k], lo[r, k]), hi[r, k])  # distance from the interval's force range
                else:
                    d = fn[k] - T[r, k]
                acc += d * d / var[k]
        loglik[r] = -0.5 * acc * temper  # eq. (5); the normalising factor is common and cancels in eq. (6)
        if acc < best:
            best = acc
            best_row = r
    for k in range(6):
        if uu[k]:
            n_used += 1
    fit = best / n_used if n_used > 0 else 0.0
    ok = bayes_update(joint, loglik, eps) if do_update else True
    if S > 1:
        joint_marginal(joint, J, S, prob)
    mu_hat, mu_std = posterior_moments(prob, hyps)
    return mu_hat, mu_std, ok, fit, best_row


@jit
def joint_marginal(joint, J, S, prob):
    """prob[j] = sum over shapes of joint[k J + j]."""
    for j in range(J):
        acc = 0.0
        for k in range(S):
            acc += joint[k * J + j]
        prob[j] = acc

"""Compiled kernels of ``friction_env/Following-v0``: the lead vehicle, the forward radar, the
decision parameters from a mu distribution, observation features, reward and info.

Everything here is a pure function of arrays (leading axis: car) so that the scalar env, the
native vector env and the benchmark's feasibility reference share one implementation.
"""

from __future__ import annotations

import math

import numpy as np
from numba.core import types
from numba.experimental import structref

from .. import dynamics as D
from .. import sensor_core as SC
from .._jit import borrow, jit
from ..estimation import core as EC
from ..estimation.decision import interp_tables, stopping_distance_core
from ..estimation.ekf_core import E_VX
from ..road import mu_at
from ..stack.actuators import accel_control_from_state
from ..stack.kernels import stack_step
from ..surfaces import SURFACE_CODE_BASE, surface_peak

#: radar noise stream tag (beside the stack's measurement and static-load streams)
STREAM_RADAR = 0x4AD4

# observation modes (codes used by the kernels)
MODE_ESTIMATED, MODE_ORACLE, MODE_ASSUMED, MODE_PRIOR = 0, 1, 2, 3

# physical feature columns (F array); the observation layout lists them in this order
(F_GAP, F_RR, F_VALID, F_V, F_A, F_AL, F_AL_STD, F_MU, F_MU_STD, F_MU_LO, F_MU_HI, F_D, F_D_LO, F_D_HI, F_BR,
 F_BR_LO, F_BR_HI, F_P_BR, F_BR_REL, F_BR_REL_HI, F_P_REL, F_SD, F_TH, F_ITTC) = range(24)
N_F = 24

# info columns (INFO array)
(N_GAP, N_RR, N_TTC, N_TH, N_COLL, N_IMPACT, N_MU_TRUE, N_LEAD_V, N_LEAD_X, N_LEAD_A, N_EGO_V, N_EGO_X, N_JERK,
 N_VALID, N_COST, N_DRAC, N_UNST, N_AX, N_AY, N_Y, N_BR_TRUE, N_T, N_LEAD_MU, N_A_REQ) = range(24)
N_INFO = 24

#: cap of the reported time headway [s] and inverse TTC [1/s]
TH_MAX_S = 10.0
ITTC_MAX = 10.0
BR_MAX = 100.0
A_REQ_MAX = 100.0


@jit
def road_peak_mu(ra, rb, rl, rr, ry, t, x, v):
    """Peak friction of the road at (t, x, y = 0) for a body at speed v: a plain friction value is
    its own peak; a library surface's Burckhardt curve peaks at the sliding speed's mu."""
    code = mu_at(ra, rb, rl, rr, ry, t, x, 0.0)
    if code >= SURFACE_CODE_BASE:
        m, _s = surface_peak(int(code - SURFACE_CODE_BASE + 0.5), v)
        return m
    return code


@jit
def lead_step(idx, LX, LV, LA, LK, LREF, t0, dt, RA, RB, RL, RR, RY, eff, a_up, g):
    """Advance the lead of cars idx by one control period from time t0[c]: it tracks its speed
    table LREF[c, k+1] with a constant acceleration over the period, braking at most
    ``eff`` x peak-mu(x_lead) x g (the friction at *its* position) and accelerating at most
    min(a_up, eff mu g); speed never below 0."""
    kmax = LREF.shape[1] - 1
    for c in idx:
        k = min(LK[c] + 1, kmax)
        mu = road_peak_mu(RA[c], RB[c], RL[c], RR[c], RY[c], t0[c], LX[c], LV[c])
        cap = eff * mu * g
        a = (LREF[c, k] - LV[c]) / dt
        a = min(max(a, -cap), min(a_up, cap))
        v1 = LV[c] + a * dt
        if v1 < 0.0:  # stops within the period
            ts = LV[c] / max(-a, 1e-12)
            LX[c] += 0.5 * LV[c] * ts
            v1 = 0.0
        else:
            LX[c] += 0.5 * (LV[c] + v1) * dt
        LV[c] = v1
        LA[c] = a
        LK[c] = k


@jit
def cell_cdf(prob, hyps, m):
    """P[mu < m] for the posterior prob over hyps, each hypothesis spread uniformly over its cell
    (half-way to its neighbours; the end cells as wide as their inner half)."""
    J = hyps.shape[0]
    tot = 0.0
    for j in range(J):
        lo = hyps[0] - 0.5 * (hyps[1] - hyps[0]) if j == 0 else 0.5 * (hyps[j - 1] + hyps[j])
        hi = hyps[J - 1] + 0.5 * (hyps[J - 1] - hyps[J - 2]) if j == J - 1 else 0.5 * (hyps[j] + hyps[j + 1])
        f = (m - lo) / (hi - lo)
        tot += prob[j] * min(max(f, 0.0), 1.0)
    return tot


@jit
def cell_quantile(prob, hyps, q):
    """The q-quantile of the cell-uniform posterior (inverse of :func:`cell_cdf`)."""
    J = hyps.shape[0]
    acc = 0.0
    for j in range(J):
        lo = hyps[0] - 0.5 * (hyps[1] - hyps[0]) if j == 0 else 0.5 * (hyps[j - 1] + hyps[j])
        hi = hyps[J - 1] + 0.5 * (hyps[J - 1] - hyps[J - 2]) if j == J - 1 else 0.5 * (hyps[j] + hyps[j + 1])
        if prob[j] > 0.0 and acc + prob[j] >= q:
            return lo + (q - acc) / prob[j] * (hi - lo)
        acc += prob[j]
    return hyps[J - 1] + 0.5 * (hyps[J - 1] - hyps[J - 2])


@jit
def max_decel(eta_tab, ps_tab, mus, fzs, mu, g):
    """A(mu) = eta(mu) mu g [m/s^2], the slip-controlled straight-line deceleration (mu clipped to
    the table's [0.05, 1.5]; below 0.05 linearly towards 0)."""
    m = min(mu, 1.5)
    if m <= 0.0:
        return 0.0
    if m < mus[0]:
        e, _f, _r = interp_tables(eta_tab, ps_tab, mus, fzs, mus[0], 4000.0, 4000.0)
        return e * m * g
    e, _f, _r = interp_tables(eta_tab, ps_tab, mus, fzs, m, 4000.0, 4000.0)
    return e * m * g


@jit
def mu_for_decel(eta_tab, ps_tab, mus, fzs, a, g):
    """The smallest mu whose A(mu) reaches deceleration a (bisection on the monotone A; 10 when
    no mu up to 1.5 does)."""
    if a <= 0.0:
        return 0.0
    if max_decel(eta_tab, ps_tab, mus, fzs, 1.5, g) < a:
        return 10.0
    lo, hi = 0.0, 1.5
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if max_decel(eta_tab, ps_tab, mus, fzs, mid, g) < a:
            lo = mid
        else:
            hi = mid
    return hi


@jit
def required_decel(gap, v, vl, bl):
    """The constant ego deceleration [m/s^2] that just avoids contact with a lead at gap [m] ahead
    moving at vl and braking at bl >= 0 (to rest), the ego at v (relative-motion form of eq. 8):

    bl = 0: (v - vl)^2 / (2 gap) when closing, else 0. bl > 0: if the speeds equalise before the
    lead stops (2 gap / (v - vl) <= vl / bl), bl + (v - vl)^2 / (2 gap); otherwise the ego must
    stop within the lead's stopping point, v^2 / (2 (gap + vl^2 / (2 bl))).
    """
    if gap <= 0.0:
        return A_REQ_MAX
    w = v - vl
    if bl <= 1e-9:
        return w * w / (2.0 * gap) if w > 0.0 else 0.0
    if w > 0.0 and 2.0 * gap / w <= vl / bl:
        return min(bl + w * w / (2.0 * gap), A_REQ_MAX)
    return min(v * v / (2.0 * (gap + vl * vl / (2.0 * bl))), A_REQ_MAX)


@jit
def radar_kf(rr_m, x, P, dt, r_var, q_var):
    """One step of the 2-state (range rate, relative acceleration) Kalman filter on a range-rate
    measurement rr_m: constant relative acceleration, random-walk acceleration of variance q_var per
    step. x (2,), P (2, 2) updated in place."""
    # predict
    x0 = x[0] + dt * x[1]
    x1 = x[1]
    p00 = P[0, 0] + dt * (P[0, 1] + P[1, 0]) + dt * dt * P[1, 1]
    p01 = P[0, 1] + dt * P[1, 1]
    p11 = P[1, 1] + q_var
    # update
    s = p00 + r_var
    k0 = p00 / s
    k1 = p01 / s
    e = rr_m - x0
    x[0] = x0 + k0 * e
    x[1] = x1 + k1 * e
    P[0, 0] = (1.0 - k0) * p00
    P[0, 1] = (1.0 - k0) * p01
    P[1, 0] = P[0, 1]
    P[1, 1] = p11 - k1 * p01


@jit(fastmath=False)
def decision_features(f, v, a, gap, rr, valid, al, al_std, mu, mstd, mlo, mhi, point, pr, hyps, eta_tab, ps_tab, mus,
                      fzs, g, tau, cdrag):
    """The decision features of one car into ``f`` (the ``F_*`` columns: Following-v0's layout, also
    Highway-v0's): from the observed ego speed v and acceleration a, the observed gap, range rate
    rr and lead acceleration al (with its std), whether a target is valid, the mu the obs mode
    gives (mu, std, 90 % interval) and, unless ``point``, the posterior pr over ``hyps``.
    Returns the relative-motion required deceleration a_req [m/s^2]."""
    if point:
        q05 = mu
        q95 = mu
    else:
        q05 = cell_quantile(pr, hyps, 0.05)
        q95 = cell_quantile(pr, hyps, 0.95)
    d_hat = max(max_decel(eta_tab, ps_tab, mus, fzs, mu, g), 1e-3)
    d_lo = max(max_decel(eta_tab, ps_tab, mus, fzs, q05, g), 1e-3)
    d_hi = max(max_decel(eta_tab, ps_tab, mus, fzs, q95, g), 1e-3)
    # ---------------- decision parameters
    vl = max(v + rr, 0.0)
    gp = max(gap, 0.1)
    if valid:
        dv2 = max(v * v - vl * vl, 0.0)
        d_lit = dv2 / (2.0 * gp)  # eq. (8) numerator over 2 dx: the deceleration it asks for
        # the lead's deceleration counts beyond one standard deviation of its estimate (the
        # estimate's noise, ~0.6 m/s^2, would otherwise be read as braking: more than ice offers)
        a_req = required_decel(gap, v, vl, max(-al - al_std, 0.0))
    else:
        d_lit = 0.0
        a_req = 0.0
    br = min(d_lit / d_hat, BR_MAX)
    br_lo = min(d_lit / d_hi, BR_MAX)
    br_hi = min(d_lit / d_lo, BR_MAX)
    br_rel = min(a_req / d_hat, BR_MAX)
    br_rel_hi = min(a_req / d_lo, BR_MAX)
    if point:
        p_br = 1.0 if d_lit > d_hat else 0.0
        p_rel = 1.0 if a_req > d_hat else 0.0
    else:
        p_br = cell_cdf(pr, hyps, mu_for_decel(eta_tab, ps_tab, mus, fzs, d_lit, g)) if d_lit > 0.0 else 0.0
        p_rel = cell_cdf(pr, hyps, mu_for_decel(eta_tab, ps_tab, mus, fzs, a_req, g)) if a_req > 0.0 else 0.0
    sd = stopping_distance_core(v, d_hat, tau, cdrag) if v > 0.1 else 0.0
    th = min(gap / max(v, 0.1), TH_MAX_S) if valid else TH_MAX_S
    ittc = min(max(-rr, 0.0) / gp, ITTC_MAX) if valid else 0.0
    f[F_GAP] = gap
    f[F_RR] = rr
    f[F_VALID] = 1.0 if valid else 0.0
    f[F_V] = v
    f[F_A] = a
    f[F_AL] = al
    f[F_AL_STD] = al_std
    f[F_MU] = mu
    f[F_MU_STD] = mstd
    f[F_MU_LO] = mlo
    f[F_MU_HI] = mhi
    f[F_D] = d_hat
    f[F_D_LO] = d_lo
    f[F_D_HI] = d_hi
    f[F_BR] = br
    f[F_BR_LO] = br_lo
    f[F_BR_HI] = br_hi
    f[F_P_BR] = p_br
    f[F_BR_REL] = br_rel
    f[F_BR_REL_HI] = br_rel_hi
    f[F_P_REL] = p_rel
    f[F_SD] = sd
    f[F_TH] = th
    f[F_ITTC] = ittc
    return a_req


@jit(fastmath=False)
def post_step(idx, mode, advanced, X, DG, XA, OUT, PROB, hyps, prior, prior_prob, tables, roads, LX, LV, LA, RS, KX,
              KP, AXP, t, VSET, geo, radar, rew_p, dec_p, F, INFO, REW, TERM, TRUNC):
    """After the ego stack (and the lead) advanced: radar, features, reward, termination, info of
    cars idx.

    mode: MODE_*; advanced: False on reset (no reward, jerk 0, filter initialised);
    geo: (ego front offset from the CG [m], g); radar: (range sigma, range-rate sigma, max range,
    KF accel variance per step, dt); VSET: per-car set speeds; rew_p: (time gap, w_speed, w_headway, w_jerk,
    w_collision, w_impact, w_unstable, max sideslip, max yaw rate, ttc cost threshold, max time,
    per-25-ms factor); dec_p: (assumed mu, brake lag tau, drag c); prior: (mu_hat, std, lo90,
    hi90) of the prior, prior_prob its probabilities; roads: the cars' packed roads (RA, RB, RL,
    RR, RY) for the friction under the lead.
    """
    eta_tab, ps_tab, mus, fzs = tables
    # borrowed (friction_env._jit.borrow): the decision-parameter calls below (~90 per car) pass
    # these tables down without atomic reference counting
    eta_tab = borrow(eta_tab)
    ps_tab = borrow(ps_tab)
    mus = borrow(mus)
    fzs = borrow(fzs)
    hyps = borrow(hyps)
    RA, RB, RL, RR, RY = roads
    front_off, g = geo
    sr, srr, rmax, q_acc, dt = radar
    (t_gap, w_speed, w_head, w_jerk, w_coll, w_imp, w_unst, max_beta, max_r, ttc_cost, max_time,
     kf) = rew_p
    mu_ass, tau, cdrag = dec_p
    J = hyps.shape[0]
    pr = np.empty(J)
    for c in idx:
        # ---------------- truth
        psi = X[c, D.X_PSI]
        cp = math.cos(psi)
        sp = math.sin(psi)
        vxg = X[c, D.X_VX] * cp - X[c, D.X_VY] * sp
        front = X[c, D.X_X] + front_off * cp
        gap_t = LX[c] - front
        rr_t = LV[c] - vxg
        v_t = X[c, D.X_VX]
        mu_true = 0.25 * (DG[c, D.D_MU] + DG[c, D.D_MU + 1] + DG[c, D.D_MU + 2] + DG[c, D.D_MU + 3])
        # ---------------- radar (always drawn: one stream position per control step)
        n1, n2 = SC.next_normal_pair(RS, c)
        valid = gap_t > 0.0 and gap_t <= rmax
        if valid:
            gap_m = gap_t + sr * n1
            rr_m = rr_t + srr * n2
        else:
            gap_m = rmax
            rr_m = 0.0
        if (not advanced) or (not valid) or INFO[c, N_VALID] < 0.5:
            KX[c, 0] = rr_m
            KX[c, 1] = 0.0
            KP[c, 0, 0] = srr * srr
            KP[c, 0, 1] = 0.0
            KP[c, 1, 0] = 0.0
            KP[c, 1, 1] = 4.0  # (2 m/s^2)^2: the lead's acceleration is not known at first sight
        else:
            radar_kf(rr_m, KX[c], KP[c], dt, srr * srr, q_acc)
        # ---------------- ego and mu in the chosen mode
        if mode == MODE_ORACLE:
            v = v_t
            a = DG[c, D.D_AX]
            gap = gap_t if valid else rmax
            rr = rr_t if valid else 0.0
            al = LA[c] if valid else 0.0
            al_std = 0.0
        else:
            v = XA[c, E_VX]
            a = OUT[c, EC.O_AX]
            gap = gap_m
            rr = rr_m
            al = (KX[c, 1] + a) if valid else 0.0
            al_std = math.sqrt(max(KP[c, 1, 1], 0.0)) if valid else 0.0
        point = True
        if mode == MODE_ORACLE:
            mu, mstd, mlo, mhi = mu_true, 0.0, mu_true, mu_true
        elif mode == MODE_ASSUMED:
            mu, mstd, mlo, mhi = mu_ass, 0.0, mu_ass, mu_ass
        elif mode == MODE_PRIOR:
            mu, mstd, mlo, mhi = prior[0], prior[1], prior[2], prior[3]
            point = False
            for j in range(J):
                pr[j] = prior_prob[j]
        else:
            mu, mstd = OUT[c, EC.O_MU_HAT], OUT[c, EC.O_MU_STD]
            mlo, mhi = OUT[c, EC.O_MU_LO90], OUT[c, EC.O_MU_HI90]
            point = False
            for j in range(J):
                pr[j] = PROB[c, j]
        a_req = decision_features(F[c], v, a, gap, rr, valid, al, al_std, mu, mstd, mlo, mhi, point, pr, hyps,
                                  eta_tab, ps_tab, mus, fzs, g, tau, cdrag)
        # ---------------- truth metrics, reward, termination
        closing = -rr_t
        ttc = gap_t / closing if (closing > 1e-6 and gap_t > 0.0) else np.inf
        # DRAC before contact only (0 on the contact step, gap <= 0); the gap floored at 1 cm
        drac = closing * closing / (2.0 * max(gap_t, 0.01)) if (closing > 0.0 and gap_t > 0.0) else 0.0
        th_t = min(gap_t / max(v_t, 0.1), TH_MAX_S) if gap_t > 0.0 else 0.0
        collided = gap_t <= 0.0
        impact = max(closing, 0.0) if collided else 0.0
        ax = DG[c, D.D_AX]
        jerk = (ax - AXP[c]) / dt if advanced else 0.0
        AXP[c] = ax
        beta = math.atan2(X[c, D.X_VY], max(abs(v_t), 1.0))
        unst = abs(beta) > max_beta or abs(X[c, D.X_R]) > max_r
        v_set = VSET[c]
        rc = w_speed * (1.0 - min(abs(v_t - v_set) / max(v_set, 1.0), 1.0))
        if gap_t > 0.0 and gap_t <= rmax and v_t > 1.0 and t_gap > 0.0:
            rc -= w_head * max(0.0, 1.0 - th_t / t_gap)
        jj = jerk / 10.0
        rc -= w_jerk * min(jj * jj, 1.0)
        rc *= kf
        if collided:
            rc -= w_coll + w_imp * impact
        if unst:
            rc -= w_unst
        REW[c] = rc if advanced else 0.0
        TERM[c] = collided or unst
        TRUNC[c] = (not TERM[c]) and t[c] >= max_time - 1e-9
        # true brake ratio (eq. 8 with the true gap, speeds and friction under the ego)
        d_true = max(max_decel(eta_tab, ps_tab, mus, fzs, mu_true, g), 1e-3)
        dv2t = max(v_t * v_t - LV[c] * LV[c], 0.0)
        br_true = min(dv2t / (2.0 * max(gap_t, 0.1) * d_true), BR_MAX) if gap_t > 0.0 else BR_MAX
        inf = INFO[c]
        inf[N_GAP] = gap_t
        inf[N_RR] = rr_t
        inf[N_TTC] = ttc
        inf[N_TH] = th_t
        inf[N_COLL] = 1.0 if collided else 0.0
        inf[N_IMPACT] = impact
        inf[N_MU_TRUE] = mu_true
        inf[N_LEAD_V] = LV[c]
        inf[N_LEAD_X] = LX[c]
        inf[N_LEAD_A] = LA[c]
        inf[N_EGO_V] = v_t
        inf[N_EGO_X] = front
        inf[N_JERK] = jerk
        inf[N_VALID] = 1.0 if valid else 0.0
        inf[N_COST] = 1.0 if (collided or ttc < ttc_cost) else 0.0
        inf[N_DRAC] = drac
        inf[N_UNST] = 1.0 if unst else 0.0
        inf[N_AX] = ax
        inf[N_AY] = DG[c, D.D_AY]
        inf[N_Y] = X[c, D.X_Y]
        inf[N_BR_TRUE] = br_true
        inf[N_T] = t[c]
        inf[N_LEAD_MU] = road_peak_mu(RA[c], RB[c], RL[c], RR[c], RY[c], t[c], LX[c], LV[c])
        inf[N_A_REQ] = a_req


@jit
def scale_obs(idx, F, scale, out):
    for c in idx:
        for k in range(F.shape[1]):
            out[c, k] = min(max(F[c, k] / scale[k], -10.0), 10.0)


@jit
def reference_run(LX0, LV0, LREF, ego_front0, v0, dt, n_steps, ra, rb, rl, rr, ry, eff, lead_eff, a_up, g,
                  delay_s, front_off):
    """The physical-feasibility reference of one episode: a point-mass ego that holds v0 for
    ``delay_s``, then tracks the lead's speed as it was ``delay_s`` earlier, never accelerating,
    braking at most eff x peak-mu(x_ego) x g (the true friction under it; x_ego its CG); the lead
    is the env's own lead model on the same road (its efficiency lead_eff). Returns (min gap [m], time of min gap [s],
    collided, the lowest peak mu the reference ego drove on)."""
    n_d = int(round(delay_s / dt))
    hist = np.empty(n_steps + 2)
    LX = np.array([LX0])
    LV = np.array([LV0])
    LA = np.zeros(1)
    LK = np.zeros(1, dtype=np.int64)
    t0 = np.zeros(1)
    ref = LREF.reshape(1, LREF.shape[0])
    RA = np.array([ra])
    RB = rb.reshape(1, rb.shape[0])
    RL = rl.reshape(1, rl.shape[0])
    RR = rr.reshape(1, rr.shape[0])
    RY = np.array([ry])
    idx = np.zeros(1, dtype=np.int64)
    x = ego_front0
    v = v0
    hist[0] = LV0
    min_gap = LX0 - x
    t_min = 0.0
    min_mu = 1e9
    for k in range(n_steps):
        t = k * dt
        if k < n_d:
            target = v0
        else:
            target = hist[k - n_d]
        mu = road_peak_mu(ra, rb, rl, rr, ry, t, x - front_off, v)
        min_mu = min(min_mu, mu)
        cap = eff * mu * g
        a = 0.0
        if v > target:
            a = -min((v - target) / dt, cap)
        v1 = v + a * dt
        if v1 < 0.0:
            v1 = 0.0
        x += 0.5 * (v + v1) * dt
        v = v1
        t0[0] = t
        lead_step(idx, LX, LV, LA, LK, ref, t0, dt, RA, RB, RL, RR, RY, lead_eff, a_up, g)
        hist[k + 1] = LV[0]
        gap = LX[0] - x
        if gap < min_gap:
            min_gap = gap
            t_min = (k + 1) * dt
        if gap <= 0.0:
            return gap, t_min, True, min_mu
    return min_gap, t_min, False, min_mu


@jit
def required_decel_batch(gap, v, vl, bl, out):
    """:func:`required_decel` over arrays (agents use it on observation batches)."""
    for c in range(gap.shape[0]):
        out[c] = required_decel(gap[c], v[c], vl[c], bl[c])
    return out


@jit(fastmath=False)
def advance_and_post(idx, lead_args, post_args):
    """One compiled call after the stack's step: :func:`lead_step` then :func:`post_step` and
    :func:`scale_obs` for cars idx (the arguments as those functions take them, minus idx)."""
    LX, LV, LA, LK, LREF, t0, dt, RA, RB, RL, RR, RY, eff, a_up, g = lead_args
    lead_step(idx, LX, LV, LA, LK, LREF, t0, dt, RA, RB, RL, RR, RY, eff, a_up, g)
    post_and_scale(idx, True, post_args)


#: sources of an info row's columns (:func:`gather_info`)
SRC_INFO, SRC_F, SRC_OUT, SRC_HS, SRC_X, SRC_VSET = 0, 1, 2, 3, 4, 5


@jit
def gather_info(idx, INFO, F, OUT, HS, X, VSET, cols, ROW):
    """ROW[c, j] = the value column j of the info row reads: cols[j] = (source SRC_*, column) (one
    contiguous row per car, so that the scalar env builds its info dict from one ``tolist``)."""
    for c in idx:
        for j in range(cols.shape[0]):
            s = cols[j, 0]
            k = cols[j, 1]
            if s == SRC_INFO:
                ROW[c, j] = INFO[c, k]
            elif s == SRC_F:
                ROW[c, j] = F[c, k]
            elif s == SRC_OUT:
                ROW[c, j] = OUT[c, k]
            elif s == SRC_HS:
                ROW[c, j] = HS[c, k]
            elif s == SRC_X:
                ROW[c, j] = X[c, k]
            else:
                ROW[c, j] = VSET[c]


@jit(fastmath=False)
def post_and_scale(idx, advanced, post_args):
    (mode, X, DG, XA, OUT, PROB, hyps, prior, prior_prob, tables, roads, LX, LV, LA, RS, KX, KP, AXP, t, VSET, geo,
     radar, rew_p, dec_p, F, INFO, REW, TERM, TRUNC, scale, OBS, HS, cols, ROW) = post_args
    post_step(idx, mode, advanced, X, DG, XA, OUT, PROB, hyps, prior, prior_prob, tables, roads, LX, LV, LA, RS, KX,
              KP, AXP, t, VSET, geo, radar, rew_p, dec_p, F, INFO, REW, TERM, TRUNC)
    scale_obs(idx, F, scale, OBS)
    gather_info(idx, INFO, F, OUT, HS, X, VSET, cols, ROW)


@structref.register
class StepBundleType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((n, types.unliteral(t)) for n, t in fields)


class StepBundle(structref.StructRefProxy):
    """The arguments of :func:`accel_step` after the action, bundled once per env: numba unboxes a
    bundle as one pointer instead of ~130 arrays (~11 us per call measured with the tuples). Valid
    for as long as the arrays it holds are the env's (the stack and the task allocate theirs once,
    in ``__init__``); not picklable (the env drops it and rebuilds it)."""

    def __new__(cls, idx, limits, acc, mucap, features, ctrl, step, lead, post):
        return structref.StructRefProxy.__new__(cls, idx, limits, acc, mucap, features, ctrl, step, lead, post)


structref.define_proxy(StepBundle, StepBundleType,
                       ["idx", "limits", "acc", "mucap", "features", "ctrl", "step", "lead", "post"])


@jit(fastmath=False)
def accel_step_bundled(a, b):
    """:func:`accel_step` with its arguments from a :class:`StepBundle`."""
    accel_step(b.idx, a, b.limits, b.acc, b.mucap, b.features, b.ctrl, b.step, b.lead, b.post)


@jit(fastmath=False)
def accel_step(idx, a, limits, ACC, MUCAP, F, ctrl_args, step_args, lead_args, post_args):
    """The scalar env's whole control step in one compiled call, in the order the Python path takes
    (:meth:`FollowingTask.apply_action` for ``action_mode="accel"``, the stack's
    :func:`~friction_env.stack.kernels.stack_step`, :func:`advance_and_post`): the actions a (N, 1) in
    [-1, 1] scaled by limits = (max accel, max decel) into ACC, the slip cap MUCAP from the
    observation's mu_hi90 (F: the feature array, the one post_args holds), the accel controller,
    the stack step, the lead and the post step.
    Same kernels, same arithmetic: bit for bit the Python path."""
    max_acc, max_dec = limits
    (true_fb, active, X, DG, XA, OUT, UM, Z, handover, slip_fb_mode, tables, shares, state, integ_slip, ap,
     U) = ctrl_args
    for c in range(a.shape[0]):
        ACC[c] = a[c, 0] * max_acc if a[c, 0] >= 0.0 else a[c, 0] * max_dec
        MUCAP[c] = F[c, F_MU_HI]
    accel_control_from_state(true_fb, active, ACC, MUCAP, X, DG, XA, OUT, UM, Z, handover, slip_fb_mode, tables,
                             shares, state, integ_slip, ap, U)
    t0 = lead_args[5]
    (tr, cars, roads, sn, noise, reaction, fl, dt_truth, n_sub, dt_ctrl, model, ws) = step_args
    for c in range(t0.shape[0]):
        t0[c] = tr.t[c]
    stack_step(idx, tr, cars, roads, sn, noise, reaction, fl, dt_truth, n_sub, dt_ctrl, model, ws)
    advance_and_post(idx, lead_args, post_args)

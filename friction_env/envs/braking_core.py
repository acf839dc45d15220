"""Reward terms, termination and info of ``friction_env/Braking-v0``: one declaration each, one
compiled call that fills them for every car, and one function that reads them back as the info
of the vector env (arrays over the cars) or of the scalar env (car i's values).

The reward is the sum of the terms of :data:`REWARD_TERMS` (each weighted by the config field
``reward_<name>``); every term is also in the info as ``reward_<name>``. The info keys, their
widths and meanings are :data:`INFO_FIELDS`; the env docstring's tables are made from both.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from .. import dynamics as D
from .._jit import jit
from ..estimation import core as EC
from ..stack import kernels as K


class RewardTerm(NamedTuple):
    """One summand of the reward: ``info["reward_<name>"]``, weighted by the config field
    ``reward_<name>`` (>= 0; the term's sign is in ``doc``)."""

    name: str
    doc: str

    @property
    def key(self) -> str:
        return "reward_" + self.name


#: the reward's terms, in the order they are summed
REWARD_TERMS: tuple[RewardTerm, ...] = (
    RewardTerm("distance", "-w (distance travelled) / v0 per step: an episode sums to minus the stopping "
                           "distance over v0, in seconds"),
    RewardTerm("lock", "-w per locked wheel (slip > ``lock_slip``), per 25 ms"),
    RewardTerm("sideslip", "-w (beta / ``max_sideslip_rad``)^2, per 25 ms"),
    RewardTerm("unstable", "-w once, on loss of stability"),
    RewardTerm("stop", "+w once, on a stable stop"),
)
N_TERMS = len(REWARD_TERMS)


class InfoField(NamedTuple):
    """One info key: ``width`` columns of the evaluation row; ``kind`` "float", "bool" (stored as
    0 / 1, returned as ``> 0.5``) or "int"; a width above 1 is an array (per wheel, per axle ...)."""

    key: str
    width: int
    kind: str
    doc: str


#: the info of both envs, in this order (the compiled row's columns follow it)
INFO_FIELDS: tuple[InfoField, ...] = (
    InfoField("mu_true", 1, "float", "true friction, mean over the four contact points"),
    InfoField("slip_true", 4, "float", "true longitudinal slip per wheel (fl, fr, rl, rr)"),
    InfoField("Fx_true_N", 4, "float", "true longitudinal tyre force per wheel [N]"),
    InfoField("Fy_true_N", 4, "float", "true lateral tyre force per wheel [N]"),
    InfoField("peak_slip_true", 2, "float", "peak slip (front, rear): the tyre model at the true mu and axle loads"),
    InfoField("ax_mps2", 1, "float", "true longitudinal acceleration [m/s^2]"),
    InfoField("ay_mps2", 1, "float", "true lateral acceleration [m/s^2]"),
    InfoField("position_m", 2, "float", "position (X, Y) [m]"),
    InfoField("speed_mps", 1, "float", "true longitudinal speed [m/s]"),
    InfoField("mu_hat", 1, "float", "mu estimate"),
    InfoField("mu_std", 1, "float", "mu posterior standard deviation"),
    InfoField("mu_lo90", 1, "float", "lower end of the smallest hypothesis set holding >= 90 % of the posterior, "
                                     "padded by half a grid step"),
    InfoField("mu_hi90", 1, "float", "upper end of that set"),
    InfoField("mu_mismatch", 1, "bool", "the estimated forces and slips fit no hypothesis, sustained: "
                                        "\"cannot tell\""),
    InfoField("mu_fit", 1, "float", "the best hypothesis's mean squared normalised force residual"),
    InfoField("distance_m", 1, "float", "X travelled [m]"),
    InfoField("stopped", 1, "bool", "vx <= ``stop_speed_mps``"),
    InfoField("unstable", 1, "bool", "|sideslip| > ``max_sideslip_rad`` or |yaw rate| > ``max_yaw_rate_radps``"),
    InfoField("locked_wheels", 1, "int", "wheels with slip > ``lock_slip``"),
    InfoField("cost", 1, "float", "1 when unstable or any wheel locked, else 0: a safety cost for constrained RL"),
    InfoField("ekf_diverged", 1, "bool", "the EKF health flag"),
    InfoField("t_s", 1, "float", "episode time [s]"),
) + tuple(InfoField(t.key, 1, "float", "reward term: " + t.doc) for t in REWARD_TERMS)


def _columns(fields: tuple[InfoField, ...]) -> dict[str, int]:
    out, k = {}, 0
    for f in fields:
        out[f.key] = k
        k += f.width
    return out


#: first column of each info key in the evaluation row
INFO_COL = _columns(INFO_FIELDS)
N_INFO = sum(f.width for f in INFO_FIELDS)
# the row's step columns after the info: reward, terminated (0 / 1), truncated (0 / 1)
C_REWARD, C_TERMINATED, C_TRUNCATED = N_INFO, N_INFO + 1, N_INFO + 2
N_ROW = N_INFO + 3

# the columns the kernel writes (numba reads module-level ints as constants)
_MU_TRUE, _SLIP, _FX, _FY = INFO_COL["mu_true"], INFO_COL["slip_true"], INFO_COL["Fx_true_N"], INFO_COL["Fy_true_N"]
_PS, _AX, _AY, _POS, _V = (INFO_COL["peak_slip_true"], INFO_COL["ax_mps2"], INFO_COL["ay_mps2"],
                           INFO_COL["position_m"], INFO_COL["speed_mps"])
_MU_HAT, _MU_STD, _MU_LO, _MU_HI = INFO_COL["mu_hat"], INFO_COL["mu_std"], INFO_COL["mu_lo90"], INFO_COL["mu_hi90"]
_MISMATCH, _FIT, _DIST = INFO_COL["mu_mismatch"], INFO_COL["mu_fit"], INFO_COL["distance_m"]
_STOP, _UNST, _LOCK, _COST = (INFO_COL["stopped"], INFO_COL["unstable"], INFO_COL["locked_wheels"],
                              INFO_COL["cost"])
_DIV, _T = INFO_COL["ekf_diverged"], INFO_COL["t_s"]
# reward terms: consecutive columns in REWARD_TERMS order
_R0 = INFO_COL[REWARD_TERMS[0].key]
_T_IDX = {t.name: k for k, t in enumerate(REWARD_TERMS)}
T_DISTANCE, T_LOCK, T_SIDESLIP, T_UNSTABLE, T_STOP = (_T_IDX["distance"], _T_IDX["lock"], _T_IDX["sideslip"],
                                                      _T_IDX["unstable"], _T_IDX["stop"])
assert all(INFO_COL[t.key] == _R0 + k for k, t in enumerate(REWARD_TERMS))


@jit(fastmath=False)  # strict IEEE: the reward is the same left-to-right sum of its terms on every path
def evaluate_rows(X, DG, OUT, HS, x_start, v0, t, tables, rp, w, ROW):
    """Reward terms, reward, termination and info of every car into ROW (N, N_ROW).

    rp: (lock_slip, max_sideslip, max_yaw_rate, stop_speed, max_time, per-25-ms factor);
    w: the terms' weights (N_TERMS,), in REWARD_TERMS order."""
    lock_slip, max_beta, max_r, stop_speed, max_time, k = rp
    for c in range(X.shape[0]):
        row = ROW[c]
        vx = X[c, D.X_VX]
        nl = 0
        for wh in range(4):
            if DG[c, D.D_S + wh] > lock_slip:
                nl += 1
        beta = math.atan2(X[c, D.X_VY], max(abs(vx), 1.0))
        un = abs(beta) > max_beta or abs(X[c, D.X_R]) > max_r
        st = vx <= stop_speed
        # 0.0 - x: a term that is zero is +0.0 (the reward's bits are those of the plain sum otherwise)
        row[_R0 + T_DISTANCE] = 0.0 - w[T_DISTANCE] * (X[c, D.X_X] - x_start[c]) / max(v0[c], 1e-6)
        row[_R0 + T_LOCK] = 0.0 - w[T_LOCK] * nl * k
        row[_R0 + T_SIDESLIP] = 0.0 - w[T_SIDESLIP] * (beta / max_beta) ** 2 * k
        row[_R0 + T_UNSTABLE] = -w[T_UNSTABLE] if un else 0.0
        row[_R0 + T_STOP] = w[T_STOP] if (st and not un) else 0.0
        r = row[_R0]
        for j in range(1, N_TERMS):
            r += row[_R0 + j]
        term = st or un
        row[C_REWARD] = r
        row[C_TERMINATED] = 1.0 if term else 0.0
        row[C_TRUNCATED] = 1.0 if ((not term) and t[c] >= max_time - 1e-9) else 0.0
        row[_MU_TRUE] = 0.25 * (DG[c, D.D_MU] + DG[c, D.D_MU + 1] + DG[c, D.D_MU + 2] + DG[c, D.D_MU + 3])
        for wh in range(4):
            row[_SLIP + wh] = DG[c, D.D_S + wh]
            row[_FX + wh] = DG[c, D.D_FX + wh]
            row[_FY + wh] = DG[c, D.D_FY + wh]
        _e, row[_PS], row[_PS + 1], _mu = K.true_decision(DG, c, tables)
        row[_AX] = DG[c, D.D_AX]
        row[_AY] = DG[c, D.D_AY]
        row[_POS] = X[c, D.X_X]
        row[_POS + 1] = X[c, D.X_Y]
        row[_V] = vx
        row[_MU_HAT] = OUT[c, EC.O_MU_HAT]
        row[_MU_STD] = OUT[c, EC.O_MU_STD]
        row[_MU_LO] = OUT[c, EC.O_MU_LO90]
        row[_MU_HI] = OUT[c, EC.O_MU_HI90]
        row[_MISMATCH] = OUT[c, EC.O_MISMATCH]
        row[_FIT] = OUT[c, EC.O_FIT]
        row[_DIST] = X[c, D.X_X]
        row[_STOP] = 1.0 if st else 0.0
        row[_UNST] = 1.0 if un else 0.0
        row[_LOCK] = nl
        row[_COST] = 1.0 if (un or nl > 0) else 0.0
        row[_DIV] = 1.0 if HS[c, EC.H_DIVERGED] > 0 else 0.0
        row[_T] = t[c]


def _car_reader(fields: tuple[InfoField, ...]) -> Any:
    """``read(v, row)``: car i's info from its row (``v`` its ``tolist()``) as one dict display
    generated from ``fields`` (the scalar env's path: one step's info in about a microsecond)."""
    items = []
    for f in fields:
        a = INFO_COL[f.key]
        if f.width > 1:
            e = f"row[{a}:{a + f.width}]"
        elif f.kind == "bool":
            e = f"v[{a}] > 0.5"
        elif f.kind == "int":
            e = f"int(v[{a}])"
        else:
            e = f"v[{a}]"
        items.append(f"{f.key!r}: {e}")
    ns: dict[str, Any] = {}
    exec("def read(v, row):\n    return {" + ", ".join(items) + "}\n", ns)  # the source is built from INFO_FIELDS only
    return ns["read"]


_read_car = _car_reader(INFO_FIELDS)
assert all(f.kind in ("float", "bool", "int") and (f.width == 1 or f.kind == "float") for f in INFO_FIELDS)


def info_dict(ROW: np.ndarray, car: int | None = None, vals: list[float] | None = None) -> dict[str, Any]:
    """The info from :func:`evaluate_rows`' ROW: arrays over the cars (the vector env; ``car`` None)
    or car ``car``'s values (the scalar env: Python floats / bools / ints, arrays for the wider keys,
    views of ROW, so pass a ROW of its own); ``vals`` is ``ROW[car].tolist()`` if the caller has it."""
    if car is None:
        info: dict[str, Any] = {}
        for f in INFO_FIELDS:
            a = INFO_COL[f.key]
            if f.width > 1:
                info[f.key] = ROW[:, a:a + f.width].copy()
            elif f.kind == "bool":
                info[f.key] = ROW[:, a] > 0.5
            elif f.kind == "int":
                info[f.key] = ROW[:, a].astype(np.int64)
            else:
                info[f.key] = ROW[:, a].copy()
        return info
    return _read_car(ROW[car].tolist() if vals is None else vals, ROW[car])


def rewards_table() -> str:
    """Markdown table of :data:`REWARD_TERMS` (the env docstring's)."""
    rows = ["| info key / weight | term |", "|---|---|"]
    rows += [f"| ``{t.key}`` | {t.doc} |" for t in REWARD_TERMS]
    return "\n".join(rows)


def info_table() -> str:
    """Markdown table of :data:`INFO_FIELDS` (the env docstring's)."""
    rows = ["| key | shape | type | meaning |", "|---|---|---|---|"]
    rows += [f"| ``{f.key}`` | {'()' if f.width == 1 else f'({f.width},)'} | {f.kind} | {f.doc} |"
             for f in INFO_FIELDS]
    return "\n".join(rows)

"""Top-down rendering of a braking car (matplotlib, imported lazily)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..physics import dynamics as D


def draw(stack: Any, i: int, path: list[tuple[float, float]], info: dict, fig: Any, mode: str):
    import matplotlib

    if mode == "rgb_array":
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    x = stack.X[i]
    X, Y, psi = x[D.X_X], x[D.X_Y], x[D.X_PSI]
    if fig is None:
        fig = plt.figure(figsize=(6.4, 4.0), dpi=100)
    fig.clf()
    ax = fig.add_subplot(111)
    # road coloured by mu around the car
    xs = np.linspace(X - 15, X + 35, 60)
    ys = np.linspace(Y - 15, Y + 15, 24)
    from ..physics.road import mu_at

    mu = np.array([[mu_at(stack.RA[i], stack.RB[i], stack.RL[i], stack.RR[i], stack.RY[i], stack.t[i], xx, yy)
                    for xx in xs] for yy in ys])
    ax.imshow(mu, extent=(xs[0], xs[-1], ys[0], ys[-1]), origin="lower", cmap="Blues", norm=Normalize(0.0, 1.2),
              aspect="auto", alpha=0.8)
    p = np.array(path)
    ax.plot(p[:, 0], p[:, 1], "k-", lw=1)
    L, W = 4.8, 1.8
    c, s = np.cos(psi), np.sin(psi)
    corners = np.array([[L / 2, W / 2], [L / 2, -W / 2], [-L / 2, -W / 2], [-L / 2, W / 2], [L / 2, W / 2]])
    body = corners @ np.array([[c, s], [-s, c]]) + [X, Y]
    ax.fill(body[:, 0], body[:, 1], color="tab:red", alpha=0.9)
    slips = info.get("slip_true", np.zeros(4))
    txt = (f"t {stack.t[i]:5.2f} s  v {x[D.X_VX]:5.1f} m/s  mu {info.get('mu_true', 0):.2f}  "
           f"mu-hat {info.get('mu_hat', 0):.2f}\nslip fl {slips[0]:.2f} fr {slips[1]:.2f} rl {slips[2]:.2f} "
           f"rr {slips[3]:.2f}")
    ax.set_title(txt, fontsize=8)
    ax.set_xlim(xs[0], xs[-1])
    ax.set_ylim(ys[0], ys[-1])
    ax.set_aspect("equal", adjustable="box")  # metres the same both ways, so the car is not skewed
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    fig.tight_layout()
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    if mode == "human":
        plt.pause(0.001)
        return None, fig
    return frame, fig

"""A GIF of a Highway-v0 episode: a wet-asphalt road with an ice stretch, the ego idling with the
estimator in the loop (docs/highway.md).

    python -m benchmarks.diagnostics.highway_gif --out docs/figures/highway_ice.gif
"""

from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    import gymnasium as gym
    import highway_env  # noqa: F401
    import numpy as np
    from PIL import Image

    import friction_env  # noqa: F401
    from friction_env.road import DistancePatchRoad

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    road = DistancePatchRoad((330.0, 420.0), ("wet_asphalt", "ice", "wet_asphalt"))
    env = gym.make("friction_env/Highway-v0", road=road, render_mode="rgb_array",
                   config={"action": {"type": "DiscreteMetaAction"}})
    env.reset(seed=a.seed)

    def frame() -> Image.Image:
        f = env.render()
        assert isinstance(f, np.ndarray)
        return Image.fromarray(f)

    frames = [frame()]
    for _ in range(a.steps):
        _, _, te, tr, info = env.step(1)  # IDLE
        frames.append(frame())
        x = info["ego_x_m"]
        print(f"x {x:7.1f} m  mu_true {info['mu_true']:.2f}  mu_hat {info['mu_hat']:.2f} +- {info['mu_std']:.2f}  "
              f"crashed {info['crashed']}")
        if te or tr:
            break
    frames[0].save(a.out, save_all=True, append_images=frames[1:], duration=250, loop=0)
    print(f"wrote {a.out} ({len(frames)} frames)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

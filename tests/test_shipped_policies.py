"""The policies shipped in agents/policies (tracker issue 10): each loads from the installed
package, builds the env it was trained for, runs an episode through ``run_episode`` and reproduces
its saved held-back evaluation."""

import numpy as np
import pytest

from agents.base import run_episode
from agents.learned import available, load
from agents.train import evaluate

SHIPPED = available()
EXPECTED = {"braking-ppo-estimated", "braking-ppo-oracle", "following-ppo-estimated", "following-ppo-oracle"}


def test_the_four_policies_are_shipped_as_package_data():
    assert EXPECTED <= set(SHIPPED), sorted(EXPECTED - set(SHIPPED))


@pytest.mark.parametrize("name", sorted(EXPECTED & set(SHIPPED)))
def test_a_shipped_policy_loads_runs_and_reproduces_its_evaluation(name):
    pol = load(name)
    meta = pol.metadata
    assert meta["obs_mode"] == name.rsplit("-", 1)[1] and meta["task"] == name.split("-", 1)[0]
    env = pol.make_env()
    r = run_episode(env, pol, seed=123)
    assert len(r["t_s"]) > 10 and np.all(np.isfinite(r["obs"]))
    # the saved model's held-back evaluation, re-run through the loader (normalisation included);
    # a tolerance for the env's floating-point drift across code changes (fast-math codegen), far
    # below what another policy or a missing normalisation gives
    ev = evaluate(meta["task"], pol.env_kwargs(), pol)
    saved = meta["saved"]["eval"]["metric"]
    assert abs(ev["metric"] - saved) <= 1e-3 * max(abs(saved), 1.0), (ev["metric"], saved)

"""The generic rollout loop plays a chooser's nodes only where the rules allow them."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest

from evrp_eps.problem.generators import generate
from evrp_eps.simulation.driver import ForbiddenNodeError, simulate
from evrp_eps.solvers import SOLVERS, solve

# A chooser that breaks the rules on purpose, in a file of its own so that numba
# caches it as users' code would. ctx[0][0] picks how: 0, node 0 at every decision
# (forbidden once an EV stands there or is on its way); 1, a node past the last;
# no context (a rule solver's), -1 at the third decision of the episode.
BAD_CHOOSER = '''
import numpy as np
from numba import njit, prange

from evrp_eps.simulation.driver import play_episode
from evrp_eps.solvers.rules import RuleSolver


@njit(cache=True)
def choose_badly(inst, st, e, mask, count, ctx):
    if ctx[0].shape[0] == 0:
        return -1 if st.n_steps[e] >= 2 else np.int64(np.argmax(mask))
    if ctx[0][0] == 0.0:
        return 0
    return inst.dist.shape[1] + 3


@njit(cache=True, parallel=True)
def bad_rollouts(inst, st, ctx, step_cap, status, masks):
    for ep in prange(st.inst.shape[0]):
        e = np.int64(ep)
        status[e] = play_episode(inst, st, e, choose_badly, ctx, step_cap, masks[e])


class Aborting(RuleSolver):
    name = "test-aborting"
    description = "returns -1 at its third decision"
    rollouts = staticmethod(bad_rollouts)
'''


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    path = tmp_path_factory.mktemp("chooser") / "bad_chooser_module.py"
    path.write_text(BAD_CHOOSER)
    spec = importlib.util.spec_from_file_location("bad_chooser_module", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def data():
    return generate("syn-ev6", 1, seed=0)[0]


def test_regression_a_chooser_that_ignores_its_mask_is_refused_not_played(bad, data):
    # regression: the loop played whatever node the chooser returned, so a plug-in
    # that ignored the mask put six EVs on one BS and got a normal-looking result
    with pytest.raises(ForbiddenNodeError, match=r"episode 0: EV 1 at t = 0 h: the chooser "
                                                 r"returned node 0, which is not visitable"):
        simulate(data, bad.bad_rollouts, (np.zeros(1),))


def test_regression_a_node_past_the_last_is_refused(bad, data):
    # regression: it was played, reading past the end of the instance's arrays
    n = data.n_nodes
    with pytest.raises(ForbiddenNodeError, match=rf"EV 0 at t = 0 h: there are {n} nodes, and "
                                                 rf"the chooser returned node {n + 3}"):
        simulate(data, bad.bad_rollouts, (np.ones(1),))


def test_regression_a_rule_solver_whose_chooser_aborts_says_so(bad, data):
    # regression: "episode 0 has not finished", from deep in the record
    with pytest.raises(RuntimeError, match=r"test-aborting: its chooser ended episode 0 "
                                           r"\(instance '.*'\) by returning -1 for EV 2 "
                                           r"at t = 0 h"):
        solve(data, bad.Aborting())
    assert "test-aborting" not in SOLVERS  # (never registered: solve takes an instance)

"""The node selector: masking, log-probabilities, configurations."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from policy_helpers import SMALL, small_instances
from hypothesis import given, settings
from hypothesis import strategies as st

from evrp_eps.learning.decoding import play
from evrp_eps.learning.env import EVRPEnv
from evrp_eps.learning.policy import CONFIGS, NodeSelector, PolicyConfig


class RecordingEnv(EVRPEnv):
    """Keeps a copy of every mask the policy saw and the nodes it then chose."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.seen = []

    def step(self, nodes):
        obs_mask = self._mask.copy()
        active = ~self.sim.state.done.copy()
        self.seen.append((obs_mask, np.asarray(nodes).copy(), active))
        super().step(nodes)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), decode=st.sampled_from(["greedy", "sample"]),
       horizon=st.sampled_from([3.0, 8.0]))
def test_policy_never_selects_a_masked_node(seed, decode, horizon):
    torch.manual_seed(seed)
    policy = NodeSelector(SMALL)
    env = RecordingEnv(small_instances(3, seed, horizon), np.array([0, 1, 2, 2]))
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        played = play(policy, env, decode, gen)
    assert env.seen, "no decision was taken"
    for mask, nodes, active in env.seen:
        for e in np.flatnonzero(active):
            assert mask[e, nodes[e]], (e, nodes[e])
    assert np.isfinite(played.log_prob.numpy()).all()


def test_masked_nodes_get_minus_infinity(policy, instances):
    env = EVRPEnv(instances)
    obs = env.observe()
    static = torch.tensor(env.static_node_features(), dtype=torch.float32)
    cache = policy.encode(static, env.n_bs)
    logits = policy.logits(cache, torch.tensor(obs.node, dtype=torch.float32),
                           torch.tensor(obs.ev, dtype=torch.float32),
                           torch.from_numpy(obs.selected), torch.from_numpy(obs.mask), env.n_bs)
    mask = torch.from_numpy(obs.mask)
    assert torch.isneginf(logits[~mask]).all()
    assert torch.isfinite(logits[mask]).all()
    assert (logits[mask].abs() <= policy.config.tanh_clip).all()


def test_log_probs_match_a_direct_recomputation(policy, instances):
    env = EVRPEnv(instances, np.repeat(np.arange(len(instances)), 2))
    with torch.no_grad():
        played = play(policy, env, "sample", torch.Generator().manual_seed(3))
    # Replay the chosen nodes decision by decision and sum log-softmax by hand.
    env2 = EVRPEnv(instances, np.repeat(np.arange(len(instances)), 2))
    static = torch.tensor(env2.static_node_features(), dtype=torch.float32)
    cache = policy.encode(static, env2.n_bs)[torch.from_numpy(env2.episode_instance)]
    total = np.zeros(env2.n_episodes)
    with torch.no_grad():
        for step in range(played.actions.shape[0]):
            obs = env2.observe()
            logits = policy.logits(cache, torch.tensor(obs.node, dtype=torch.float32),
                                   torch.tensor(obs.ev, dtype=torch.float32),
                                   torch.from_numpy(obs.selected), torch.from_numpy(obs.mask),
                                   env2.n_bs)
            probs = torch.softmax(logits.double(), -1).numpy()
            for e in range(env2.n_episodes):
                if played.actions[step, e] >= 0:
                    assert played.selected[step, e] == obs.selected[e]
                    total[e] += np.log(probs[e, played.actions[step, e]])
            env2.step(np.maximum(played.actions[step], 0))
    assert env2.all_done
    np.testing.assert_allclose(played.log_prob.numpy(), total, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(env2.metrics(), played.metrics)


def test_log_prob_gradients_match_a_recomputation(policy, instances):
    """play() reuses its observation buffers between decisions; the gradient
    of its summed log-prob must equal that of a recomputation that gives every
    decision fresh tensors."""
    env = EVRPEnv(instances)
    played = play(policy, env, "sample", torch.Generator().manual_seed(2))
    played.log_prob.sum().backward()
    grads = {n: p.grad.clone() for n, p in policy.named_parameters()}
    policy.zero_grad()

    env2 = EVRPEnv(instances)
    static = torch.tensor(env2.static_node_features(), dtype=torch.float32)
    cache = policy.encode(static, env2.n_bs)
    total = torch.zeros(())
    for step in range(played.actions.shape[0]):
        obs = env2.observe()
        logits = policy.logits(cache, torch.tensor(obs.node, dtype=torch.float32),
                               torch.tensor(obs.ev, dtype=torch.float32),
                               torch.from_numpy(obs.selected.copy()),
                               torch.tensor(obs.mask), env2.n_bs)
        logp = torch.log_softmax(logits, -1)
        for e in np.flatnonzero(played.actions[step] >= 0):
            total = total + logp[e, played.actions[step, e]]
        env2.step(np.maximum(played.actions[step], 0))
    total.backward()
    for n, p in policy.named_parameters():
        torch.testing.assert_close(grads[n], p.grad, rtol=1e-4, atol=1e-5, msg=n)


def test_regression_playing_an_env_played_already_is_refused(policy, instances):
    # regression: it returned the earlier metrics, no actions and a log-prob of 0
    env = EVRPEnv(instances)
    with torch.no_grad():
        first = play(policy, env, "greedy")
        with pytest.raises(ValueError, match=r"play: the env has taken \d+ decisions already; "
                                             r"play it from its reset state \(env.reset\(\)\)"):
            play(policy, env, "greedy")
        env.reset()
        np.testing.assert_array_equal(play(policy, env, "greedy").actions, first.actions)


def test_greedy_decoding_is_deterministic_and_takes_the_argmax(policy, instances):
    with torch.no_grad():
        a = play(policy, EVRPEnv(instances), "greedy")
        b = play(policy, EVRPEnv(instances), "greedy")
    np.testing.assert_array_equal(a.actions, b.actions)
    # Replay the decisions, recomputing the masked logits of each: the chosen node is
    # their argmax, and the log-prob is the sum of the largest log-softmax terms.
    env = EVRPEnv(instances)
    static = torch.tensor(env.static_node_features(), dtype=torch.float32)
    total = np.zeros(env.n_episodes)
    decisions = 0
    with torch.no_grad():
        cache = policy.encode(static, env.n_bs)
        for step in range(a.actions.shape[0]):
            obs = env.observe()
            logits = policy.logits(cache, torch.tensor(obs.node, dtype=torch.float32),
                                   torch.tensor(obs.ev, dtype=torch.float32),
                                   torch.from_numpy(obs.selected.copy()),
                                   torch.from_numpy(obs.mask.copy()), env.n_bs)
            assert torch.isneginf(logits[~torch.from_numpy(obs.mask)]).all()
            best = logits.argmax(-1).numpy()
            logp = torch.log_softmax(logits.double(), -1).numpy()
            for e in np.flatnonzero(a.actions[step] >= 0):
                assert a.actions[step, e] == best[e], (step, e)
                assert obs.mask[e, best[e]]
                total[e] += logp[e, best[e]]
                decisions += 1
            env.step(np.maximum(a.actions[step], 0))
    assert env.all_done and decisions > len(instances)
    np.testing.assert_allclose(a.log_prob.numpy(), total, rtol=1e-5, atol=1e-4)


def test_sampling_with_the_same_seed_repeats(policy, instances):
    with torch.no_grad():
        runs = [play(policy, EVRPEnv(instances), "sample", torch.Generator().manual_seed(9))
                for _ in range(2)]
    np.testing.assert_array_equal(runs[0].actions, runs[1].actions)


def test_teacher_forcing_follows_the_saving_rule(policy, instances):
    from evrp_eps.solvers import solve_batch

    with torch.no_grad():
        played = play(policy, EVRPEnv(instances), "teacher")
    saving = [s.metrics.obj for s in solve_batch(instances, "saving")]
    np.testing.assert_allclose(played.obj, saving)
    assert 0.0 <= played.agreement <= 1.0


def test_regression_a_policy_without_parameters_plays(instances):
    # regression: play read the device from the policy's first parameter, so any
    # other policy with the two methods (docs/rl.md) failed with an AttributeError
    # or a bare StopIteration; it plays on the CPU
    class FirstVisitable:  # the lowest visitable node
        def encode(self, static, n_bs):
            return None

        def logits(self, cache, node, ev, selected, mask, n_bs):
            order = -torch.arange(mask.shape[1], dtype=torch.float32)
            return torch.where(mask, order.expand_as(mask), torch.tensor(float("-inf")))

    class Module(torch.nn.Module, FirstVisitable):
        pass

    a = play(FirstVisitable(), EVRPEnv(instances), "greedy")
    b = play(Module(), EVRPEnv(instances), "greedy")
    np.testing.assert_array_equal(a.actions, b.actions)
    assert np.isfinite(a.obj).all()


def test_regression_a_policy_that_forgets_the_mask_is_masked_by_play(instances):
    # teacher forcing scored forbidden nodes too: wrong log-probabilities, no error
    class Uniform:
        def encode(self, static, n_bs):
            return None

        def logits(self, cache, node, ev, selected, mask, n_bs):
            return torch.zeros(mask.shape)

    class UniformMasked(Uniform):
        def logits(self, cache, node, ev, selected, mask, n_bs):
            return torch.zeros(mask.shape).masked_fill(~mask, -torch.inf)

    env = RecordingEnv(instances)
    a = play(Uniform(), env, "teacher")
    b = play(UniformMasked(), EVRPEnv(instances), "teacher")
    # each decision is worth -log(visitable nodes), as the masked policy's
    expected = np.zeros(len(instances))
    for mask, _, active in env.seen:
        expected[active] -= np.log(mask[active].sum(1))
    np.testing.assert_allclose(a.log_prob.numpy(), expected, rtol=1e-5)
    np.testing.assert_allclose(a.log_prob.numpy(), b.log_prob.numpy())


@pytest.mark.parametrize("bad, what", [
    (lambda mask: torch.zeros(mask.shape[0], mask.shape[1] - 1), "Tensor of shape"),
    (lambda mask: np.zeros(mask.shape), "ndarray of shape"),
    (lambda mask: {"logits": 0}, "dict;")])
def test_regression_a_policy_s_logits_of_the_wrong_kind_are_named(instances, bad, what):
    # one column short read as "node 0 is not visitable"; numpy, as a torch error
    class Bad:
        def encode(self, static, n_bs):
            return None

        def logits(self, cache, node, ev, selected, mask, n_bs):
            return bad(mask)

    env = EVRPEnv(instances)
    shape = (env.n_episodes, env.sim.n_nodes)
    with pytest.raises(TypeError, match=rf"play: policy.logits returned {what}.*must be a "
                                        rf"tensor of shape \({shape[0]}, {shape[1]}\)"):
        play(Bad(), env, "greedy")


def test_regression_a_policy_s_encoding_of_the_wrong_kind_is_named(instances):
    # a dict read as "'dict' object has no attribute 'index_select'"
    class Bad:
        def encode(self, static, n_bs):
            return {"nodes": static}

    with pytest.raises(TypeError, match=r"play: policy.encode returned dict; it must be None "
                                        r"or a tensor with one row per instance \(4\)"):
        play(Bad(), EVRPEnv(instances), "greedy")


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_named_configs_play_an_episode(name, instances):
    torch.manual_seed(0)
    policy = NodeSelector(name)
    assert policy.config == CONFIGS[name]
    with torch.no_grad():
        played = play(policy, EVRPEnv(instances[:1]), "greedy")
    assert np.isfinite(played.obj).all()


def test_paper_config_has_the_papers_sizes():
    c = CONFIGS["paper"]
    assert (c.embed_dim, c.n_heads, c.node_layers, c.ev_layers) == (128, 8, 2, 2)
    assert c.inputs == "paper" and not c.static_encoder and c.tanh_clip == 10.0


def test_paper_inputs_ignore_the_relative_features(instances):
    """The paper config reads only SPEC §5 columns: changing another column
    (travel hours, look-ahead) must not change its logits."""
    torch.manual_seed(0)
    policy = NodeSelector(PolicyConfig(embed_dim=16, n_heads=2, ff_dim=32, inputs="paper",
                                       static_encoder=False))
    env = EVRPEnv(instances)
    obs = env.observe()
    args = lambda node, ev: (None, torch.tensor(node, dtype=torch.float32),  # noqa: E731
                             torch.tensor(ev, dtype=torch.float32),
                             torch.from_numpy(obs.selected), torch.from_numpy(obs.mask), env.n_bs)
    base = policy.logits(*args(obs.node, obs.ev))
    node, ev = obs.node.copy(), obs.ev.copy()
    node[..., 6:] += 1.0
    ev[..., 10:] += 1.0
    torch.testing.assert_close(policy.logits(*args(node, ev)), base)
    node[..., 4] += 1.0  # a SPEC §5 input does matter
    assert not torch.allclose(policy.logits(*args(node, ev)), base)


@pytest.mark.parametrize("bad, field", [
    ({"embed_dim": 30, "n_heads": 4}, "embed_dim"),
    ({"inputs": "all"}, "inputs"),
    ({"node_layers": -1}, "node_layers"),
    ({"embed_dim": 0}, "embed_dim"),
])
def test_bad_policy_config_names_the_field(bad, field):
    with pytest.raises(ValueError, match=field):
        PolicyConfig(**bad)


def test_unknown_named_config_lists_the_known_ones():
    with pytest.raises(ValueError, match="fast"):
        NodeSelector("huge")


@pytest.mark.parametrize("name, ev_layers", [("fast", 1), ("paper", 2), ("fast", 0)])
def test_the_selected_evs_row_is_the_full_ev_towers_row(name, ev_layers):
    """The EV tower's last layer is computed for the selected EV only; that row
    must equal the full tower's (float rounding aside), with gradients."""
    torch.manual_seed(3)
    cfg = PolicyConfig.from_dict({**CONFIGS[name].to_dict(), "ev_layers": ev_layers})
    net = NodeSelector(cfg)
    x = torch.randn(4, 9, cfg.embed_dim, requires_grad=True)
    selected = torch.tensor([0, 8, 3, 3])
    full = net.ev_tower(x)[torch.arange(4), selected]
    mine = net._selected_ev(x, selected)
    torch.testing.assert_close(mine, full, rtol=1e-5, atol=1e-5)
    g_full, = torch.autograd.grad(full.sum(), x)
    g_mine, = torch.autograd.grad(mine.sum(), x)
    torch.testing.assert_close(g_mine, g_full, rtol=1e-4, atol=1e-5)


def test_the_node_tower_in_chunks_is_the_whole_tower():
    """Large instances encode their nodes with queries in chunks (memory); the
    embeddings must be the whole tower's (float rounding aside)."""
    torch.manual_seed(4)
    net = NodeSelector("fast").eval()
    x = torch.randn(2, 2500, net.config.embed_dim)
    with torch.no_grad():
        torch.testing.assert_close(net._tower_in_chunks(net.node_tower, x), net.node_tower(x),
                                   rtol=1e-4, atol=1e-5)


def test_compatibilities_without_forming_the_node_embeddings_are_the_direct_ones(instances):
    """The static-encoder policy scores nodes without forming h = cache + MLP(x);
    its logits and their gradients must be those of the direct computation."""
    torch.manual_seed(5)
    net = NodeSelector("fast")
    env = EVRPEnv(instances)
    obs = env.observe()
    n_bs = env.n_bs
    static = torch.tensor(env.static_node_features(), dtype=torch.float32)
    node = torch.tensor(obs.node, dtype=torch.float32)
    ev = torch.tensor(obs.ev, dtype=torch.float32)
    selected = torch.from_numpy(obs.selected)
    mask = torch.from_numpy(obs.mask.copy())
    cache = net.encode(static, n_bs)
    fast = net.logits(cache, node, ev, selected, mask, n_bs)
    h = cache + net._embed_nodes(node, n_bs, net.bs_dynamic, net.cs_dynamic, net.dyn_bs,
                                 net.dyn_cs)
    mine = net._selected_ev(net.embed_ev(ev.index_select(-1, net.ev_cols)), selected)
    q = net.query(torch.cat([mine, h.mean(dim=1)], dim=-1))
    u = torch.einsum("bh,bnh->bn", q, net.key(h)) / net.config.embed_dim ** 0.5
    direct = (net.config.tanh_clip * torch.tanh(u)).masked_fill(~mask, float("-inf"))
    torch.testing.assert_close(fast, direct, rtol=1e-5, atol=1e-5)
    finite = mask
    params = [p for p in net.parameters() if p.requires_grad]
    g_fast = torch.autograd.grad(fast[finite].sum(), params, allow_unused=True,
                                 retain_graph=True)
    g_direct = torch.autograd.grad(direct[finite].sum(), params, allow_unused=True)
    for a, b in zip(g_fast, g_direct):
        if a is None or b is None:
            assert a is None and b is None
        else:
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


def test_regression_a_policy_or_env_of_the_wrong_kind_is_refused_by_name():
    # NodeSelector(3) and EVRPEnv("x"): bare AttributeErrors
    with pytest.raises(TypeError, match="NodeSelector: config = 3 must be a PolicyConfig or "
                                        "the name of one"):
        NodeSelector(3)
    with pytest.raises(TypeError, match="BatchSimulator: instances = 'x' must be"):
        EVRPEnv("x")

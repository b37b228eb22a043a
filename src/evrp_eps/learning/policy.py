"""The learned node selector p(node | state, selected EV).

Two towers of Transformer encoder layers (no positional encoding): one over
the nodes (BSs and CSs, each type with its own linear embedding) and one over
the EVs. The selected EV's query meets every node's key:
``u = clip * tanh(q . k / sqrt(H))``, non-visitable nodes get -inf, softmax.

Two named configurations (:data:`CONFIGS`):

``paper``
    The paper's model: the paper's inputs only, H = 128, 8 heads, L = 2 in both
    towers, the node tower re-run on all features at every decision.
``fast`` (default)
    Same structure, made cheap enough to train on a CPU: the node tower runs
    once per episode on the static node features; at each decision a small
    MLP adds the dynamic features (including the selected EV's travel time
    and one-visit look-ahead, see :mod:`evrp_eps.learning.features`) to those
    embeddings. H = 64, 4 heads. See docs/rl.md for the measurements behind it.
"""

from __future__ import annotations

import math
import torch
from torch import nn

from evrp_eps.learning import features as F
from evrp_eps.learning.config import CONFIGS, PolicyConfig
from evrp_eps.learning.decoding import play


def _columns(cfg: PolicyConfig):
    """(static, dynamic) column lists for BS rows, CS rows and EV columns."""
    if cfg.inputs == "paper":
        bs, cs, ev = F.BS_PAPER, F.CS_PAPER, F.EV_PAPER
    else:
        bs = cs = tuple(range(F.NODE_FEATURES))
        ev = tuple(range(F.EV_FEATURES))
    if cfg.static_encoder:
        split = lambda cols: ([c for c in cols if c in F.NODE_STATIC],  # noqa: E731
                              [c for c in cols if c not in F.NODE_STATIC])
    else:
        split = lambda cols: (list(cols), [])  # noqa: E731
    return split(bs), split(cs), list(ev)


def _tower(cfg: PolicyConfig, layers: int) -> nn.Module:
    if layers == 0:
        return nn.Identity()
    layer = nn.TransformerEncoderLayer(cfg.embed_dim, cfg.n_heads, cfg.ff_dim, dropout=0.0,
                                       batch_first=True)
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


def _layer_rows(layer: nn.TransformerEncoderLayer, rows: torch.Tensor,
                x: torch.Tensor) -> torch.Tensor:
    """An encoder layer's output for the rows ``rows`` (B, R, H) of its input
    ``x`` (B, N, H): their attention over all N rows, then the feed-forward.
    The layers of :func:`_tower`: post-norm, ReLU, no dropout."""
    y = layer.norm1(rows + layer.self_attn(rows, x, x, need_weights=False)[0])
    return layer.norm2(y + layer.linear2(torch.relu(layer.linear1(y))))


CHUNKED_ATTENTION_NODES = 4096
"""Above this many nodes the node tower attends in chunks of queries (memory)."""
ATTENTION_CHUNK = 1024


class NodeSelector(nn.Module):
    """Scores every node for the selected EV; see the module docstring."""

    def __init__(self, config: PolicyConfig | str = "fast"):
        super().__init__()
        if isinstance(config, str):
            if config not in CONFIGS:
                raise ValueError(f"unknown policy config {config!r}; known: {sorted(CONFIGS)}")
            config = CONFIGS[config]
        if not isinstance(config, PolicyConfig):
            raise TypeError(f"NodeSelector: config = {config!r:.60} must be a PolicyConfig or "
                            f"the name of one ({', '.join(sorted(CONFIGS))})")
        self.config = cfg = config
        h = cfg.embed_dim
        (bs_s, bs_d), (cs_s, cs_d), ev_cols = _columns(cfg)
        for name, cols in (("bs_static", bs_s), ("bs_dynamic", bs_d), ("cs_static", cs_s),
                           ("cs_dynamic", cs_d), ("ev_cols", ev_cols)):
            self.register_buffer(name, torch.tensor(cols, dtype=torch.long), persistent=False)
        self.embed_bs = nn.Linear(len(bs_s), h)
        self.embed_cs = nn.Linear(len(cs_s), h)
        self.node_tower = _tower(cfg, cfg.node_layers)
        if cfg.static_encoder:
            self.dyn_bs = nn.Sequential(nn.Linear(len(bs_d), h), nn.ReLU(), nn.Linear(h, h))
            self.dyn_cs = nn.Sequential(nn.Linear(len(cs_d), h), nn.ReLU(), nn.Linear(h, h))
        self.embed_ev = nn.Linear(len(ev_cols), h)
        self.ev_tower = _tower(cfg, cfg.ev_layers)
        self.query = nn.Linear(2 * h, h, bias=False)
        self.key = nn.Linear(h, h, bias=False)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """The paper's initialisation: every weight ~ U(-1/sqrt(d), 1/sqrt(d))
        with d its input size (biases and norms: d = their size)."""
        for p in self.parameters():
            bound = 1.0 / math.sqrt(p.size(-1))
            nn.init.uniform_(p, -bound, bound)

    # ------------------------------------------------------------ encoding
    def _embed_nodes(self, node: torch.Tensor, n_bs: int, bs_cols, cs_cols, bs_lin, cs_lin):
        bs = bs_lin(node[:, :n_bs].index_select(-1, bs_cols))
        cs = cs_lin(node[:, n_bs:].index_select(-1, cs_cols))
        return torch.cat([bs, cs], dim=1)

    def encode(self, static_node: torch.Tensor, n_bs: int) -> torch.Tensor | None:
        """Per-episode node embeddings from the static features (B, N, F), or
        None when the node tower runs at every decision (``static_encoder=False``)."""
        if not self.config.static_encoder:
            return None
        x = self._embed_nodes(static_node, n_bs, self.bs_static, self.cs_static,
                              self.embed_bs, self.embed_cs)
        if x.shape[1] > CHUNKED_ATTENTION_NODES and self.config.node_layers:
            return self._tower_in_chunks(self.node_tower, x)
        return self.node_tower(x)

    def logits(self, cache: torch.Tensor | None, node: torch.Tensor, ev: torch.Tensor,
               selected: torch.Tensor, mask: torch.Tensor, n_bs: int) -> torch.Tensor:
        """(B, N) clipped compatibilities, -inf where ``mask`` is False.

        ``cache``: :meth:`encode` output for these episodes; ``node`` (B, N, F)
        and ``ev`` (B, K, F) features; ``selected`` (B,) EV index; ``mask`` (B, N)."""
        mine = self._selected_ev(self.embed_ev(ev.index_select(-1, self.ev_cols)), selected)
        if self.config.static_encoder:
            u = self._compatibilities(cache, node, mine, n_bs)
        else:
            x = self._embed_nodes(node, n_bs, self.bs_static, self.cs_static,
                                  self.embed_bs, self.embed_cs)
            h = self.node_tower(x)
            q = self.query(torch.cat([mine, h.mean(dim=1)], dim=-1))
            # q . key(h_n) = (q W_k) . h_n: one (B, H) product instead of keying all B x N nodes
            u = torch.einsum("bh,bnh->bn", q @ self.key.weight, h)
        u = u / math.sqrt(self.config.embed_dim)
        u = self.config.tanh_clip * torch.tanh(u)
        return u.masked_fill(~mask, float("-inf"))

    def _compatibilities(self, cache: torch.Tensor, node: torch.Tensor,
                               mine: torch.Tensor, n_bs: int) -> torch.Tensor:
        """(B, N) ``q . key(h_n)`` for node embeddings ``h_n = cache_n + W2 r_n + b2``,
        ``r_n = relu(W1 x_n + b1)`` the dynamic MLP's hidden layer (BS and CS
        rows each their own), without forming ``h``.

        The MLP's last layer is linear, so the query's node mean is
        ``mean(cache) + W2 mean(r) + b2`` (per row type) and
        ``q W_k . h_n = q W_k . cache_n + (q W_k W2) . r_n + q W_k . b2``: one
        (B, H) x (H, H) product instead of an H x H layer on every node at every
        decision (most of the decoding time on 10,000-node instances). The same
        function as forming ``h``, up to float rounding."""
        parts = []
        for rows, cols, mlp in ((node[:, :n_bs], self.bs_dynamic, self.dyn_bs),
                                (node[:, n_bs:], self.cs_dynamic, self.dyn_cs)):
            first, last = mlp[0], mlp[2]
            parts.append((torch.relu(first(rows.index_select(-1, cols))), last))
        n = node.shape[1]
        mean = cache.mean(dim=1)
        for r, last in parts:
            mean = mean + (r.sum(dim=1) @ last.weight.T + r.shape[1] * last.bias) / n
        w = self.query(torch.cat([mine, mean], dim=-1)) @ self.key.weight  # (B, H)
        u = [torch.einsum("bh,bnh->bn", w @ last.weight, r) + (w @ last.bias)[:, None]
             for r, last in parts]
        return torch.einsum("bh,bnh->bn", w, cache) + torch.cat(u, dim=1)

    @staticmethod
    def _tower_in_chunks(tower: nn.Module, x: torch.Tensor) -> torch.Tensor:
        """``tower(x)`` with each layer's queries taken ``ATTENTION_CHUNK`` rows at a
        time: the same result (float rounding aside), but attention weights of
        ``ATTENTION_CHUNK x N`` per head instead of ``N x N`` (2 GB at 11,000 nodes)."""
        for layer in tower.layers:
            out = []
            for lo in range(0, x.shape[1], ATTENTION_CHUNK):
                out.append(_layer_rows(layer, x[:, lo:lo + ATTENTION_CHUNK], x))
            x = torch.cat(out, dim=1)
        return x

    def _selected_ev(self, x: torch.Tensor, selected: torch.Tensor) -> torch.Tensor:
        """(B, H) EV-tower output of the selected EV of each episode, for EV
        embeddings ``x`` (B, K, H). The last layer is computed for that EV's row
        only (its attention over all K EVs, then its feed-forward): the other rows'
        outputs are never used, and on fleets of a thousand EVs the full layer,
        K x K attention at every decision, was most of the decoding time."""
        rows = torch.arange(x.shape[0], device=x.device)
        if self.config.ev_layers == 0:
            return x[rows, selected]
        layers = self.ev_tower.layers
        for layer in layers[:-1]:
            x = layer(x)
        return _layer_rows(layers[-1], x[rows, selected][:, None], x)[:, 0]

    def forward(self, env, decode: str = "greedy", generator: torch.Generator | None = None):
        """Play every episode of ``env`` (see :func:`decoding.play`); a forward
        over whole episodes, so that DDP sees one forward per backward."""
        return play(self, env, decode, generator)

    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

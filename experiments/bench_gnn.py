"""Does a graph library earn its place in ``gnn_ac``? Dense batched torch against torch-geometric.

    python experiments/bench_gnn.py [--repeat 3] [--threads 1]

The costly part of the GVis&Comm-style actor is the candidate attention: every legal
next waypoint of every UAV attends over all K users (B x N x D x K links). Our graphs
are complete bipartite and of fixed size (every candidate sees every user, D padded to
the graph's largest degree), which is the case dense tensors are made for. This bench
times one forward + backward of that attention, at a PPO minibatch (B = 500
transitions) and a collection step (B = 20), three ways:

- ``dense``: ``UAVUserGNN.attend`` as ``gnn_ac`` runs it;
- ``pyg_scatter``: the same function on an edge list with torch-geometric's
  ``softmax`` and ``scatter`` (checked equal to ``dense`` before timing);
- ``pyg_transformer``: torch-geometric's own ``TransformerConv`` with edge features
  (a close relative of our layer, not the same function): what a user of the library
  would reach for first.

Prints one row per (B, D) with milliseconds per forward + backward and the ratio to
dense. torch-geometric is optional (``pip install torch-geometric``); without it only
the dense column is printed.
"""

from __future__ import annotations

import argparse

import torch

from rl_uav.learners.gnn_ac import UAVUserGNN

from bench_channel import rate_per_s  # run as a script: experiments/ is on sys.path


def best_ms(fn, repeat: int) -> float:
    """Best-of-``repeat`` milliseconds per call, after a warm-up (bench_channel's timer)."""
    return 1e3 / rate_per_s(fn, 1, repeat)


def case(b: int, n: int, d: int, k: int, h: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    gnn = UAVUserGNN(h, horizon=50)
    query = torch.randn(b, n, h, generator=g, requires_grad=True)
    keys = torch.randn(b, k, h, generator=g, requires_grad=True)
    values = torch.randn(b, k, h, generator=g, requires_grad=True)
    nb_gain_db = -100.0 + 10.0 * torch.randn(b, n, d, k, generator=g)
    nb_position = torch.rand(b, n, d, 2, generator=g)
    users = torch.rand(b, k, 3, generator=g)
    gain, dist = UAVUserGNN.edges(nb_gain_db, nb_position, users)
    return gnn, query, keys, values, gain, dist


def dense_forward(gnn, query, keys, values, gain, dist):
    return gnn.attend(query, keys, values, gain, dist, gnn.edge_score_c, gnn.edge_value_c)


def edge_list(b: int, n: int, d: int, k: int):
    """Row r = (b, n, d) of the candidates; every row linked to the K users of its batch item."""
    rows = torch.arange(b * n * d)
    dst = rows.repeat_interleave(k)
    src = (rows // (n * d)).repeat_interleave(k) * k + torch.arange(k).repeat(b * n * d)
    return src, dst


def pyg_scatter_forward(gnn, query, keys, values, gain, dist, src, dst):
    from torch_geometric.utils import scatter, softmax

    b, n, d, k = gain.shape
    h = query.shape[-1]
    q_row = query.reshape(b * n, h).repeat_interleave(d, 0)  # one query per candidate row
    kf, vf = keys.reshape(b * k, h), values.reshape(b * k, h)
    g_e, d_e = gain.reshape(-1), dist.reshape(-1)
    w_s = gnn.edge_score_c.weight[0]
    score = (q_row[dst] * kf[src]).sum(-1) * gnn.scale + g_e * w_s[0] + d_e * w_s[1] + gnn.edge_score_c.bias[0]
    w = softmax(score, dst, num_nodes=b * n * d)
    mixed = scatter(w.unsqueeze(-1) * vf[src], dst, dim=0, dim_size=b * n * d, reduce="sum")
    edge_mean = scatter(w.unsqueeze(-1) * torch.stack([g_e, d_e], -1), dst, dim=0, dim_size=b * n * d, reduce="sum")
    return (mixed + gnn.edge_value_c(edge_mean)).view(b, n, d, h)


def pyg_transformer(h: int):
    from torch_geometric.nn import TransformerConv

    return TransformerConv((h, h), h, heads=1, edge_dim=2, root_weight=False)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1: one job per core, as sweeps run)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    try:
        import torch_geometric  # noqa: F401

        have_pyg = True
    except ImportError:
        have_pyg = False
    n, k, h = 3, 100, 64
    print(f"candidate attention, forward + backward, N={n} UAVs, K={k} users, H={h}, {args.threads} thread(s); best of {args.repeat}")
    head = "| B | D | links | dense [ms] |" + (" pyg_scatter [ms] | x dense | pyg_transformer [ms] | x dense |" if have_pyg else "")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for b, d in [(20, 9), (20, 55), (500, 9), (500, 55)]:
        gnn, query, keys, values, gain, dist = case(b, n, d, k, h)

        def run_dense():
            dense_forward(gnn, query, keys, values, gain, dist).sum().backward()

        t_dense = best_ms(run_dense, args.repeat)
        row = f"| {b} | {d} | {b * n * d * k:,} | {t_dense:.1f} |"
        if have_pyg:
            src, dst = edge_list(b, n, d, k)
            with torch.no_grad():
                same = torch.allclose(pyg_scatter_forward(gnn, query, keys, values, gain, dist, src, dst),
                                      dense_forward(gnn, query, keys, values, gain, dist), rtol=1e-4, atol=1e-4)
            if not same:
                raise SystemExit("pyg_scatter and dense disagree: the comparison would be meaningless")

            def run_scatter():
                pyg_scatter_forward(gnn, query, keys, values, gain, dist, src, dst).sum().backward()

            conv = pyg_transformer(h)
            x_src, x_dst = values.reshape(b * k, h), query.reshape(b * n, h).repeat_interleave(d, 0)
            edge_attr = torch.stack([gain.reshape(-1), dist.reshape(-1)], -1)
            edge_index = torch.stack([src, dst])

            def run_transformer():
                conv((x_src, x_dst), edge_index, edge_attr).sum().backward()

            t_s, t_t = best_ms(run_scatter, args.repeat), best_ms(run_transformer, args.repeat)
            row += f" {t_s:.1f} | {t_s / t_dense:.1f} | {t_t:.1f} | {t_t / t_dense:.1f} |"
        print(row, flush=True)


if __name__ == "__main__":
    main()

"""The trainer-host update (PER-D2MQN, batch 64) in PyTorch eager, for tools/bench/update_bench.sh.

Same work as `trainer-host bench`: a dueling 28-64-128 -> V(1), A(5) network, a target copy,
a replay buffer of random transitions in one preallocated [N, 59] tensor (s | s' | a | r |
gamma(1-d)), proportional prioritized sampling from a sum tree (alpha 0.6) with importance
weights, the Munchausen target (alpha 0.9, tau 0.03, l0 -1) from the target network over s and s'
in one call, the IS-weighted squared TD loss, Adam (lr 2.5e-4), and |TD| read back into the tree.
Prints one line: `pytorch: ... us/update (median)`. Run with one intra-op thread.
"""

import argparse
import random
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

STATE = 28
ROW = 2 * STATE + 3


class SumTree:
    """Sum and min over p^alpha (OpenAI baselines' SegmentTree, written as a heap array)."""

    def __init__(self, capacity):
        self.leaves = 1
        while self.leaves < capacity:
            self.leaves *= 2
        self.sum = [0.0] * (2 * self.leaves)
        self.min = [float("inf")] * (2 * self.leaves)

    def set(self, i, value):
        node = i + self.leaves
        self.sum[node] = value
        self.min[node] = value
        node //= 2
        while node >= 1:
            self.sum[node] = self.sum[2 * node] + self.sum[2 * node + 1]
            self.min[node] = min(self.min[2 * node], self.min[2 * node + 1])
            node //= 2

    def find_prefix(self, mass):
        node = 1
        while node < self.leaves:
            left = 2 * node
            if self.sum[left] > mass:
                node = left
            else:
                mass -= self.sum[left]
                node = left + 1
        return node - self.leaves


class Dueling(nn.Module):
    def __init__(self):
        super().__init__()
        self.l1 = nn.Linear(STATE, 64)
        self.l2 = nn.Linear(64, 128)
        self.v = nn.Linear(128, 1)
        self.a = nn.Linear(128, 5)

    def forward(self, x):
        h = F.relu(self.l2(F.relu(self.l1(x))))
        a = self.a(h)
        return self.v(h) + a - a.mean(-1, keepdim=True)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--updates", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--fill", type=int, default=50_000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--tensor-only",
        action="store_true",
        help="leave out the Python sum tree: uniform indices from torch.randint, weights 1, no "
        "priority write-back (the libtorch work of the update alone)",
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(3)
    rng = random.Random(3)

    batch, alpha, eps, beta, gamma = 64, 0.6, 1e-6, 0.5, 0.99
    m_alpha, tau, l0 = 0.9, 0.03, -1.0
    capacity = 1_000_000
    online, target = Dueling(), Dueling()
    target.load_state_dict(online.state_dict())
    opt = torch.optim.Adam(online.parameters(), lr=2.5e-4)

    data = torch.empty(capacity, ROW)
    tree = SumTree(capacity)
    fill = args.fill
    data[:fill, : 2 * STATE] = torch.rand(fill, 2 * STATE)
    data[:fill, 2 * STATE] = torch.randint(0, 5, (fill,)).float()
    data[:fill, 2 * STATE + 1] = torch.rand(fill) * 10 - 5
    data[:fill, 2 * STATE + 2] = torch.where(torch.rand(fill) < 0.01, 0.0, gamma)
    for i in range(fill):
        tree.set(i, 1.0)
    max_priority = 1.0

    def td_errors(slots):
        """Munchausen TD errors q(s, a) - y of the stored rows `slots` (docs/SPEC.md section 6, Eq. 9)."""
        rows = data.index_select(0, slots)
        s, s2 = rows[:, :STATE], rows[:, STATE : 2 * STATE]
        a = rows[:, 2 * STATE : 2 * STATE + 1].long()
        r, disc = rows[:, 2 * STATE + 1 : 2 * STATE + 2], rows[:, 2 * STATE + 2 :]
        with torch.no_grad():
            q_both = target(torch.cat([s, s2]))
            q_s, q_next = q_both[:batch], q_both[batch:]
            tau_log_pi_s = tau * F.log_softmax(q_s / tau, -1)
            tau_log_pi_next = tau * F.log_softmax(q_next / tau, -1)
            pi_next = (tau_log_pi_next / tau).exp()
            bonus = m_alpha * tau_log_pi_s.gather(1, a).clamp(l0, 0.0)
            soft_v = (pi_next * (q_next - tau_log_pi_next)).sum(-1, keepdim=True)
            y = r + bonus + disc * soft_v
        return online(s).gather(1, a) - y

    def update_tensor_only():
        delta = td_errors(torch.randint(0, fill, (batch,)))
        loss = delta.square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        delta.detach().abs().view(-1).tolist()
        return loss.item()

    def update():
        nonlocal max_priority
        total = tree.sum[1]
        slots = [min(tree.find_prefix(rng.random() * total), fill - 1) for _ in range(batch)]
        max_w = (fill * tree.min[1] / total) ** -beta
        weights = torch.tensor(
            [(fill * tree.sum[s + tree.leaves] / total) ** -beta / max_w for s in slots]
        ).view(batch, 1)
        delta = td_errors(torch.tensor(slots))
        loss = (weights * delta.square()).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        abs_td = delta.detach().abs().view(-1).tolist()
        for slot, td in zip(slots, abs_td):
            p = td + eps
            tree.set(slot, p**alpha)
            max_priority = max(max_priority, p)
        return loss.item()

    step = update_tensor_only if args.tensor_only else update
    for _ in range(200):
        step()
    means = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        for _ in range(args.updates):
            step()
        means.append((time.perf_counter() - t) * 1e6 / args.updates)
    print(
        f"pytorch {torch.__version__}{' tensor-only' if args.tensor_only else ''}: "
        f"algo per-d2mqn batch {batch} threads {args.threads} "
        f"updates {args.repeats}x{args.updates}: {statistics.median(means):.1f} us/update "
        f"(median), {min(means):.1f} us/update (best)"
    )


if __name__ == "__main__":
    main()

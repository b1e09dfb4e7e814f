"""The squeeze and mimic networks in eager PyTorch, timed the way
`agent bench` times them: the README's ratio between the two.

Used only for that comparison. Run with the project's venv (scripts/setup):

    .venv/bin/python agent/reference/bench_torch.py --profile cpu --threads 2
"""
import argparse
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class Block(nn.Module):
    def __init__(self, cin, cout, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return F.relu(y + (x if self.down is None else self.down(x)))


class ResNet(nn.Module):
    def __init__(self, blocks, width, cin, out):
        super().__init__()
        base = max(1, round(64 * width / 8)) * 8
        self.conv1 = nn.Conv2d(cin, base, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(base)
        layers, c = [], base
        for i, n in enumerate(blocks):
            co = base << i
            for b in range(n):
                layers.append(Block(c, co, (1 if i == 0 else 2) if b == 0 else 1))
                c = co
        self.layers = nn.Sequential(*layers)
        self.fc = nn.Linear(c * 3, out)

    def forward(self, x):
        x = F.max_pool2d(F.relu(self.bn1(self.conv1(x))), 3, 2, 1)
        x = F.avg_pool2d(self.layers(x), 2, 2)
        return self.fc(torch.flatten(x, 1))


def mlp(cin):
    return nn.Sequential(nn.Linear(cin, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU())


def branch(n):
    return nn.Sequential(nn.Linear(512, 256), nn.ReLU(), nn.Linear(256, 256), nn.Dropout(0.5), nn.ReLU(), nn.Linear(256, n))


class Net(nn.Module):
    def __init__(self, squeeze, blocks, width):
        super().__init__()
        self.squeeze = squeeze
        if squeeze:
            self.p = ResNet(blocks, width, 6, 512)
            self.i = mlp(3)
        else:
            self.p = ResNet(blocks, width, 3, 512)
            self.i = ResNet(blocks, width, 3, 128)
        self.m = mlp(1)
        self.joint = nn.Linear(768, 512)
        self.joint2 = nn.Linear(640, 512)
        self.branches = nn.ModuleList([branch(3) for _ in range(4)])
        self.speed = branch(1)

    def forward(self, x, speed, ints=None):
        if self.squeeze:
            img = F.one_hot(x.long(), 6).permute(0, 3, 1, 2).float()
            p, i = self.p(img), self.i(ints)
        else:
            img = x.float() / 255.0
            p, i = self.p(img), self.i(img)
        m = self.m(speed.unsqueeze(1) / 12.0)
        j = F.relu(self.joint(torch.cat([p, m, i], 1)))
        j2 = F.relu(self.joint2(torch.cat([p, i], 1)))
        return torch.stack([b(j) for b in self.branches], 1), self.speed(j2).squeeze(1), p, m, i


def loss(out, ctrl, br, speed, emb):
    branches, sp, p, m, i = out
    w = torch.tensor([0.5, 0.45, 0.05])
    mask = F.one_hot(br, 4).float()
    n = branches.shape[0]
    l = (((branches - ctrl.unsqueeze(1)).abs() * w).sum(-1) * mask).sum() * 0.95 / n
    l = l + (sp - speed / 12).abs().sum() * 0.05 / (n * n)
    if emb is not None:
        sq = lambda a, b: (a - b).pow(2).sum(1).mean()
        l = l + 0.067 * (0.43 * sq(p, emb[0]) + 0.14 * sq(m, emb[1]) + 0.43 * sq(i, emb[2]))
    return l


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", choices=["cpu", "paper"], default="cpu")
    ap.add_argument("--batch", type=int)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=5)
    ap.add_argument("--autocast", action="store_true", help="bf16 CPU autocast for the training step")
    ap.add_argument("--channels-last", action="store_true", help="channels-last weights and RGB input")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    blocks, width, batch = ([2, 2, 2, 2], 0.25, 32) if a.profile == "cpu" else ([3, 4, 6, 3], 1.0, 120)
    n = a.batch or batch
    print(f"PyTorch {torch.__version__}, profile {a.profile}, batch {n}, {torch.get_num_threads()} threads, "
          f"autocast {a.autocast}, channels-last {a.channels_last}")
    print(f"{'network':<9} {'train step (ms)':>16} {'batch-1 (ms)':>14} {'batch-1 fps':>12}")
    for squeeze in (True, False):
        net = Net(squeeze, blocks, width)
        if a.channels_last:
            net = net.to(memory_format=torch.channels_last)
        opt = torch.optim.Adam(net.parameters(), lr=2e-4)
        x = torch.randint(0, 6, (n, 88, 200), dtype=torch.uint8) if squeeze else torch.randint(0, 256, (n, 3, 88, 200), dtype=torch.uint8)
        if a.channels_last and not squeeze:
            x = x.contiguous(memory_format=torch.channels_last)
        speed = torch.rand(n) * 10
        ints = torch.rand(n, 3)
        ctrl, br = torch.rand(n, 3), torch.randint(0, 4, (n,))
        emb = None if squeeze else (torch.rand(n, 512), torch.rand(n, 128), torch.rand(n, 128))
        times = []
        for k in range(a.iters + 2):
            t = time.perf_counter()
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=a.autocast):
                out = net(x, speed, ints)
            l = loss(tuple(o.float() for o in out), ctrl, br, speed, emb)
            opt.zero_grad()
            l.backward()
            opt.step()
            if k >= 2:
                times.append((time.perf_counter() - t) * 1e3)
        train = statistics.median(times)
        net.eval()
        times = []
        with torch.no_grad():
            for k in range(a.iters * 4 + 5):
                t = time.perf_counter()
                net(x[:1], speed[:1], ints[:1])
                if k >= 5:
                    times.append((time.perf_counter() - t) * 1e3)
        inf = statistics.median(times)
        print(f"{'Squeeze' if squeeze else 'Mimic':<9} {train:>16.1f} {inf:>14.2f} {1e3 / inf:>12.1f}")


if __name__ == "__main__":
    main()

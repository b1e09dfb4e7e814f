"""Would the mimic network drive faster as one grouped network?

The mimic network runs two ResNets of the same shape on the same image
(the perception and the intentions backbones). Folded for driving, they
could be one network of twice the channels: a shared stem (the two stems'
filters side by side) and `groups=2` in every later convolution, so half
the libtorch calls. This times the pair against that twin, eval mode, at
the CPU profile's shape (ResNet18 at a quarter width, 88x200, batch-norms
folded into biased convolutions), and checks that both give the same
output. README, "Learned drivers in lockstep", has what it measured.

    .venv/bin/python agent/reference/twin_resnet.py --threads 2 --batch 32
    .venv/bin/python agent/reference/twin_resnet.py --nchw
"""
import argparse
import time

import torch
import torch.nn.functional as F

BASE = 16  # the first stage's channels at a quarter width


def weights(cout, cin, k, layout):
    w = (torch.randn(cout, cin, k, k) * 0.1).contiguous(memory_format=layout)
    return w, torch.randn(cout) * 0.1


def resnet18(layout):
    """A folded ResNet18: the stem, then 4 stages of 2 basic blocks."""
    net = {"stem": weights(BASE, 3, 7, layout), "blocks": []}
    cin = BASE
    for stage in range(4):
        width = BASE << stage
        for b in range(2):
            stride = 2 if stage > 0 and b == 0 else 1
            down = weights(width, cin, 1, layout) if stride != 1 or cin != width else None
            net["blocks"].append({
                "c1": weights(width, cin, 3, layout),
                "c2": weights(width, width, 3, layout),
                "stride": stride,
                "down": down,
            })
            cin = width
    return net


def forward(net, x, groups=1):
    x = F.relu(F.conv2d(x, *net["stem"], stride=2, padding=3))
    x = F.max_pool2d(x, 3, 2, 1)
    for b in net["blocks"]:
        y = F.relu(F.conv2d(x, *b["c1"], stride=b["stride"], padding=1, groups=groups))
        y = F.conv2d(y, *b["c2"], stride=1, padding=1, groups=groups)
        skip = x
        if b["down"] is not None:
            skip = F.conv2d(x, *b["down"], stride=b["stride"], groups=groups)
        x = F.relu_(y + skip)
    return F.avg_pool2d(x, 2, 2)


def twin(a, b, layout):
    """The pair as one network: each layer's filters stacked, a's first."""
    def cat(u, v):
        return torch.cat([u[0], v[0]]).contiguous(memory_format=layout), torch.cat([u[1], v[1]])

    blocks = []
    for u, v in zip(a["blocks"], b["blocks"]):
        blocks.append({
            "c1": cat(u["c1"], v["c1"]),
            "c2": cat(u["c2"], v["c2"]),
            "stride": u["stride"],
            "down": None if u["down"] is None else cat(u["down"], v["down"]),
        })
    return {"stem": cat(a["stem"], b["stem"]), "blocks": blocks}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--iters", type=int, default=20)
    ap.add_argument("--sittings", type=int, default=3)
    ap.add_argument("--nchw", action="store_true", help="NCHW instead of channels-last")
    args = ap.parse_args()
    torch.manual_seed(0)
    torch.set_num_threads(args.threads)
    layout = torch.contiguous_format if args.nchw else torch.channels_last
    a, b = resnet18(layout), resnet18(layout)
    t = twin(a, b, layout)
    x = torch.rand(args.batch, 3, 88, 200).contiguous(memory_format=layout)
    with torch.no_grad():
        pair = torch.cat([forward(a, x), forward(b, x)], 1)
        one = forward(t, x, groups=2)
        diff = (pair - one).abs().max().item()
        print(f"largest difference {diff:.3g}, bit for bit: {torch.equal(pair, one)}")
        runs = [
            ("pair", lambda: (forward(a, x), forward(b, x))),
            ("twin", lambda: forward(t, x, groups=2)),
        ]
        for _ in range(args.sittings):
            for name, f in runs:
                for _ in range(3):
                    f()
                t0 = time.perf_counter()
                for _ in range(args.iters):
                    f()
                dt = (time.perf_counter() - t0) / args.iters
                ms = dt * 1e3
                print(f"{name}: {ms:.1f} ms per batch, {ms / args.batch:.2f} ms per frame")


if __name__ == "__main__":
    main()

"""How hard the first layer of a freshly initialised backbone is pushed.

Res-NM's quarter-width ResNet50 stalled at the loss of a driver that does
not turn where CILRS's quarter-width ResNet18 learnt (README, "Res-NM did
not learn with the original's init"). This builds both backbones in eager
PyTorch with the init `agent::model::resnet` gives them (convolutions
normal(0, sqrt(2/(k*k*out))), batch norms at weight 1 and bias 0, the fc
Xavier-uniform with bias 0.1; with --zero-residual each block's last batch
norm at weight 0), runs one training-mode pass over a batch of random
88x200 images against random targets, and prints the gradient norm of the
stem's convolution against the fc's, with the RMS of every block's output.

    .venv/bin/python agent/reference/init_sensitivity.py
    .venv/bin/python agent/reference/init_sensitivity.py --zero-residual
"""
import argparse
import math

import torch
import torch.nn as nn

BASE = 16  # the first stage's channels at a quarter width
OUT = 640  # Res-NM's embedding: 512 perception + 128 intentions


def conv(cin, cout, k, stride):
    c = nn.Conv2d(cin, cout, k, stride, k // 2, bias=False)
    nn.init.normal_(c.weight, 0.0, math.sqrt(2.0 / (k * k * cout)))
    return c


def bn(c, gamma=1.0):
    b = nn.BatchNorm2d(c)
    nn.init.constant_(b.weight, gamma)
    return b


class Block(nn.Module):
    """A basic block (3x3, 3x3) or a bottleneck (1x1, 3x3, 1x1 to 4x)."""

    def __init__(self, cin, width, stride, bottleneck, zero_residual):
        super().__init__()
        cout = width * (4 if bottleneck else 1)
        shapes = (
            [(cin, width, 1, 1), (width, width, 3, stride), (width, cout, 1, 1)]
            if bottleneck
            else [(cin, width, 3, stride), (width, width, 3, 1)]
        )
        last = len(shapes) - 1
        self.convs = nn.ModuleList(conv(*s) for s in shapes)
        self.bns = nn.ModuleList(
            bn(s[1], 0.0 if zero_residual and k == last else 1.0) for k, s in enumerate(shapes)
        )
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(conv(cin, cout, 1, stride), bn(cout))

    def forward(self, x):
        y = x
        for k, (c, b) in enumerate(zip(self.convs, self.bns)):
            y = b(c(y))
            if k < len(self.convs) - 1:
                y = y.relu()
        return (y + (x if self.down is None else self.down(x))).relu()


def resnet(blocks, bottleneck, zero_residual):
    layers = [conv(3, BASE, 7, 2), bn(BASE), nn.ReLU(), nn.MaxPool2d(3, 2, 1)]
    cin = BASE
    for stage, n in enumerate(blocks):
        width = BASE << stage
        for b in range(n):
            stride = 2 if stage > 0 and b == 0 else 1
            layers.append(Block(cin, width, stride, bottleneck, zero_residual))
            cin = width * (4 if bottleneck else 1)
    fc = nn.Linear(cin * 3, OUT)  # layer4 is C x 3 x 7, pooled to C x 1 x 3
    nn.init.xavier_uniform_(fc.weight)
    nn.init.constant_(fc.bias, 0.1)
    return nn.Sequential(*layers, nn.AvgPool2d(2), nn.Flatten(), fc)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--zero-residual", action="store_true")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    for name, blocks, bottleneck in [
        ("ResNet18 (1/4 width)", [2, 2, 2, 2], False),
        ("ResNet50 (1/4 width)", [3, 4, 6, 3], True),
    ]:
        torch.manual_seed(a.seed)
        net = resnet(blocks, bottleneck, a.zero_residual).train()
        rms = []
        for m in net:
            if isinstance(m, Block):
                m.register_forward_hook(lambda _m, _i, out: rms.append(out.pow(2).mean().sqrt().item()))
        x = torch.rand(a.batch, 3, 88, 200)
        y = net(x)
        ((y - torch.randn_like(y)) ** 2).mean().backward()
        stem, fc = net[0].weight.grad.norm().item(), net[-1].weight.grad.norm().item()
        print(f"{name}: {sum(p.numel() for p in net.parameters()):,} parameters; "
              f"|grad conv1| {stem:.3g}, |grad fc| {fc:.3g}, ratio {stem / fc:.1f}")
        print("  block output RMS:", " ".join(f"{r:.1f}" for r in rms))


if __name__ == "__main__":
    main()

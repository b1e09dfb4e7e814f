"""Data-parallel training on samdrive's data with PyTorch's own DDP.

A small conditional imitation network (RGB + speed -> steer, throttle,
brake, one head per command, as the paper's networks branch) trained on a
``sim collect`` directory through ``samdrive.Dataset``, one process per
GPU (or per CPU group with gloo), launched by ``torchrun``:

    torchrun --nproc_per_node 2 examples/ddp_train.py --data data/train --steps 1000
    # on GPUs: --backend nccl (one GPU per process, picked by LOCAL_RANK)

Every process reads its own shard of the frames (``DistributedSampler``),
gradients are averaged by DDP, and rank 0 writes ``OUT/ddp.pt`` and one
JSON line per logged step to ``OUT/ddp.jsonl``. The network is an example
of the pattern, not the paper's: for the paper's networks use
``agent train`` (``--device cuda`` for the paper profile).
"""

import argparse
import json
import os
import pathlib

import torch
import torch.distributed as dist
import torch.nn as nn
import torch.nn.functional as F
from torch.nn.parallel import DistributedDataParallel as DDP

import samdrive

# CARLA's command codes in branch order: follow, left, right, straight
# (reach-goal frames drive with the follow branch, as in the original).
BRANCH = {2: 0, 3: 1, 4: 2, 5: 3, 0: 0}


class Cil(nn.Module):
    """RGB + speed -> one (steer, throttle, brake) head per command."""

    def __init__(self, width=16):
        super().__init__()
        w = width
        self.conv = nn.Sequential(
            nn.Conv2d(3, w, 5, 2, 2), nn.ReLU(),
            nn.Conv2d(w, 2 * w, 3, 2, 1), nn.ReLU(),
            nn.Conv2d(2 * w, 4 * w, 3, 2, 1), nn.ReLU(),
            nn.AdaptiveAvgPool2d(1), nn.Flatten(),
        )
        self.speed = nn.Linear(1, w)
        self.heads = nn.Linear(5 * w, 4 * 3)

    def forward(self, rgb, speed, command):
        h = torch.cat([self.conv(rgb), F.relu(self.speed(speed[:, None] / 10.0))], 1)
        out = self.heads(h).view(-1, 4, 3)
        return out[torch.arange(len(command)), command]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True, help="a sim collect directory")
    p.add_argument("--out", default="runs/ddp", help="where rank 0 writes")
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--batch", type=int, default=32, help="per process")
    p.add_argument("--lr", type=float, default=2e-4)
    p.add_argument("--backend", default="gloo", choices=["gloo", "nccl"])
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()

    dist.init_process_group(a.backend)
    rank, world = dist.get_rank(), dist.get_world_size()
    torch.manual_seed(a.seed)
    device = torch.device("cpu")
    if a.backend == "nccl":
        device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0)))
        torch.cuda.set_device(device)
    frames = samdrive.Dataset(a.data).torch()
    sampler = torch.utils.data.distributed.DistributedSampler(
        frames, num_replicas=world, rank=rank, shuffle=True, seed=a.seed)
    loader = torch.utils.data.DataLoader(frames, batch_size=a.batch, sampler=sampler,
                                         drop_last=True)
    model = DDP(Cil().to(device), device_ids=[device] if device.type == "cuda" else None)
    opt = torch.optim.Adam(model.parameters(), lr=a.lr)
    out = pathlib.Path(a.out)
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        log = open(out / "ddp.jsonl", "w")
    step, epoch, seen = 0, 0, 0
    while step < a.steps:
        sampler.set_epoch(epoch)
        for b in loader:
            cmd = torch.tensor([BRANCH[int(c)] for c in b["command"]], device=device)
            pred = model(b["rgb"].to(device), b["speed"].to(device), cmd)
            loss = F.l1_loss(pred, b["controls"].to(device))
            opt.zero_grad()
            loss.backward()
            opt.step()
            seen += len(cmd)
            step += 1
            # The mean loss over all processes, for the log.
            mean = loss.detach().clone()
            dist.all_reduce(mean)
            if rank == 0:
                rec = {"step": step, "loss": mean.item() / world, "frames": seen * world}
                log.write(json.dumps(rec) + "\n")
                log.flush()
                print(f"step {step}/{a.steps} loss {rec['loss']:.4f}", flush=True)
            if step == a.steps:
                break
        epoch += 1
    if rank == 0:
        tmp = out / "ddp.pt.tmp"
        torch.save(model.module.state_dict(), tmp)
        os.replace(tmp, out / "ddp.pt")
        log.close()
    dist.destroy_process_group()


if __name__ == "__main__":
    main()

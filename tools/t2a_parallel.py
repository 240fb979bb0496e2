"""Device choice and data-parallel training (torchrun + DistributedDataParallel) for tools/train_tracks.py and
tools/train_residual.py.

Without torchrun (no WORLD_SIZE, or WORLD_SIZE 1) a run is one process on --device and nothing here talks to other
processes. Under `torchrun --nproc_per_node K` every process (rank) trains the same model on its own batches; DDP
averages the gradients, so the weights (and the EMA, updated from them) stay identical on every rank. Rank 0
decides when to stop (the time budget) and tells the others at every step, so all ranks leave the loop after the
same step (a rank that stops alone would leave the others waiting in the gradient all-reduce forever).
"""

import argparse
import os

import torch
import torch.distributed as dist

# Ranks > 0 draw their batches from streams this far from rank 0's (rank 0 keeps the single-process streams); far
# enough that runs at neighbouring --seed values (the continued runs use 1, 2, 3) do not share a stream.
RANK_SEED_STRIDE = 1000


def add_arguments(parser):
    parser.add_argument("--device", default="cpu",
                        help="cpu (default), cuda or cuda:N; under torchrun 'cuda' is cuda:LOCAL_RANK")
    parser.add_argument("--dist-backend", choices=("gloo", "nccl"),
                        help="torchrun's process-group backend (default: nccl on CUDA, gloo on CPU)")
    # Test hook: after training every rank compares its weights and EMA with rank 0's (exit 1 if any differ).
    parser.add_argument("--check-replicas", action="store_true", help=argparse.SUPPRESS)


def parse_device(text, local_rank=None):
    """'cpu', 'cuda', 'cuda:N' -> torch.device; plain 'cuda' under torchrun is cuda:LOCAL_RANK. ValueError (with
    the reason) for other names and for CUDA where this torch has none."""
    try:
        device = torch.device(text)
    except RuntimeError:
        raise ValueError("unknown device (expected cpu, cuda or cuda:N)") from None
    if device.type == "cpu":
        return device
    if device.type != "cuda":
        raise ValueError("not supported (expected cpu, cuda or cuda:N)")
    if not torch.cuda.is_available():
        why = "this torch is built without CUDA" if torch.version.cuda is None else "no CUDA device is visible"
        raise ValueError(f"CUDA is not available ({why}, torch {torch.__version__})")
    index = device.index if device.index is not None else (local_rank or 0)
    if index >= torch.cuda.device_count():
        raise ValueError(f"cuda:{index} does not exist ({torch.cuda.device_count()} CUDA devices)")
    return torch.device("cuda", index)


class Parallel:
    """This process's place in the run: rank, world size, device. Joins torchrun's process group when
    WORLD_SIZE > 1 (torchrun also sets RANK, LOCAL_RANK, MASTER_ADDR and MASTER_PORT)."""

    def __init__(self, device_text, backend=None):
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        distributed = self.world > 1
        self.rank = int(os.environ["RANK"]) if distributed else 0
        local_rank = int(os.environ.get("LOCAL_RANK", "0")) if distributed else None
        self.device = parse_device(device_text, local_rank)
        if distributed:
            if self.device.type == "cuda":
                torch.cuda.set_device(self.device)
            backend = backend or ("nccl" if self.device.type == "cuda" else "gloo")
            dist.init_process_group(backend, init_method="env://")

    @property
    def distributed(self):
        return self.world > 1

    @property
    def main(self):
        """Rank 0 (the only rank of a single-process run): logs, writes the outputs, evaluates."""
        return self.rank == 0

    def log(self, text):
        if self.main:
            print(text, flush=True)

    def stream_seed(self, seed):
        return seed + RANK_SEED_STRIDE * self.rank

    def wrap(self, module):
        """DDP around module (the whole loss computation) when distributed, else module itself."""
        if not self.distributed:
            return module
        ids = [self.device.index] if self.device.type == "cuda" else None
        return torch.nn.parallel.DistributedDataParallel(module, device_ids=ids)

    def barrier(self):
        if self.distributed:
            dist.barrier()

    def stop(self, rank0_says):
        """Rank 0's decision to stop, the same on every rank."""
        if not self.distributed:
            return rank0_says
        flag = torch.tensor([1 if rank0_says else 0], dtype=torch.int32, device=self.device)
        dist.broadcast(flag, 0)
        return bool(flag.item())

    def replicas_differ(self, named_tensors):
        """Compares every tensor exactly with rank 0's copy -> (names differing on this rank, number of differing
        tensors over all ranks)."""
        if not self.distributed:
            return [], 0
        differ = []
        for name, t in named_tensors:
            theirs = t.detach().clone()
            dist.broadcast(theirs, 0)
            if not torch.equal(theirs, t.detach()):
                differ.append(name)
        total = torch.tensor([len(differ)], dtype=torch.int64, device=self.device)
        dist.all_reduce(total)
        return differ, int(total.item())

    def close(self):
        if self.distributed:
            dist.destroy_process_group()


def check_replicas(par, prog, model, ema):
    """--check-replicas: 0 when the weights and the EMA are identical on every rank, else 1 (names printed)."""
    named = [("weights " + k, v) for k, v in model.state_dict().items()]
    named += [("ema " + k, v) for k, v in ema.shadow.items()]
    differ, total = par.replicas_differ(named)
    for name in differ:
        print(f"{prog}: rank {par.rank}: {name} differs from rank 0's", flush=True)
    if par.main:
        print(f"{prog}: replicas {'differ' if total else 'identical'}: {len(named)} tensors on {par.world} ranks "
              f"({total} differ)", flush=True)
    return 1 if total else 0

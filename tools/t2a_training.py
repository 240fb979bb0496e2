"""The training loop that tools/train_tracks.py and tools/train_residual.py share: AdamW with an optional linear
warm-up, gradient clipping at 1.0, an EMA of the weights, a wall-clock (or step) budget that every rank of a
data-parallel run stops at together (t2a_parallel), and one progress line every --log-every steps.
"""
import time

import torch


class EMA:
    """Exponential moving average of a model's state, warmed up as min(decay, (1 + k) / (10 + k)) at update k."""

    def __init__(self, model, decay):
        self.decay = decay
        self.shadow = {k: v.detach().clone().float() for k, v in model.state_dict().items()}
        self.updates = 0

    @torch.no_grad()
    def update(self, model):
        self.updates += 1
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))
        for k, v in model.state_dict().items():
            if v.dtype.is_floating_point:
                self.shadow[k].mul_(d).add_(v.detach(), alpha=1 - d)
            else:
                self.shadow[k].copy_(v)


def train_loop(args, par, model, loss_step):
    """Optimises `model` until args.minutes or args.max_steps (0: none) -> (ema, steps, samples over all ranks,
    losses, seconds).

    loss_step() draws a batch and returns (loss, note): the loss to minimise and a short text for the progress line
    (empty for none). args: lr, ema, batch, minutes, max_steps, log_every and, optionally, warmup (steps of linear
    learning-rate warm-up; 0 or absent: none).
    """
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=0.0)
    ema = EMA(model, args.ema)
    warmup = getattr(args, "warmup", 0)
    per_step = args.batch * par.world
    budget = args.minutes * 60.0
    t0 = time.time()
    step, seen, avg = 0, 0, None
    last_t, last_seen = t0, 0
    losses = []
    while not par.stop(time.time() - t0 >= budget or (args.max_steps and step >= args.max_steps)):
        loss, note = loss_step()
        if warmup > 0:
            for group in opt.param_groups:
                group["lr"] = args.lr * min(1.0, (step + 1) / warmup)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        ema.update(model)
        step += 1
        seen += per_step
        lv = loss.item()
        losses.append(lv)
        avg = lv if avg is None else 0.98 * avg + 0.02 * lv
        if par.main and (step % args.log_every == 0 or step == 1):
            now = time.time()
            rate = (seen - last_seen) / max(now - last_t, 1e-9)
            last_t, last_seen = now, seen
            left = budget - (now - t0)
            if args.max_steps:
                left = min(left, (args.max_steps - step) * per_step / max(rate, 1e-9))
            extra = f", {note}" if note else ""
            print(f"step {step:6d}  loss {lv:.4f} (avg {avg:.4f}{extra})  {rate:6.1f} samples/s  elapsed "
                  f"{(now - t0) / 60:5.1f} min  ETA {max(left, 0) / 60:5.1f} min", flush=True)
    return ema, step, seen, losses, time.time() - t0

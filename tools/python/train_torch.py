"""Trains mocap-retarget's network in PyTorch, on one CPU, one GPU or several (torchrun):
the same network, loss, Adam and shuffle as `mocap train`, on the same dataset folders, into
the same checkpoint format, which `mocap retarget --model` and `mocap eval --model` load.

    pip install torch safetensors numpy
    python3 tools/python/train_torch.py DATASET [DATASET ...] --out model.safetensors [--device cuda]
    torchrun --nproc_per_node=8 tools/python/train_torch.py DATASET ... --out model.safetensors --device cuda

Options as `mocap train`'s: --epochs, --batch (the global batch: each of N processes takes
1/N of it, and DistributedDataParallel averages their gradients, so the step is the one a
single process would take), --lr, --lr-end, --noise-cm, --hold, --seed, --widths, --kernel,
--max-windows, --leave-out, --resume (a checkpoint of either trainer: weights, Adam's
moments, the position in the epoch, the schedule). Denoising draws the same corruption in distribution as `mocap
train`, from torch's generator: a denoising run resumed in the other trainer goes on with
other draws.
--adam fused (default; PyTorch's fastest) or single (the single-tensor path, whose arithmetic
mocap-nn follows step for step). --steps N stops after N steps (a test); --log FILE writes each
step's losses as JSON lines.
"""
import argparse, gc, json, os, sys, time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import torch
import torch.distributed as dist
from mocap_torch import (Datasets, Retargeter, corrupt, cosine_rate, epoch_order, input_noise, load_checkpoint,
                         loss_counts, save_checkpoint, training_loss)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("datasets", nargs="+")
    p.add_argument("--out", required=True)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--lr-end", type=float, help="half a cosine from --lr down to this by the last epoch")
    p.add_argument("--noise-cm", type=float, default=0.0, help="denoising: inputs corrupted by noise up to this RMS")
    p.add_argument("--hold", type=float, default=0.0, help="denoising: the chance a frame repeats the one before")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--widths", default="64,128,256")
    p.add_argument("--kernel", type=int, default=7)
    p.add_argument("--max-windows", type=int)
    p.add_argument("--leave-out", action="append", default=[], metavar="TEXT",
                   help="leave out the windows of every clip whose path contains TEXT (repeatable)")
    p.add_argument("--resume")
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int)
    p.add_argument("--adam", choices=["fused", "single"], default="fused")
    p.add_argument("--steps", type=int, help="stop after this many steps")
    p.add_argument("--log", help="each step's losses as JSON lines")
    a = p.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)

    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    device = torch.device(a.device)
    if world > 1:
        backend = "nccl" if device.type == "cuda" else "gloo"
        dist.init_process_group(backend)
        if device.type == "cuda":
            device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
            torch.cuda.set_device(device)
        if a.batch % world:
            sys.exit(f"--batch {a.batch} does not split over {world} processes")

    data = Datasets(a.datasets, a.max_windows, a.leave_out)
    adam_config = {"learning_rate": a.lr, "beta1": 0.9, "beta2": 0.999, "epsilon": 1e-8}
    state = {"seed": a.seed, "epoch": 0, "batch_in_epoch": 0, "global_step": 0, "batch_size": a.batch,
             "loss_weights": {"reconstruction": 1.0, "smoothness": 0.2}}
    moments = None
    if a.resume:
        model, meta, moments = load_checkpoint(a.resume, device)
        if "stats" in meta and not same_stats(json.loads(meta["stats"]), json.loads(data.stats_json())):
            sys.exit(f"{a.resume} was trained on other data (its feature statistics differ)")
        if "training" in meta:
            state = json.loads(meta["training"])
    else:
        torch.manual_seed(a.seed)
        widths = tuple(int(w) for w in a.widths.split(","))
        model = Retargeter(data.frames, data.channels, 5, widths, a.kernel).to(device)
    weights = state["loss_weights"]
    # As `mocap train`: this run's flags set the denoising and the schedule (over its
    # epochs), resumed or not.
    state["corruption"] = ({"noise": input_noise(data.stats["x_std"], a.noise_cm), "hold": a.hold}
                           if a.noise_cm > 0 or a.hold > 0 else None)
    state["schedule"] = ({"start": a.lr, "end": a.lr_end, "steps": a.epochs * -(-len(data.training) // a.batch)}
                         if a.lr_end is not None else None)
    fused = a.adam == "fused"
    optimizer = torch.optim.Adam(model.parameters(), lr=a.lr, betas=(0.9, 0.999), eps=1e-8,
                                 fused=fused, foreach=False if not fused else None)
    if moments is not None:
        step = json.loads(meta["adam"])["step"]
        for name, param in model.named_parameters():
            m, v = moments[name]
            optimizer.state[param] = {"step": torch.tensor(float(step), device=device if fused else "cpu"),
                                      "exp_avg": m.to(device).clone(), "exp_avg_sq": v.to(device).clone()}
    trained = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    log = open(a.log, "w") if a.log and rank == 0 else None
    if rank == 0:
        print(f"training {sum(t.numel() for t in model.parameters())} parameters on {len(data.training)} windows "
              f"({len(data.validation)} for validation: {len(data.held_out)} of actions held out, "
              f"{len(data.other)} of the actions trained on), batch {a.batch}, {world} process(es) on {device.type}, "
              f"Adam {a.adam}", file=sys.stderr)
    steps = 0
    start = time.time()
    validation = None  # of the last epoch run here
    while state["epoch"] < a.epochs:
        order = epoch_order(state["seed"], state["epoch"], len(data.training))
        batches = [order[i:i + a.batch] for i in range(0, len(order), a.batch)]
        epoch_start, windows, sums = time.time(), 0, [0.0, 0.0, 0.0]
        while state["batch_in_epoch"] < len(batches):
            if a.steps is not None and steps >= a.steps:
                break
            indices = batches[state["batch_in_epoch"]]
            # This process's share of the global batch; DDP averages the shares' gradients.
            share = indices[rank::world] if world > 1 else indices
            rows = [data.training[i] for i in share]
            x, y, z = (t.to(device, non_blocking=True) for t in data.batch(rows))
            x = corrupt(x, state.get("corruption"), state["seed"], state["global_step"], rank, world)
            if state.get("schedule") is not None:
                for group in optimizer.param_groups:
                    group["lr"] = cosine_rate(state["schedule"], state["global_step"])
            # The whole batch's denominators, times the processes DDP averages over: the
            # shares' gradients then add up to the whole batch's.
            n_mse, n_smooth = loss_counts(data.real_frames([data.training[i] for i in indices]), data.channels)
            counts = (n_mse / world, n_smooth / world)
            optimizer.zero_grad(set_to_none=True)
            total, mse, smooth = training_loss(trained(x, z), y, weights["reconstruction"], weights["smoothness"],
                                               data.real_frames(rows), counts)
            total.backward()
            optimizer.step()
            losses = torch.stack([total.detach(), mse.detach(), smooth.detach()])
            if world > 1:
                dist.all_reduce(losses)
                losses /= world
            losses = losses.tolist()
            state["batch_in_epoch"] += 1
            state["global_step"] += 1
            windows += len(indices)
            sums = [s + l * len(indices) for s, l in zip(sums, losses)]
            if log:
                log.write(json.dumps({"step": state["global_step"], "total": losses[0], "reconstruction": losses[1],
                                      "smoothness": losses[2]}) + "\n")
                log.flush()
            steps += 1
        if state["batch_in_epoch"] < len(batches):
            break  # stopped by --steps: the checkpoint below keeps the position
        state["epoch"] += 1
        state["batch_in_epoch"] = 0
        validation = evaluate(model, data, a.batch, weights, device)
        if rank == 0:
            save_checkpoint(a.out, model, data.stats_json(), (optimizer, adam_config), state)
            groups = ", ".join(f"{name} {loss:.5f}" for name, loss in (("actions held out", validation["held_out"]),
                               ("actions trained on", validation["other"])) if loss is not None)
            print(f"epoch {state['epoch']}: training loss {sums[0] / max(windows, 1):.5f}, validation loss "
                  f"{validation['pooled']:.5f}{f' ({groups})' if groups else ''}, "
                  f"{windows / (time.time() - epoch_start):.0f} windows/s; saved {a.out}", file=sys.stderr)
    if rank == 0:
        save_checkpoint(a.out, model, data.stats_json(), (optimizer, adam_config), state)
        report = {"checkpoint": a.out, "steps": state["global_step"], "epochs": state["epoch"],
                  "seconds": time.time() - start, "device": str(device), "processes": world,
                  "training_windows": len(data.training), "left_out": a.leave_out}
        if validation is not None:
            report["validation_loss"] = validation["pooled"]
            report["validation_held_out"] = {"windows": len(data.held_out), "loss": validation["held_out"]}
            report["validation_other"] = {"windows": len(data.other), "loss": validation["other"]}
        print(json.dumps(report))
    if world > 1:
        # Every rank leaves together, and DDP's reducer (which holds the process group and
        # gloo's worker threads) is freed before the group is destroyed: left to interpreter
        # shutdown, gloo's threads could be torn down mid-run and abort the process.
        dist.barrier()
        del trained
        gc.collect()
        dist.destroy_process_group()


def same_stats(a, b):
    """Whether two checkpoints' feature statistics are the same float32 values (mocap-nn writes
    each in its shortest float32 form, this script as the float64 of the float32)."""
    import numpy as np
    return a.keys() == b.keys() and all(
        np.array_equal(np.asarray(a[k], dtype=np.float32), np.asarray(b[k], dtype=np.float32)) for k in a)


@torch.no_grad()
def evaluate(model, data, batch, weights, device):
    """The mean loss over the validation windows (forward passes only), as `mocap train`: of
    each group (None for an empty one), and of both together."""
    def mean(group):
        total = 0.0
        for i in range(0, len(group), batch):
            rows = group[i:i + batch]
            x, y, z = (t.to(device) for t in data.batch(rows))
            loss, _, _ = training_loss(model(x, z), y, weights["reconstruction"], weights["smoothness"],
                                       data.real_frames(rows))
            total += loss.item() * len(rows)
        return total / len(group) if group else None
    held_out, other = mean(data.held_out), mean(data.other)
    pooled = sum(len(g) * l for g, l in ((data.held_out, held_out), (data.other, other)) if l is not None)
    return {"pooled": pooled / len(data.validation) if data.validation else 0.0, "held_out": held_out,
            "other": other}


if __name__ == "__main__":
    main()

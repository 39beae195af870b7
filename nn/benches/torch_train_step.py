"""PyTorch on the same network, batch and thread count as `cargo bench -p mocap-nn --bench
train_step`: one training step (forward, backward, Adam) with PyTorch's default Adam, with
`Adam(fused=True)` (its fastest on a CPU) and, with --compile, under `torch.compile`;
forward + backward alone, forward at batch 1 and 32, peak memory.

    pip install torch safetensors numpy
    python3 nn/benches/torch_train_step.py [--steps N] [--threads 2] [--compile] [--forward-only] [--compare target/nn-bench]

With --compare FOLDER (written by the Rust bench's --out), it also loads mocap-nn's checkpoint
into the module and checks that PyTorch computes the same output for the same input.
"""
import argparse, json, resource, statistics, sys, time, os

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../tools/python"))
import torch
from mocap_torch import Retargeter, training_loss


def timed(fn, steps):
    fn()  # warm-up
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--compare")
    p.add_argument("--compile", action="store_true", help="also time the step under torch.compile")
    p.add_argument("--forward-only", action="store_true",
                   help="the forward figures alone, to alternate with the Rust bench's --forward-only")
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    model = Retargeter()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, "
          f"{sum(t.numel() for t in model.parameters())} parameters")

    if a.compare:
        from safetensors.torch import load_file
        state = {k: v for k, v in load_file(os.path.join(a.compare, "initial.safetensors")).items()
                 if not k.startswith("optimizer.")}
        model.load_state_dict(state)
        sample = load_file(os.path.join(a.compare, "sample.safetensors"))
        with torch.no_grad():
            out = model(sample["x"], sample["z"])
        diff = (out - sample["output"]).abs().max().item()
        scale = sample["output"].abs().max().item()
        print(f"mocap-nn checkpoint loaded; output differs from mocap-nn's by at most {diff:.3g} "
              f"(largest value {scale:.3g})")
        assert diff <= 1e-4 * max(scale, 1.0), "outputs differ"

    b = 32
    x, y = torch.randn(b, 240, 69), torch.randn(b, 240, 69)
    z = torch.rand(b, 5) + 0.8
    loss = lambda out: training_loss(out, y)[0]

    for fb in (1, 32):
        with torch.no_grad():
            ms = timed(lambda: model(x[:fb], z[:fb]), a.steps)
        print(f"forward, batch {fb:>2}: {ms:8.1f} ms (median of {a.steps})")
    if a.forward_only:
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"peak memory: {peak:.0f} MiB")
        return

    def forward_backward():
        model.zero_grad(set_to_none=True)
        loss(model(x, z)).backward()

    print(f"forward + backward, batch 32: {timed(forward_backward, a.steps):8.1f} ms")

    # The decoder alone at batch 1, forward and backward to its input: the latent optimizer's
    # inner loop.
    latent = model.encode(x[:1], z[:1]).detach().requires_grad_(True)
    target = y[:1]

    def decoder_pass():
        latent.grad = None
        ((model.decode(latent) - target) ** 2).mean().backward()

    print(f"decoder forward + backward, batch 1: {timed(decoder_pass, a.steps):8.1f} ms")

    configurations = [("default Adam", {}), ("Adam(fused=True)", {"fused": True})]
    for name, options in configurations:
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-4, betas=(0.9, 0.999), **options)

        def step():
            optimizer.zero_grad(set_to_none=True)
            loss(model(x, z)).backward()
            optimizer.step()

        print(f"training step, batch 32, {name}: {timed(step, a.steps):8.1f} ms")
    if a.compile:
        compiled = torch.compile(model)
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-4, betas=(0.9, 0.999), fused=True)

        def compiled_step():
            optimizer.zero_grad(set_to_none=True)
            loss(compiled(x, z)).backward()
            optimizer.step()

        compiled_step()  # compiles
        print(f"training step, batch 32, torch.compile + Adam(fused=True): {timed(compiled_step, a.steps):8.1f} ms")
    print(f"peak memory: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()

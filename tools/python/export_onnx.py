"""Exports a mocap-nn checkpoint to ONNX for game runtimes: the whole network, (x, z) ->
output, standardized windows in and out, the batch dynamic. With --check SAMPLE (a
.safetensors file with x, z and output, as mocap-nn computed them), onnxruntime runs the
exported model on x and z and prints the largest difference from output and the largest
output value.

    pip install torch safetensors onnx onnxruntime
    python3 tools/python/export_onnx.py model.safetensors model.onnx [--check sample.safetensors]

The checkpoint's feature statistics go into the ONNX metadata (`stats`, JSON) with its
`config`: standardize X with x_mean / x_std before the network, and multiply the output by
y_std and add y_mean after it.
"""
import argparse, os, sys, warnings

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import torch
from mocap_torch import load_checkpoint


def main():
    p = argparse.ArgumentParser()
    p.add_argument("checkpoint")
    p.add_argument("out")
    p.add_argument("--check")
    a = p.parse_args()
    model, meta, _ = load_checkpoint(a.checkpoint)
    model.eval()
    c = model.config
    x = torch.zeros(1, c["frames"], c["channels"])
    z = torch.ones(1, c["ratios"])
    temporary = a.out + f".partial-{os.getpid()}"
    # The TorchScript exporter needs no onnxscript; PyTorch now calls it legacy, and it works.
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    torch.onnx.export(model, (x, z), temporary, input_names=["x", "z"], output_names=["output"],
                      dynamic_axes={"x": {0: "batch"}, "z": {0: "batch"}, "output": {0: "batch"}},
                      opset_version=17, dynamo=False)
    import onnx
    exported = onnx.load(temporary)
    for key in ("config", "stats"):
        if key in meta:
            entry = exported.metadata_props.add()
            entry.key, entry.value = key, meta[key]
    onnx.save(exported, temporary)
    os.replace(temporary, a.out)
    if a.check:
        import numpy as np
        import onnxruntime
        from safetensors.numpy import load_file
        sample = load_file(a.check)
        session = onnxruntime.InferenceSession(a.out, providers=["CPUExecutionProvider"])
        (out,) = session.run(None, {"x": sample["x"], "z": sample["z"]})
        print(float(np.abs(out - sample["output"]).max()), float(np.abs(sample["output"]).max()))


if __name__ == "__main__":
    main()

"""The paper's network (Jang et al. 2018, Table 1) as a PyTorch module with the tensor names
and layouts mocap-nn uses, so that a mocap-nn checkpoint loads into it:

    from safetensors.torch import load_file
    state = {k: v for k, v in load_file("model.safetensors").items()
             if not k.startswith("optimizer.")}
    model = Retargeter(**json.loads(safe_open(...).metadata()["config"])); model.load_state_dict(state)

Windows are (batch, frames, channels), as the paper writes them (240 x 69); the convolutions
run on the transposed (batch, channels, frames). The bottleneck is flattened time-major
(frame by frame, channels within a frame), as mocap-nn flattens it.
"""
import torch
from torch import nn


class Retargeter(nn.Module):
    def __init__(self, frames=240, channels=69, ratios=5, widths=(64, 128, 256), kernel=7):
        super().__init__()
        w1, w2, w3 = widths
        pad = kernel // 2
        conv = lambda i, o: nn.Conv1d(i, o, kernel, padding=pad)
        self.latent_frames, self.width = frames // 8, w3
        self.encoder = nn.ModuleDict({"conv1": conv(channels, w1), "conv2": conv(w1, w2), "conv3": conv(w2, w3)})
        self.latent = nn.ModuleDict({"dense": nn.Linear(self.latent_frames * w3 + ratios, self.latent_frames * w3)})
        self.decoder = nn.ModuleDict({"conv1": conv(w3, w3), "conv2": conv(w3, w2), "conv3": conv(w2, w1), "conv4": conv(w1, channels)})

    def encode(self, x, z):
        h = x.transpose(1, 2)
        for name in ("conv1", "conv2", "conv3"):
            h = nn.functional.max_pool1d(torch.relu(self.encoder[name](h)), 2)
        flat = h.transpose(1, 2).flatten(1)  # time-major, as mocap-nn
        dense = nn.functional.elu(self.latent["dense"](torch.cat([flat, z], dim=1)))
        return dense.view(-1, self.latent_frames, self.width)

    def decode(self, latent):
        h = latent.transpose(1, 2)
        for name in ("conv1", "conv2", "conv3"):
            h = nn.functional.interpolate(torch.relu(self.decoder[name](h)), scale_factor=2, mode="nearest")
        return self.decoder["conv4"](h).transpose(1, 2)

    def forward(self, x, z):
        return self.decode(self.encode(x, z))


def training_loss(output, target, reconstruction=1.0, smoothness=0.2):
    mse = ((output - target) ** 2).mean()
    smooth = ((output[:, 1:] - output[:, :-1]) ** 2).mean()
    return reconstruction * mse + smoothness * smooth

"""The risk network (thesis section 5.3.2): an MLP [512, 256, 128] with ReLU and a sigmoid output, predicting the
probability q_hat that the learned backup's rollout after an action collides; its file; and `RiskEstimator`, the
batched inference on the scene's device that the risk shield (`shields.risk`) calls.

A network file (`torch.save` of a dict) describes itself: `kind` "shieldbench-risk-network", `network` (action |
state), `scene`, `joints`, `obstacles` (the sizes of the state's parts), `hidden`, `state_dict`, the inputs'
normalisation (`mean`, `std` from the training data), the dataset's provenance (`dataset`: its meta without the
chunk list) and the training's settings and held-out metrics (`training`, `metrics`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from benchmark.risk.features import NETWORK_OF, NETWORKS, StateObserver, check_variant, input_size, network_inputs

HIDDEN = (512, 256, 128)  # thesis section 5.3.2 / FACTS: MLP [512, 256, 128]
KIND = "shieldbench-risk-network"
COMMITTED = Path(__file__).resolve().parents[2] / "results" / "risk"


def default_network(scene: str, network: str) -> Path:
    """The committed network of a scene (`shieldbench risk train`): results/risk/<scene>-<network>/network.pt."""
    return COMMITTED / f"{scene}-{network}" / "network.pt"


class RiskMLP(nn.Module):
    """x -> sigmoid(MLP((x - mean) / std)); `logits` without the sigmoid (for the cross-entropy)."""

    def __init__(self, size: int, hidden=HIDDEN, mean=None, std=None):
        super().__init__()
        layers, width = [], size
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, 1))
        self.mlp = nn.Sequential(*layers)
        self.register_buffer("mean", torch.zeros(size) if mean is None else torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.ones(size) if std is None else torch.as_tensor(std, dtype=torch.float32))

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp((x - self.mean) / self.std).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logits(x))


def save(path: Path, model: RiskMLP, network: str, scene: str, joints: int, obstacles: int, dataset: dict,
         training: dict, metrics: dict):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"kind": KIND, "network": network, "scene": scene, "joints": int(joints), "obstacles": int(obstacles),
                "hidden": list(HIDDEN), "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
                "dataset": dataset, "training": training, "metrics": metrics}, path)


def load(path: Path, device: str = "cpu") -> tuple[RiskMLP, dict]:
    """(model on `device`, in eval mode; the file's description). A file that is not a risk network is a
    ValueError naming it."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"risk network: no file {path} (train one: shieldbench risk train)")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # noqa: BLE001 - any unreadable file is the same error for the user
        raise ValueError(f"risk network {path}: not readable as a risk network file ({err})") from None
    if not isinstance(blob, dict) or blob.get("kind") != KIND:
        raise ValueError(f"risk network {path}: not a {KIND} file")
    size = input_size(blob["network"], blob["joints"], blob["obstacles"])
    model = RiskMLP(size, tuple(blob["hidden"]))
    model.load_state_dict(blob["state_dict"])
    model.to(device).eval()
    meta = {k: v for k, v in blob.items() if k != "state_dict"}
    return model, meta


class RiskEstimator:
    """`estimator(now, action, after) -> q_hat` (W,) float32 Warp array on the scene's device, for the variant's
    inputs (`benchmark.risk.features.network_inputs`). The network file must be the variant's network (action for
    A, state for B1/B2a/B2b) trained in this scene."""

    def __init__(self, path, scene, variant: str):
        import warp as wp

        from scenes.arrays import share_torch_stream

        self.variant = check_variant(variant)
        network = NETWORK_OF[variant]
        self.path = Path(path) if path else default_network(scene.name, network)
        share_torch_stream(scene.device)
        torch_device = "cpu" if not scene.device.is_cuda else f"cuda:{scene.device.ordinal}"
        self.model, self.meta = load(self.path, torch_device)
        obstacles = 0 if scene.moving is None else scene.moving.observation_size
        expected = (network, scene.name, scene.num_joints, obstacles)
        got = (self.meta["network"], self.meta["scene"], self.meta["joints"], self.meta["obstacles"])
        if got != expected:
            raise ValueError(f"risk network {self.path}: a {got[0]} network for scene {got[1]} ({got[2]} joints, "
                             f"{got[3]} obstacle inputs); variant {variant} in scene {scene.name} needs a {network} "
                             f"network with {expected[2]} joints and {expected[3]} obstacle inputs")
        self.observe = StateObserver(scene.limits, scene.device)
        self._wp = wp

    def __call__(self, now: tuple, action, after: tuple):
        x = network_inputs(self.variant, self.observe, now, action, after)
        with torch.inference_mode():
            risk = self.model(x).float().contiguous()
        return self._wp.from_torch(risk)


def predict(model: RiskMLP, x: np.ndarray, batch: int = 65536) -> np.ndarray:
    """q_hat for inputs x (n, size) on the CPU, float64."""
    out = []
    with torch.inference_mode():
        for i in range(0, x.shape[0], batch):
            out.append(model(torch.from_numpy(x[i:i + batch])).double().numpy())
    return np.concatenate(out) if out else np.zeros(0)


__all__ = ["HIDDEN", "NETWORKS", "RiskEstimator", "RiskMLP", "default_network", "load", "predict", "save"]

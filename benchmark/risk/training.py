"""Supervised training of the risk networks (thesis section 5.3.2): binary classification of the backup rollout's
outcome q with a cross-entropy, false negatives (a colliding action judged harmless) weighted higher and tuples
with q = 1 drawn more often, as the thesis does against the classes' imbalance.

- The action network learns q from (s_t, a_t) (variant A's inputs); the state network from the true s_{t+1}
  (variant B2b's inputs), and B1 and B2a feed it approximations of s_{t+1} at run time (section 5.4).
- Held out: every tenth chunk of the dataset (chunks 9, 19, ...; chunks are independent environments, so no
  held-out tuple shares a trajectory with a training one); with fewer than 10 chunks, a seeded tenth of the tuples.
- Several datasets (e.g. a random agent's and a trained agent's, `benchmark.risk.dataset`'s `agent`) train one
  network together when they share the scene, horizon, checks and backup policy; each is split as above, and the
  held-out metrics are reported over all and per dataset.
- Reported on the held-out tuples at the threshold 0.5, for every variant its network answers: accuracy,
  precision and recall on q = 1, the ROC AUC, and the share of q = 1.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from benchmark.risk import dataset as risk_dataset
from benchmark.risk import network as risk_network
from benchmark.risk.features import NETWORK_OF, NETWORKS, TRAINED_ON, VARIANTS, dataset_inputs


@dataclasses.dataclass(frozen=True)
class RiskTrainConfig:
    epochs: int = 20
    batch: int = 4096
    learning_rate: float = 1e-3
    positive_weight: float = 2.0  # the cross-entropy's weight of q = 1 (false negatives cost more)
    positive_share: float = 0.3  # the share of q = 1 in the drawn batches (oversampling)
    seed: int = 0


def split(meta: dict, n_points: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(train, held_out) index arrays into the dataset's concatenated tuples (see the module's docstring)."""
    numbers = sorted(int(k) for k in meta["chunks"])
    sizes = [meta["chunks"][str(k)]["points"] for k in numbers]
    if len(numbers) >= 10:
        chunk_of = np.repeat(np.array(numbers), sizes)
        held = chunk_of % 10 == 9
    else:
        held = np.zeros(n_points, bool)
        held[np.random.default_rng(seed).permutation(n_points)[: max(1, n_points // 10)]] = True
    return np.nonzero(~held)[0], np.nonzero(held)[0]


def scores(label: np.ndarray, risk: np.ndarray, threshold: float = 0.5) -> dict:
    """Accuracy, precision and recall on q = 1 at `threshold`, the ROC AUC, the share of q = 1."""
    label = label.astype(bool)
    pred = risk > threshold
    tp, fp, fn = int((pred & label).sum()), int((pred & ~label).sum()), int((~pred & label).sum())
    pos, neg = int(label.sum()), int((~label).sum())
    order = np.argsort(risk, kind="mergesort")
    ranks = np.empty(len(risk))
    ranks[order] = np.arange(1, len(risk) + 1)
    auc = (ranks[label].sum() - pos * (pos + 1) / 2) / (pos * neg) if pos and neg else float("nan")
    return {"accuracy": float((pred == label).mean()), "precision": tp / (tp + fp) if tp + fp else float("nan"),
            "recall": tp / (tp + fn) if tp + fn else float("nan"), "auc": float(auc),
            "positive_share": pos / max(len(label), 1), "points": int(len(label)), "threshold": threshold}


def fit(x: np.ndarray, y: np.ndarray, cfg: RiskTrainConfig, progress=None) -> risk_network.RiskMLP:
    """Train a RiskMLP on inputs x (n, size), labels y (n,) in {0, 1}, on the CPU."""
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    mean, std = x.mean(axis=0), x.std(axis=0) + 1e-6
    model = risk_network.RiskMLP(x.shape[1], mean=mean, std=std)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate)
    xt, yt = torch.from_numpy(x), torch.from_numpy(y.astype(np.float32))
    pos = y.astype(bool)
    share = pos.mean()
    if 0 < share < 1:  # per-tuple draw weights that make q = 1 a `positive_share` of the batches
        weights = np.where(pos, cfg.positive_share / share, (1 - cfg.positive_share) / (1 - share))
    else:
        weights = np.ones(len(y))
    weights = torch.from_numpy(weights)
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=torch.tensor(cfg.positive_weight))
    steps = max(1, len(y) // cfg.batch)
    for epoch in range(cfg.epochs):
        model.train()
        idx = torch.multinomial(weights, steps * cfg.batch, replacement=True, generator=gen).view(steps, cfg.batch)
        total = 0.0
        for b in idx:
            opt.zero_grad()
            loss = loss_fn(model.logits(xt[b]), yt[b])
            loss.backward()
            opt.step()
            total += float(loss.detach())
        if progress is not None:
            progress(epoch + 1, cfg.epochs, total / steps)
    model.eval()
    return model


def folders(data_dirs) -> list[Path]:
    """One dataset folder or several, as a list."""
    return [Path(d) for d in ([data_dirs] if isinstance(data_dirs, (str, Path)) else data_dirs)]


def load_datasets(data_dirs, seed: int = 0) -> tuple[dict, list[dict], np.ndarray, np.ndarray, np.ndarray]:
    """(arrays, metas, train index, held-out index, source) of one or several dataset folders, concatenated in
    order (source: each tuple's folder, 0, 1, ...); a clear error where they differ in what labels a tuple (scene,
    horizon, checks per step, backup policy)."""
    dirs = folders(data_dirs)
    if not dirs:
        raise ValueError("risk training: no dataset folder given")
    metas = [risk_dataset.read_meta(d) for d in dirs]
    for d, m in zip(dirs[1:], metas[1:]):
        differ = [k for k in ("scene", "horizon", "samples", "backup_sha1") if m.get(k) != metas[0].get(k)]
        if differ:
            raise ValueError(f"risk training: {d} differs from {dirs[0]} in {', '.join(differ)} "
                             f"({', '.join(f'{k}={m.get(k)!r} vs {metas[0].get(k)!r}' for k in differ)}); "
                             "datasets trained together must label their tuples the same way")
    parts = [risk_dataset.load(d) for d in dirs]
    sizes = [len(p["label"]) for p in parts]
    offsets = np.cumsum([0] + sizes[:-1])
    halves = [split(m, n, seed) for m, n in zip(metas, sizes)]
    data = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
    source = np.repeat(np.arange(len(dirs)), sizes)
    return (data, metas, np.concatenate([tr + o for (tr, _), o in zip(halves, offsets)]),
            np.concatenate([he + o for (_, he), o in zip(halves, offsets)]), source)


def train(data_dir, network: str, out: Path, cfg: RiskTrainConfig = RiskTrainConfig(), progress=None) -> dict:
    """Train the scene's `network` (action | state) on the dataset in `data_dir` (a folder, or a list of folders
    trained together: `load_datasets`), write it to OUT/network.pt with its held-out metrics (also
    OUT/metrics.json, with several folders also per folder); returns the metrics per variant the network answers
    over all held-out tuples."""
    import json

    from scenes import make as make_scene

    if network not in NETWORKS:
        raise ValueError(f"unknown risk network {network!r}; valid: {', '.join(NETWORKS)}")
    dirs = folders(data_dir)
    data, metas, train_idx, held_idx, source = load_datasets(dirs, cfg.seed)
    meta = metas[0]
    scene = make_scene(meta["scene"], num_worlds=1, device="cpu")
    y = data["label"]
    x = dataset_inputs(TRAINED_ON[network], data, scene.limits)
    start = time.perf_counter()
    model = fit(x[train_idx], y[train_idx], cfg, progress)
    seconds = time.perf_counter() - start
    metrics, per_dataset = {}, {}
    for variant in VARIANTS:
        if NETWORK_OF[variant] != network:
            continue
        xv = x if variant == TRAINED_ON[network] else dataset_inputs(variant, data, scene.limits)
        risk = risk_network.predict(model, xv[held_idx])
        metrics[variant] = scores(y[held_idx], risk)
        if len(dirs) > 1:
            for i, d in enumerate(dirs):
                inside = source[held_idx] == i
                per_dataset.setdefault(str(d), {})[variant] = scores(y[held_idx][inside], risk[inside])
    obstacles = scene.moving.observation_size if scene.moving is not None else 0
    provenance = {k: v for k, v in meta.items() if k != "chunks"} | {
        "dir": str(dirs[0]) if len(dirs) == 1 else [str(d) for d in dirs], "points": int(len(y)),
        "positives": int(y.sum()), "train_points": int(len(train_idx)), "held_out_points": int(len(held_idx))}
    if len(dirs) > 1:
        provenance["datasets"] = [{k: v for k, v in m.items() if k != "chunks"} | {"dir": str(d),
                                  "points": int((source == i).sum())} for i, (d, m) in enumerate(zip(dirs, metas))]
    training = dataclasses.asdict(cfg) | {"wall_clock_s": round(seconds, 1), "device": "cpu",
                                          "torch_threads": torch.get_num_threads()}
    out = Path(out)
    risk_network.save(out / "network.pt", model, network, meta["scene"], scene.num_joints, obstacles, provenance,
                      training, metrics)
    report = {"network": network, "scene": meta["scene"], "dataset": provenance, "training": training,
              "held_out": metrics} | ({"held_out_per_dataset": per_dataset} if per_dataset else {})
    (out / "metrics.json").write_text(json.dumps(report, indent=1) + "\n")
    return metrics

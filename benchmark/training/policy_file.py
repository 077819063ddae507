"""The exported policy: one small self-describing file, a TorchScript actor (observation normalisation, MLP,
deterministic output) with a JSON header inside (`shieldbench.json`: format, observation layout, environment
config, PPO config, provenance). It loads without rsl-rl, and refuses an environment whose observations differ.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import torch

FORMAT = "shieldbench-policy"
FORMAT_VERSION = 1
HEADER = "shieldbench.json"


def export(actor, path: Path, header: dict) -> Path:
    """Write the rsl-rl actor (`MLPModel`) to `path` with `header` (what `load` returns as its second value)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        module = torch.jit.script(actor.as_jit().to("cpu").eval())  # as_jit copies: the actor stays put
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, **header}
    tmp = path.with_name(path.name + ".tmp")
    with warnings.catch_warnings():  # TorchScript is deprecated in torch 2.13 but loads everywhere without rsl-rl
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.jit.save(module, str(tmp), _extra_files={HEADER: json.dumps(meta, sort_keys=True)})
    tmp.replace(path)  # never a half-written policy file
    return path


def load(path: Path, device: str = "cpu"):
    """(TorchScript module on `device`, header dict) of a policy file; a clear error for anything else."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy file {path}: no such file")
    extra = {HEADER: ""}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            module = torch.jit.load(str(path), map_location=device, _extra_files=extra)
    except (RuntimeError, ValueError) as err:
        raise ValueError(f"policy file {path}: not a TorchScript policy ({str(err).splitlines()[0]})") from None
    try:
        meta = json.loads(extra[HEADER] or "null")
    except json.JSONDecodeError:
        meta = None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ValueError(f"policy file {path}: not a shieldbench policy (no {HEADER} header)")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"policy file {path}: format version {meta.get('format_version')}, this shieldbench reads "
                         f"{FORMAT_VERSION}")
    module.eval()
    return module, meta


def check_layout(meta: dict, layout: dict, where: str) -> None:
    """Raise ValueError naming the first difference between a policy's observation layout and an environment's."""
    theirs = meta["observation_layout"]
    for key in ("scene", "task", "targets", "joints"):
        if theirs.get(key) != layout.get(key):
            raise ValueError(f"{where}: trained on {key} {theirs.get(key)!r}, but the environment has "
                             f"{layout.get(key)!r}: its observations do not match")
    mine = [tuple(b) for b in layout["blocks"]]
    trained = [tuple(b) for b in theirs["blocks"]]
    if mine != trained:
        raise ValueError(f"{where}: observation blocks {trained} in training, {mine} in this environment")

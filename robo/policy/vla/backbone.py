"""A local Hugging Face model as vla's prefix backbone (`policy.backbone.path`), SmolVLA's recipe:
the cameras go through the VLM's vision encoder and connector, the instruction through its
tokenizer and embeddings, the state through a learnt projection (one token); the sequence
[image tokens, instruction tokens, state token] runs through only the first `layers` decoder layers
of its text model (the upper ones are dropped), and a learnt linear maps the hidden states to the
action expert's width. The result is `VLAPolicy.encode_prefix`'s (prefix, padding mask), so the
expert and its inference cache are unchanged.

Folders in Hugging Face's layout only, loaded with local_files_only: a vision-language model with
`model.vision_model`, `connector` and `text_model` (SmolVLM, Idefics3), or a causal LM (Llama
style: `model.layers`) for state-only tasks. Images are resized and normalised here in torch, with
the image_mean / image_std of the folder's preprocessor_config.json. The text model's causal mask
applies: each token sees those before it (the expert cross-attends to all of them).

Frozen (`freeze: true`), the model's weights are kept outside the module tree: they are neither
trained nor averaged nor saved; `.to()` still moves them, and the checkpoint records the folder's
identity (name, model_type, a digest of the weight files and the tokenizer, layers), which loading
checks. Not frozen, they are submodules, train, and are saved with the policy's weights.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from robo.errors import RoboError

KEY = "policy.backbone"


def _digest(files: list[Path]) -> str:
    h = hashlib.sha256()
    for path in files:
        h.update(path.name.encode() + b"\0")
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 22), b""):
                h.update(block)
    return h.hexdigest()[:16]


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _weight_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.safetensors")) or sorted(folder.glob("pytorch_model*.bin"))


def _auto_classes(vision: bool):
    import transformers

    if not vision:
        return [transformers.AutoModelForCausalLM, transformers.AutoModel]
    names = ("AutoModelForImageTextToText", "AutoModelForVision2Seq", "AutoModel")
    return [getattr(transformers, n) for n in names if hasattr(transformers, n)]


def _load_model(folder: Path, hf_config, vision: bool, dtype: torch.dtype, pretrained: bool):
    """The model of the folder (its weights when `pretrained`, else as its config builds it)."""
    import transformers
    from packaging.version import Version

    dtype_key = "dtype" if Version(transformers.__version__) >= Version("4.56") else "torch_dtype"
    errors = []
    for cls in _auto_classes(vision):
        try:
            if pretrained:
                return cls.from_pretrained(str(folder), local_files_only=True, **{dtype_key: dtype})
            return cls.from_config(hf_config, **{dtype_key: dtype})
        except (ValueError, KeyError) as exc:  # this Auto class does not map the model_type
            errors.append(_first_line(exc))
        except OSError as exc:  # e.g. no weight files
            raise RoboError(f"{KEY}.path '{folder}': cannot load its weights ({_first_line(exc)})") from None
    raise RoboError(f"{KEY}.path '{folder}': transformers cannot build model_type {hf_config.model_type!r} "
                    f"({errors[-1]}); use a SmolVLM / Idefics3-style VLM or a causal LM folder")


class HFBackbone(nn.Module):
    """(images, state, instructions) -> (B, P, dim_model) prefix and its (B, P) mask (True: padding)."""

    def __init__(self, config, state_dim: int, n_cameras: int, max_tokens: int, dim_model: int, *,
                 load_pretrained: bool = True):
        super().__init__()
        try:
            import transformers
        except ImportError:
            raise RoboError(f"{KEY}.path needs transformers: pip install transformers (the dev extra has it)") from None
        folder = Path(config.path).expanduser()
        if not folder.is_dir():
            raise RoboError(f"{KEY}.path '{config.path}': no such directory; point it at a local Hugging Face "
                            "model folder (nothing is downloaded)")
        if not (folder / "config.json").is_file():
            raise RoboError(f"{KEY}.path '{config.path}': no config.json there; point it at a Hugging Face model "
                            "folder (config.json, weights, tokenizer)")
        try:
            hf_config = transformers.AutoConfig.from_pretrained(str(folder), local_files_only=True)
        except (ValueError, KeyError, OSError) as exc:
            raise RoboError(f"{KEY}.path '{config.path}': transformers does not know its model "
                            f"({_first_line(exc)}); use a SmolVLM / Idefics3-style VLM or a causal LM folder") from None
        vision = hasattr(hf_config, "vision_config")
        if n_cameras and not vision:
            raise RoboError(f"{KEY}.path '{config.path}': a {hf_config.model_type} model has no vision encoder but "
                            f"the policy reads {n_cameras} camera(s): use a vision-language model or policy.cameras=[]")
        dtype = getattr(torch, config.dtype)
        frozen = config.freeze
        model = _load_model(folder, hf_config, vision, dtype, pretrained=frozen or load_pretrained)
        inner = getattr(model, "model", model)
        text = getattr(inner, "text_model", getattr(inner, "language_model", inner))
        if not isinstance(getattr(text, "layers", None), nn.ModuleList):
            raise RoboError(f"{KEY}.path '{config.path}': model_type {hf_config.model_type!r} has no decoder "
                            "layer list (text_model.layers); use a SmolVLM / Idefics3-style VLM or a causal LM")
        total = len(text.layers)
        n = config.layers if config.layers is not None else math.ceil(total / 2)
        if n > total:
            raise RoboError(f"{KEY}.layers={n}: the model in '{config.path}' has {total} decoder layers; "
                            f"use 1..{total} or null (half)")
        text.layers = text.layers[:n]  # SmolVLA's recipe: the upper layers never run
        text.config.num_hidden_layers = n
        parts = {"text": text}
        if n_cameras:
            parts.update(vision=inner.vision_model, connector=inner.connector)
            size = hf_config.vision_config.image_size
            self.image_size = (size, size) if isinstance(size, int) else tuple(size)
            mean, std = self._image_stats(folder)
            self.register_buffer("image_mean", mean, persistent=False)
            self.register_buffer("image_std", std, persistent=False)
        parts = nn.ModuleDict(parts)
        del model, inner  # the LM head and the unused upper layers go with it
        if frozen:
            parts.requires_grad_(False).eval()
            self._frozen = [parts]  # a list: not a submodule (not trained, averaged or saved)
        else:
            self._frozen = []
            self.vlm = parts
        try:
            self.tokenizer = transformers.AutoTokenizer.from_pretrained(str(folder), local_files_only=True)
        except (ValueError, KeyError, OSError) as exc:
            raise RoboError(f"{KEY}.path '{config.path}': cannot load its tokenizer ({_first_line(exc)}); the "
                            "folder needs the model's tokenizer files (tokenizer.json, ...)") from None
        if self.tokenizer.pad_token_id is None:  # padded positions are masked: any id will do
            self.tokenizer.pad_token = self.tokenizer.eos_token or self.tokenizer.unk_token
        self.max_tokens = max_tokens
        hidden = int(text.config.hidden_size)
        self.state_in = nn.Linear(state_dim, hidden) if state_dim else None
        self.out = nn.Linear(hidden, dim_model)
        tokenizer_file = folder / "tokenizer.json"
        self.identity: dict[str, Any] = {
            "path": folder.resolve().name, "model_type": hf_config.model_type, "layers": n, "freeze": frozen,
            "tokenizer_sha256": _digest([tokenizer_file]) if tokenizer_file.is_file() else None}
        if frozen:
            self.identity["weights_sha256"] = _digest(_weight_files(folder))

    @staticmethod
    def _image_stats(folder: Path) -> tuple[torch.Tensor, torch.Tensor]:
        path = folder / "preprocessor_config.json"
        try:
            pre = json.loads(path.read_text())
            mean, std = pre["image_mean"], pre["image_std"]
        except (OSError, ValueError, KeyError):
            raise RoboError(f"{path}: missing or without image_mean / image_std (the image processor's "
                            "config, which the VLM's folder ships)") from None
        return torch.tensor(mean).view(1, 3, 1, 1), torch.tensor(std).view(1, 3, 1, 1)

    @property
    def parts(self) -> nn.ModuleDict:
        return self._frozen[0] if self._frozen else self.vlm

    def _apply(self, fn, recurse: bool = True):
        if self._frozen:  # .to(device) / .half() reach the frozen model too
            self._frozen[0]._apply(fn, recurse)
        return super()._apply(fn, recurse)

    def check_identity(self, recorded: dict[str, Any], where: str) -> None:
        for key in ("model_type", "layers", "freeze", "tokenizer_sha256", "weights_sha256"):
            if key in recorded and recorded[key] != self.identity.get(key):
                raise RoboError(f"{where}: the checkpoint was trained with backbone {recorded.get('path')} "
                                f"{key}={recorded[key]}, policy.backbone.path '{self.identity['path']}' has "
                                f"{self.identity.get(key)}: point it at the same model folder")

    def image_tokens(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) pixels in [0, 1] -> (B, n, hidden) tokens from the vision encoder and connector."""
        x = F.interpolate(image.float(), size=self.image_size, mode="bilinear", align_corners=False, antialias=True)
        vision = self.parts["vision"]
        x = ((x - self.image_mean) / self.image_std).to(next(vision.parameters()).dtype)
        return self.parts["connector"](vision(pixel_values=x).last_hidden_state)

    def forward(self, images: list[torch.Tensor], state: torch.Tensor | None, tasks: list[str]):
        text = self.parts["text"]
        device = self.out.weight.device
        tokens = [self.image_tokens(image.to(device)) for image in images]
        enc = self.tokenizer(tasks, padding=True, truncation=True, max_length=self.max_tokens, return_tensors="pt")
        ids, mask = enc["input_ids"].to(device), enc["attention_mask"].to(device).bool()
        words = text.get_input_embeddings()
        tokens.append(words(ids))
        b = ids.shape[0]
        keep = [torch.ones(b, sum(t.shape[1] for t in tokens[:-1]), dtype=torch.bool, device=device), mask]
        if self.state_in is not None:
            tokens.append(self.state_in(state)[:, None].to(words.weight.dtype))
            keep.append(torch.ones(b, 1, dtype=torch.bool, device=device))
        keep = torch.cat(keep, 1)
        hidden = text(inputs_embeds=torch.cat(tokens, 1), attention_mask=keep.long(), use_cache=False).last_hidden_state
        return self.out(hidden.to(self.out.weight.dtype)), ~keep

"""vla with `policy.backbone.path`: a local Hugging Face model as the prefix backbone. The models
are tiny and random, built here with transformers' config classes and saved to a temporary folder
(nothing is downloaded): a SmolVLM (vision encoder + connector + Llama text model) and a Llama
causal LM, both with the MiniLM wheel's tokenizer."""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from robo_testing import tiny_policy

from robo.errors import ConfigError, RoboError
from robo.policy import make_policy
from robo.policy.language import model_dir
from robo.train.checkpoint import load_policy, save_checkpoint

transformers = pytest.importorskip("transformers")

CAM = "observation.images.front"
FEATURES = {"observation.state": {"dtype": "float32", "shape": [2]}, CAM: {"dtype": "video", "shape": [24, 24, 3]},
            "action": {"dtype": "float32", "shape": [2]}}
STATS = {"observation.state": {"mean": [0.0, 0.0], "std": [1.0, 1.0], "min": [-1.0, -1.0], "max": [1.0, 1.0]},
         CAM: {"mean": [[[0.5]]] * 3, "std": [[[0.25]]] * 3},
         "action": {"mean": [0.0, 0.0], "std": [1.0, 1.0], "min": [-1.0, -1.0], "max": [1.0, 1.0]}}
STATE_ONLY = {k: v for k, v in FEATURES.items() if k != CAM}
TEXT = dict(hidden_size=32, intermediate_size=64, num_hidden_layers=4, num_attention_heads=2, num_key_value_heads=2,
            max_position_embeddings=128)


def _tokenizer():
    return transformers.PreTrainedTokenizerFast(
        tokenizer_file=str(model_dir("all-MiniLM-L6-v2") / "tokenizer.json"), pad_token="[PAD]", unk_token="[UNK]",
        cls_token="[CLS]", sep_token="[SEP]")


def _save(model, tokenizer, folder):
    model.save_pretrained(folder)
    tokenizer.save_pretrained(folder)
    return folder


@pytest.fixture(scope="module")
def smolvlm(tmp_path_factory):
    """A 4-layer SmolVLM: 32x32 images in 8x8 patches, pixel shuffle 2 -> 4 image tokens."""
    tok = _tokenizer()
    text = transformers.LlamaConfig(vocab_size=len(tok), pad_token_id=tok.pad_token_id, **TEXT)
    vision = dict(hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2, image_size=32,
                  patch_size=8)
    config = transformers.SmolVLMConfig(text_config=text.to_dict(), vision_config=vision, scale_factor=2)
    torch.manual_seed(0)
    folder = _save(transformers.AutoModelForImageTextToText.from_config(config), tok,
                   tmp_path_factory.mktemp("models") / "tiny-smolvlm")
    processor = getattr(transformers, "SmolVLMImageProcessorPil", None) or transformers.SmolVLMImageProcessor
    processor().save_pretrained(folder)  # preprocessor_config.json: image_mean / image_std
    return folder


@pytest.fixture(scope="module")
def llama(tmp_path_factory):
    tok = _tokenizer()
    torch.manual_seed(0)
    config = transformers.LlamaConfig(vocab_size=len(tok), pad_token_id=tok.pad_token_id, **TEXT)
    return _save(transformers.LlamaForCausalLM(config), tok, tmp_path_factory.mktemp("models") / "tiny-llama")


def _policy(folder, features=FEATURES, **backbone):
    cameras = None if CAM in features else []
    cfg = tiny_policy("vla", cameras=cameras, backbone={"path": str(folder), **backbone})
    torch.manual_seed(0)
    return make_policy(cfg, features, STATS)


def _batch(features, b=3):
    g = torch.Generator().manual_seed(2)
    batch = {"observation.state": torch.randn(b, 1, 2, generator=g), "action": torch.randn(b, 8, 2, generator=g),
             "task": ["go left", "go a long way round to the right", "stop"][:b]}
    if CAM in features:
        batch[CAM] = torch.rand(b, 1, 3, 24, 24, generator=g)
    return batch


def _train_two_steps(policy, batch):
    opt = torch.optim.AdamW([p for p in policy.parameters() if p.requires_grad], lr=1e-2)
    before = {k: v.clone() for k, v in policy.state_dict().items()}
    for _ in range(2):
        loss, _ = policy.compute_loss(batch)
        assert torch.isfinite(loss)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return {k for k, v in policy.state_dict().items() if not torch.equal(v, before[k])}


def _round_trip(policy, batch, tmp_path):
    save_checkpoint(tmp_path / "c", policy, stats=STATS, fps=30, step=2)
    back = load_policy(tmp_path / "c")
    obs = {k: v for k, v in batch.items() if k != "action"}
    g = torch.Generator
    assert torch.equal(back.predict_action_chunk(obs, g().manual_seed(0)),
                       policy.eval().predict_action_chunk(obs, g().manual_seed(0)))
    return json.loads((tmp_path / "c" / "config.json").read_text())


def test_vlm_backbone_builds_trains_two_steps_and_round_trips(smolvlm, tmp_path):
    policy = _policy(smolvlm)  # layers null: half of 4
    assert len(policy.backbone.parts["text"].layers) == 2
    assert policy.image_encoder is None and not hasattr(policy, "language")  # no ResNet, no MiniLM
    vlm = {k: v.clone() for k, v in policy.backbone.parts.state_dict().items()}
    assert not any(k.startswith("backbone.vlm") for k in policy.state_dict())  # frozen: not saved, not trained
    batch = _batch(FEATURES)
    prefix, pad = policy.encode_prefix(policy.normalize_obs(batch), batch)
    n_text = policy.backbone.tokenizer(batch["task"], padding=True, return_tensors="pt")["input_ids"].shape[1]
    assert prefix.shape == (3, 4 + n_text + 1, 32) and pad.any() and not pad[:, :4].any()  # image, text, state
    changed = _train_two_steps(policy, batch)
    assert {"backbone.state_in.weight", "backbone.out.weight", "velocity.weight"} <= changed
    assert all(torch.equal(v, vlm[k]) for k, v in policy.backbone.parts.state_dict().items())
    config = _round_trip(policy, batch, tmp_path)
    identity = config["policy_extra"]["backbone"]
    assert identity["path"] == "tiny-smolvlm" and identity["model_type"] == "smolvlm" and identity["layers"] == 2
    assert len(identity["weights_sha256"]) == 16
    identity["weights_sha256"] = "0" * 16
    (tmp_path / "c" / "config.json").write_text(json.dumps(config))
    with pytest.raises(RoboError, match="backbone tiny-smolvlm weights_sha256=0000000000000000"):
        load_policy(tmp_path / "c")


def test_only_the_first_layers_run(smolvlm):
    """The prefix is the full model's text hidden state after layer N (then its final norm)."""
    policy = _policy(smolvlm, layers=1).eval()
    text = policy.backbone.parts["text"]
    assert len(text.layers) == 1
    seen = {}
    text.register_forward_hook(lambda m, args, kwargs, out: seen.update(kwargs=kwargs, out=out.last_hidden_state),
                               with_kwargs=True)
    batch = _batch(FEATURES)
    with torch.no_grad():
        policy.encode_prefix(policy.normalize_obs(batch), batch)
        full = transformers.AutoModelForImageTextToText.from_pretrained(str(smolvlm), local_files_only=True).eval()
        ref = full.model.text_model
        assert len(ref.layers) == 4
        out = ref(inputs_embeds=seen["kwargs"]["inputs_embeds"], attention_mask=seen["kwargs"]["attention_mask"],
                  output_hidden_states=True)
    assert torch.allclose(seen["out"], ref.norm(out.hidden_states[1]), atol=1e-5)
    assert not torch.allclose(seen["out"], out.last_hidden_state, atol=1e-3)  # the 4-layer output differs


def test_causal_lm_backbone_fine_tuned_for_a_state_only_task(llama, tmp_path):
    policy = _policy(llama, STATE_ONLY, layers=3, freeze=False)
    saved = [k for k in policy.state_dict() if k.startswith("backbone.vlm.text.layers.")]
    assert {k.split(".")[4] for k in saved} == {"0", "1", "2"}  # not frozen: saved, and only the layers that run
    batch = _batch(STATE_ONLY)
    changed = _train_two_steps(policy, batch)
    assert "backbone.vlm.text.layers.0.mlp.down_proj.weight" in changed
    config = _round_trip(policy, batch, tmp_path)
    assert config["policy_extra"]["backbone"]["model_type"] == "llama"
    assert "weights_sha256" not in config["policy_extra"]["backbone"]  # the checkpoint holds the weights


def test_bfloat16_backbone_trains_and_feeds_the_float32_expert(smolvlm):
    policy = _policy(smolvlm, dtype="bfloat16")
    assert {p.dtype for p in policy.backbone.parts.parameters()} == {torch.bfloat16}
    batch = _batch(FEATURES)
    assert "backbone.out.weight" in _train_two_steps(policy, batch)
    prefix, _ = policy.encode_prefix(policy.normalize_obs(batch), batch)
    assert prefix.dtype == torch.float32 and torch.isfinite(prefix).all()


def test_errors_name_the_key_and_what_to_do(smolvlm, llama, tmp_path):
    def one_line(match, folder, features=FEATURES, **backbone):
        with pytest.raises(RoboError, match=match) as info:
            _policy(folder, features, **backbone)
        assert "\n" not in str(info.value)

    one_line(r"policy.backbone.path '.*/no/such': no such directory; point it at a local Hugging Face model folder",
             tmp_path / "no" / "such")
    (tmp_path / "empty").mkdir()
    one_line("no config.json there", tmp_path / "empty")
    strange = tmp_path / "strange"
    strange.mkdir()
    (strange / "config.json").write_text(json.dumps({"model_type": "no_such_model"}))
    one_line(r"policy.backbone.path '.*strange': transformers does not know its model", strange)
    one_line(r"policy.backbone.layers=5: the model in .* has 4 decoder layers; use 1..4", smolvlm, layers=5)
    one_line("has no vision encoder but the policy reads 1 camera", llama)
    weightless = tmp_path / "weightless"
    shutil.copytree(llama, weightless)
    (weightless / "model.safetensors").unlink()
    one_line(r"policy.backbone.path '.*weightless': cannot load its weights", weightless, STATE_ONLY)
    tokenless = tmp_path / "tokenless"
    shutil.copytree(llama, tokenless)
    for name in ("tokenizer.json", "tokenizer_config.json"):
        (tokenless / name).unlink()
    one_line(r"policy.backbone.path '.*tokenless': cannot load its tokenizer", tokenless, STATE_ONLY)
    with pytest.raises(ConfigError, match="bad value policy.backbone.dtype=float8: 'float8' is not one of"):
        _policy(llama, STATE_ONLY, dtype="float8")

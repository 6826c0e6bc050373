"""Building blocks: the camera encoder, the U-Net, the noise schedules."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F
from robo_testing import vision
from safetensors.torch import save_file

from robo.errors import RoboError
from robo.policy.noise import DDPMSchedule, flow_times, make_betas
from robo.policy.unet import ConditionalUnet1D
from robo.policy.unet_sampler import FastUNet, _Conv
from robo.policy.vision import ImageEncoder, ResNetBackbone, SpatialSoftmax


def test_spatial_softmax_finds_the_bright_spot():
    pool = SpatialSoftmax(1, 9, 9, 1)
    with torch.no_grad():
        pool.proj.weight.fill_(50.0)
        pool.proj.bias.zero_()
    x = torch.zeros(1, 1, 9, 9)
    x[0, 0, 2, 6] = 1.0  # row 2 (y), column 6 (x)
    kp = pool(x)[0]
    grid = torch.linspace(-1, 1, 9)
    assert kp.tolist() == pytest.approx([grid[6].item(), grid[2].item()], abs=1e-3)


def test_resnet18_layout_names():
    cfg = vision(channels=[64, 128, 256, 512], blocks=2, norm="batch", maxpool=True)
    keys = set(ResNetBackbone(cfg).state_dict())
    for key in ("conv1.weight", "bn1.running_mean", "layer1.1.conv2.weight", "layer2.0.downsample.0.weight",
                "layer4.1.bn2.bias"):
        assert key in keys
    n = sum(p.numel() for p in ResNetBackbone(cfg).parameters())
    assert 11.0e6 < n < 11.3e6  # ResNet-18 without its classifier


def test_frozen_batch_norm_is_batch_norm_in_eval_with_its_statistics_fixed(tmp_path):
    """norm=frozen loads a batch-norm ResNet's weights unchanged, computes what that network computes
    in eval mode, in training too, and learns nothing in its norms."""
    donor = ImageEncoder(vision(channels=[8, 16], keypoints=4, feature_dim=8, norm="batch"), (3, 32, 32))
    with torch.no_grad():  # statistics and an affine that are not the identity
        for m in donor.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.5, 0.5), m.running_var.uniform_(0.5, 2.0)
                m.weight.uniform_(0.5, 1.5), m.bias.uniform_(-0.2, 0.2)
    path = tmp_path / "bn.safetensors"
    save_file({k: v.contiguous() for k, v in donor.backbone.state_dict().items()}, str(path))
    frozen = ImageEncoder(vision(channels=[8, 16], keypoints=4, feature_dim=8, norm="frozen"), (3, 32, 32))
    kept = [k for k in donor.backbone.state_dict() if not k.endswith("num_batches_tracked")]
    assert frozen.load_pretrained(path) == len(kept)
    assert not [n for n, _ in frozen.backbone.named_parameters() if "bn" in n or "downsample.1" in n]
    x = torch.rand(4, 3, 32, 32)
    donor.eval()
    frozen.train()
    assert torch.allclose(frozen.backbone(x), donor.backbone(x), atol=1e-5)
    with pytest.raises(RoboError, match="norm=layer: 'layer' is not one of group, batch, frozen"):
        vision(norm="layer")


def test_pretrained_weights_load_from_safetensors(tmp_path):
    cfg = vision(channels=[8, 16], keypoints=4, feature_dim=8)
    donor = ImageEncoder(cfg, (3, 32, 32))
    path = tmp_path / "encoder.safetensors"
    save_file({f"backbone.{k}": v.contiguous() for k, v in donor.backbone.state_dict().items()}, str(path))
    torch.manual_seed(1)
    fresh = ImageEncoder(cfg, (3, 32, 32))
    assert fresh.load_pretrained(path) == len(donor.backbone.state_dict())
    x = torch.rand(2, 3, 32, 32)
    assert torch.equal(fresh.feature_map(x), donor.feature_map(x))
    wrong = ImageEncoder(vision(channels=[4, 16], keypoints=4, feature_dim=8), (3, 32, 32))
    with pytest.raises(RoboError, match="shape"):
        wrong.load_pretrained(path)
    with pytest.raises(RoboError, match="no file"):
        wrong.load_pretrained(tmp_path / "missing.safetensors")


def test_random_crop_in_training_centre_crop_in_eval():
    enc = ImageEncoder(vision(channels=[8], keypoints=4, feature_dim=8, crop=[24, 24]), (3, 32, 32))
    x = torch.arange(32.0).view(1, 1, 1, 32).expand(6, 3, 32, 32)
    enc.eval()
    assert enc.crop_images(x)[0, 0, 0, 0].item() == 4.0
    enc.train()
    torch.manual_seed(0)
    lefts = enc.crop_images(x)[:, 0, 0, 0]
    assert enc.crop_images(x).shape == (6, 3, 24, 24)
    assert len(set(lefts.tolist())) > 1  # each image its own crop


def padded(x: torch.Tensor) -> torch.Tensor:
    """(B, L, C) -> FastUNet's conv input layout: a zero row, then the B * L rows."""
    return torch.cat([x.new_zeros(1, x.shape[2]), x.reshape(-1, x.shape[2])])


def test_matmul_convolution_matches_conv1d():
    torch.manual_seed(0)
    for stride, kernel in ((1, 5), (2, 3), (1, 1), (1, 3)):
        conv = torch.nn.Conv1d(6, 10, kernel, stride, kernel // 2)
        x = torch.randn(3, 16, 6)
        ref = F.conv1d(x.transpose(1, 2), conv.weight, conv.bias, stride, kernel // 2).transpose(1, 2)
        with torch.inference_mode():
            out = _Conv.of(conv)(padded(x), 3, 16)
        assert torch.allclose(out.view(3, -1, 10), ref, atol=1e-5)


def test_matmul_upsampling_matches_conv_transpose():
    torch.manual_seed(0)
    up = torch.nn.ConvTranspose1d(6, 5, 4, 2, 1)
    x = torch.randn(2, 7, 6)
    ref = F.conv_transpose1d(x.transpose(1, 2), up.weight, up.bias, 2, 1).transpose(1, 2)
    with torch.inference_mode():
        out = _Conv.upsampling(up)(padded(x), 2, 7)
    assert torch.allclose(out.view(2, 14, 5), ref, atol=1e-5)


def test_unet_size_and_state_dict_layout():
    net = ConditionalUnet1D(7, 2 * 10, [64, 128, 256], 5, 8, 128)
    n = sum(p.numel() for p in net.parameters())
    assert 4.0e6 < n < 5.0e6  # the "about 4.5 M parameters" of the latency benchmark
    shapes = {k: tuple(v.shape) for k, v in net.state_dict().items()}
    assert len(shapes) == 148  # checkpoints of the earlier layout load unchanged
    assert shapes["time_mlp.2.weight"] == (128, 512)
    assert shapes["down.0.0.block1.conv.weight"] == (64, 7, 5) and shapes["down.0.0.residual.weight"] == (64, 7, 1)
    assert shapes["down.0.0.film.weight"] == (128, 148) and shapes["down.0.2.weight"] == (64, 64, 3)
    assert shapes["mid.1.block2.norm.bias"] == (256,) and shapes["up.0.0.block1.conv.weight"] == (128, 512, 5)
    assert shapes["up.1.2.weight"] == (64, 64, 4) and shapes["final.conv.weight"] == (64, 64, 5)
    assert shapes["final_out.weight"] == (7, 64, 1)
    with pytest.raises(RoboError, match="multiples"):
        ConditionalUnet1D(2, 4, [12, 24], groups=8)


@pytest.mark.parametrize("down_dims,kernel", [([16, 32, 64], 5), ([16, 32], 3)])
@pytest.mark.parametrize("b", [1, 3])
def test_fast_sampler_matches_reference(down_dims, kernel, b):
    torch.manual_seed(0)
    net = ConditionalUnet1D(3, 6, down_dims, kernel, 8, 16)
    x, times, g = torch.randn(b, 8, 3), torch.tensor([70.0, 3.0]), torch.randn(b, 6)
    with torch.inference_mode():
        fast = FastUNet(net)
        steps = fast.films(times, g)
        outs = [fast.denoise(x, films) for films in steps]
        again = fast.denoise(x, steps[0])  # the reused buffers keep no state between calls
    with torch.no_grad():
        refs = [net(x, t.expand(b), g) for t in times]
    for out, ref in zip(outs, refs, strict=False):
        assert out.shape == (b, 8, 3) and torch.allclose(out, ref, atol=1e-5)
    assert torch.equal(again, outs[0])
def test_squared_cosine_schedule_and_ddim_plan():
    betas = make_betas("squaredcos_cap_v2", 100)
    assert betas.max() <= 0.999 and betas[0] < 1e-3 and torch.all(betas[1:] >= betas[:-1] - 1e-12)
    sched = DDPMSchedule(100, "squaredcos_cap_v2")
    plan = sched.ddim_plan(10)
    assert [t for t, _, _ in plan] == list(range(90, -1, -10))
    assert plan[-1][2] == 1.0  # the last step lands on the clean sample
    assert sched.alphas_cumprod[-1] < 1e-3  # fully noised at t = T - 1
    # with the true noise, one DDIM step from any t recovers x0 exactly
    x0, eps = torch.randn(4, 8, 2).clamp(-1, 1), torch.randn(4, 8, 2)
    t = 60
    xt = sched.add_noise(x0, eps, torch.full((4,), t))
    ab = float(sched.alphas_cumprod[t])
    assert torch.allclose(sched.ddim_step(xt, eps, ab, 1.0, "epsilon", 1.0), x0, atol=1e-4)


def test_flow_times_follow_pi0():
    torch.manual_seed(0)
    tau = flow_times(200_000, 1.5, 1.0, 0.999, "cpu")
    assert 0 <= tau.min() and tau.max() <= 0.999
    # E[1 - Beta(1.5, 1)] = 1 - 1.5 / 2.5 = 0.4: more mass near tau = 0 (noise)
    assert tau.mean().item() == pytest.approx(0.999 * 0.4, abs=3e-3)
    assert (tau < 0.5).float().mean().item() == pytest.approx(1 - (1 - 0.5 / 0.999) ** 1.5, abs=5e-3)
    assert math.isfinite(tau.std().item())


def test_policy_prediction_follows_weight_changes():
    """No stale sampler: predictions use the weights after load_state_dict and after training."""
    from policy_helpers import table_stats
    from robo_testing import tiny_policy

    feats = {"observation.state": {"dtype": "float32", "shape": [4]}, "action": {"dtype": "float32", "shape": [2]}}
    cfg = tiny_policy("diffusion", cameras=[])

    def build(seed):
        torch.manual_seed(seed)
        return cfg.build(feats, table_stats(feats)).eval()

    obs = {"observation.state": torch.rand(1, 4)}

    def chunk(policy):
        return policy.predict_action_chunk(obs, torch.Generator().manual_seed(0))

    policy, other = build(0), build(1)
    first = chunk(policy)
    policy.load_state_dict(other.state_dict())
    assert torch.equal(chunk(policy), chunk(other)) and not torch.allclose(first, chunk(policy))
    policy.train()
    opt = torch.optim.SGD(policy.parameters(), lr=0.5)
    batch = {"observation.state": torch.rand(4, 2, 4), "action": torch.rand(4, 8, 2)}
    policy.compute_loss(batch)[0].backward()
    opt.step()
    policy.eval()
    moved = build(2)
    moved.load_state_dict(policy.state_dict())
    assert torch.equal(chunk(policy), chunk(moved)) and not torch.allclose(chunk(policy), chunk(other))


def test_rtc_soft_mask_freezes_the_delay_then_decays_to_zero():
    from robo.policy.rtc import soft_mask

    w = soft_mask(5, 2, 8, offset=1)[0, :, 0].tolist()
    assert w[0] == 0.0 and w[1:3] == [1.0, 1.0]  # before now: free; the delay: frozen
    cs = [(5 - j) / 4 for j in (2, 3, 4)]  # c from 3/4 down to 1/4 over the rest of the queue
    assert w[3:6] == pytest.approx([c * (math.e ** c - 1) / (math.e - 1) for c in cs])
    assert w[6:] == [0.0, 0.0] and w[2] > w[3] > w[4] > w[5] > 0
    assert soft_mask(20, 1, 8).shape == (1, 8, 1)  # a queue longer than the chunk: cut


@pytest.mark.parametrize("clip", [False, True])
def test_flow_euler_steps_end_on_the_chunk_the_network_points_at(clip):
    """velocity: a constant velocity a - eps carries the noise eps straight to a. sample: whatever
    the path, the last step lands on the predicted clean chunk, clipped with clip_sample."""
    from robo_testing import tiny_policy

    from robo.policy import make_policy

    feats = {"observation.state": {"dtype": "float32", "shape": [2]}, "action": {"dtype": "float32", "shape": [2]}}
    stats = {k: {"mean": [0.0, 0.0], "std": [1.0, 1.0], "min": [-1.0, -1.0], "max": [1.0, 1.0]} for k in feats}
    g = torch.Generator().manual_seed(0)
    eps, a = torch.randn(3, 16, 2, generator=g), 1.5 * torch.randn(3, 16, 2, generator=g)
    velocity = make_policy(tiny_policy("flow", cameras=[]), feats, stats)
    x = eps
    for k in range(velocity.config.num_inference_steps):
        x = velocity.integrate_step(k, x, a - eps)
    assert torch.allclose(x, a, atol=1e-5)
    sample = make_policy(tiny_policy("flow", cameras=[], prediction_type="sample", clip_sample=clip), feats, stats)
    x = eps
    for k in range(sample.config.num_inference_steps):
        x = sample.integrate_step(k, x, a + 0.1 * k)  # the prediction moves: only the last one counts
        assert torch.allclose(sample.estimate(k, x, a), a.clamp(-1, 1) if clip else a)
    last = a + 0.1 * (sample.config.num_inference_steps - 1)
    assert torch.allclose(x, last.clamp(-1, 1) if clip else last, atol=1e-5)

"""Network shapes and gradients in both modes, and both losses falling on a real dataset."""

import pytest
import torch
from lerobot.datasets import LeRobotDataset

from lerobot_tdp import TDPPolicy
from lerobot_tdp.models import DualTimeConditionalUnet
from lerobot_tdp.processor_tdp import make_tdp_pre_post_processors

from .conftest import IMAGE_FEATURES, STATE_FEATURES, TACTILE_FEATURES, random_batch, small_config


def _grads_reached(module: torch.nn.Module) -> tuple[list[str], list[str]]:
    reached = [n for n, p in module.named_parameters() if p.grad is not None and p.grad.abs().sum() > 0]
    missed = [n for n, p in module.named_parameters() if n not in reached]
    return reached, missed


@pytest.mark.parametrize("mode", ["denoise", "stream"])
def test_unet_shapes_and_gradients_in_each_mode(mode):
    torch.manual_seed(0)
    unet = DualTimeConditionalUnet(
        action_dim=3,
        obs_cond_dim=10,
        num_train_timesteps=100,
        down_dims=(16, 32, 64),
        diffusion_step_embed_dim=8,
        tau_embed_dim=8,
    )
    a, cond = torch.randn(5, 3), torch.randn(5, 10)
    if mode == "denoise":
        k, tau = torch.randint(1, 101, (5,)), torch.zeros(5)
    else:
        k, tau = torch.zeros(5, dtype=torch.long), torch.rand(5)
    out = unet(a, k, tau, cond)
    assert out.shape == (5, 3)
    out.square().sum().backward()
    _, missed = _grads_reached(unet)
    assert missed == []


@pytest.mark.parametrize(
    "features", [STATE_FEATURES, IMAGE_FEATURES, TACTILE_FEATURES], ids=["state", "image", "tactile"]
)
def test_policy_loss_reaches_every_trained_parameter(features):
    torch.manual_seed(0)
    policy = TDPPolicy(small_config(features))
    loss, info = policy(random_batch(policy.config))
    assert set(info) == {"loss_diffusion", "loss_stream"}
    loss.backward()
    _, missed = _grads_reached(policy.model)
    assert missed == []
    assert all(p.grad is None for p in policy.ema.parameters())


def _gradients_after_one_loss(features, **overrides) -> tuple[dict, dict]:
    """(encoder, U-Net) gradients of one training loss, from the same initial weights and random draws."""
    torch.manual_seed(0)
    policy = TDPPolicy(small_config(features, **overrides))
    torch.manual_seed(1)
    loss, _ = policy(random_batch(policy.config))
    loss.backward()

    def grads(module):
        return {n: p.grad.clone() for n, p in module.named_parameters() if p.grad is not None}

    return grads(policy.model.encoder), grads(policy.model.unet)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.allclose(a[n], b[n], atol=1e-7) for n in a)


def test_a_stream_loss_kept_off_the_encoder_trains_the_unet_only():
    diffusion_only = _gradients_after_one_loss(IMAGE_FEATURES, stream_loss_weight=0.0)
    detached = _gradients_after_one_loss(IMAGE_FEATURES, stream_loss_trains_encoder=False)
    shared = _gradients_after_one_loss(IMAGE_FEATURES)
    assert _same(detached[0], diffusion_only[0])  # the encoder learns from L_diff alone
    assert not _same(detached[1], diffusion_only[1])  # ... while L_stream still trains the U-Net
    assert not _same(shared[0], diffusion_only[0])  # by default L_stream trains the encoder too


def _dataset_batch(root, config, batch_size=16):
    meta_ds = LeRobotDataset("local/tiny_pusht", root=root)
    fps = meta_ds.fps
    delta = {key: [i / fps for i in config.observation_delta_indices] for key in config.input_features}
    delta["action"] = [i / fps for i in config.action_delta_indices]
    ds = LeRobotDataset("local/tiny_pusht", root=root, delta_timestamps=delta)
    pre, _ = make_tdp_pre_post_processors(config, dataset_stats=ds.meta.stats)
    loader = torch.utils.data.DataLoader(
        ds, batch_size=batch_size, shuffle=True, generator=torch.Generator().manual_seed(0)
    )
    return pre(next(iter(loader)))


def test_forward_on_real_dataset_is_finite_and_optimisation_lowers_both_losses(tiny_state_dataset):
    torch.manual_seed(0)
    config = small_config(STATE_FEATURES)
    policy = TDPPolicy(config)
    batch = _dataset_batch(tiny_state_dataset, config)
    assert batch["action"].shape == (16, 2, 2) and batch["observation.environment_state"].shape == (16, 2, 16)
    assert batch["action"].abs().max() <= 1.0 + 1e-5  # MIN_MAX normalised

    def losses():
        out = []
        for seed in range(4):  # the same noise, τ and tube samples each time
            torch.manual_seed(100 + seed)
            with torch.no_grad():
                out.append(policy(batch)[1])
        return {k: sum(o[k] for o in out) / len(out) for k in out[0]}

    before = losses()
    assert all(torch.isfinite(torch.tensor(v)) for v in before.values())
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-3)
    for _ in range(80):
        loss, _ = policy(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        policy.update()
    after = losses()
    assert after["loss_diffusion"] < 0.5 * before["loss_diffusion"], (before, after)
    assert after["loss_stream"] < 0.5 * before["loss_stream"], (before, after)
    assert int(policy.ema.n_averaged) == 80


def test_channels_last_backbones_match_contiguous_ones_and_save_contiguous_weights(tmp_path):
    from lerobot.optim.optimizers import save_optimizer_state

    torch.manual_seed(0)
    fast = TDPPolicy(small_config(IMAGE_FEATURES, channels_last=True))
    plain = TDPPolicy(small_config(IMAGE_FEATURES, channels_last=False))
    plain.load_state_dict(fast.state_dict())
    first_conv = {p: p.model.encoder.image_encoders["observation__image"].backbone[0].weight for p in (fast, plain)}
    assert first_conv[fast].is_contiguous()  # training mode: contiguous weights, so contiguous Adam moments
    batch = random_batch(fast.config)
    losses = {}
    for policy in (fast, plain):
        torch.manual_seed(1)  # the same crops and noise for both
        losses[policy], _ = policy(batch)
        losses[policy].backward()
    torch.testing.assert_close(losses[fast], losses[plain], rtol=1e-5, atol=1e-6)
    grad_error = (first_conv[fast].grad - first_conv[plain].grad).norm() / first_conv[plain].grad.norm()
    assert grad_error < 1e-4, f"relative gradient difference {grad_error:.2e}"  # float sums in another order
    optimizer = torch.optim.AdamW(fast.parameters(), lr=1e-4)
    optimizer.step()
    save_optimizer_state(optimizer, tmp_path)  # what lerobot-train checkpoints (safetensors)

    fast.eval(), plain.eval()
    assert first_conv[fast].is_contiguous(memory_format=torch.channels_last) and not first_conv[fast].is_contiguous()
    assert first_conv[plain].is_contiguous()
    encoders = [p.model.encoder.image_encoders["observation__image"] for p in (fast, plain)]
    images = torch.rand(3, 3, 64, 64)
    with torch.no_grad():
        plain.load_state_dict(fast.state_dict())  # the stepped weights
        torch.testing.assert_close(encoders[0](images), encoders[1](images), rtol=1e-4, atol=1e-5)
    fast.save_pretrained(tmp_path / "model")
    loaded = TDPPolicy.from_pretrained(tmp_path / "model", config=small_config(IMAGE_FEATURES, channels_last=False))
    for (name, a), b in zip(fast.state_dict().items(), loaded.state_dict().values(), strict=True):
        assert torch.equal(a, b), name
    fast.train()
    assert first_conv[fast].is_contiguous()


def _chunk_batch(config, batch_size=4, seed=0):
    """A random batch with the chunk loss's actions (B, 1 + H_p, A); its first two are the stream pair."""
    batch = random_batch(config, batch_size=batch_size, seed=seed)
    g = torch.Generator().manual_seed(seed + 1)
    steps = len(config.action_delta_indices)
    batch["action"] = torch.cat([batch["action"], torch.rand(batch_size, steps - 2, 2, generator=g) * 2 - 1], dim=1)
    batch["action_is_pad"] = torch.zeros(batch_size, steps, dtype=torch.bool)
    return batch


def test_the_chunk_loss_adds_a_head_on_the_encoder_and_leaves_the_two_tdp_losses_as_they_were():
    torch.manual_seed(0)
    plain = TDPPolicy(small_config(IMAGE_FEATURES))
    torch.manual_seed(0)
    chunked = TDPPolicy(small_config(IMAGE_FEATURES, chunk_prediction_loss_weight=1.0))
    assert not any("chunk_head" in key for key in plain.state_dict())  # default checkpoints keep their keys
    assert chunked.config.action_delta_indices == list(range(-1, chunked.config.horizon))
    batch = _chunk_batch(chunked.config)
    assert batch["action"].shape == (4, 1 + chunked.config.horizon, 2)
    pair = {**batch, "action": batch["action"][:, :2], "action_is_pad": batch["action_is_pad"][:, :2]}
    torch.manual_seed(1)
    _, plain_info = plain(pair)
    torch.manual_seed(1)
    loss, info = chunked(batch)
    assert set(info) == {"loss_diffusion", "loss_stream", "loss_chunk_prediction"}
    assert info["loss_diffusion"] == pytest.approx(plain_info["loss_diffusion"])
    assert info["loss_stream"] == pytest.approx(plain_info["loss_stream"])
    assert info["loss_chunk_prediction"] > 0
    loss.backward()
    _, missed = _grads_reached(chunked.model)
    assert missed == []  # the head and, through it, the encoder are trained


def test_the_chunk_head_regresses_as_many_actions_as_its_own_horizon():
    torch.manual_seed(0)
    policy = TDPPolicy(small_config(STATE_FEATURES, chunk_prediction_loss_weight=1.0, chunk_prediction_horizon=24))
    assert policy.model.chunk_head.out_features == 24 * 2
    batch = _chunk_batch(policy.config)
    assert batch["action"].shape == (4, 1 + 24, 2)
    loss, info = policy(batch)
    assert info["loss_chunk_prediction"] > 0 and torch.isfinite(loss)
    wrong = {**batch, "action": batch["action"][:, :17], "action_is_pad": batch["action_is_pad"][:, :17]}
    with pytest.raises(ValueError, match=r"'action' has shape \(4, 17, 2\), expected \(B, 25, 2\)"):
        policy(wrong)  # a window of the horizon's 16 actions ahead


def test_the_chunk_loss_masks_actions_past_the_episode_end():
    torch.manual_seed(0)
    policy = TDPPolicy(small_config(STATE_FEATURES, chunk_prediction_loss_weight=1.0))
    batch = _chunk_batch(policy.config)
    cond = policy.model.encode(batch)
    chunk, is_pad = batch["action"][:, 1:], batch["action_is_pad"][:, 1:].clone()
    is_pad[:, 10:] = True
    moved = chunk.clone()
    moved[:, 10:] = 50.0  # what the dataset pads with must not count
    masked = policy.model.chunk_prediction_loss(moved, cond, is_pad)
    predicted = policy.model.chunk_head(cond).view(chunk.shape)  # (B, H_p, A)
    assert masked.item() == pytest.approx((predicted[:, :10] - chunk[:, :10]).pow(2).mean().item())
    assert policy.model.chunk_prediction_loss(moved, cond, None) > 100 * masked


def test_the_chunk_loss_trains_on_a_real_dataset_window(tiny_state_dataset):
    torch.manual_seed(0)
    config = small_config(STATE_FEATURES, chunk_prediction_loss_weight=1.0)
    policy = TDPPolicy(config)
    batch = _dataset_batch(tiny_state_dataset, config)
    assert batch["action"].shape == (16, 1 + config.horizon, 2)
    assert batch["action_is_pad"].shape == (16, 1 + config.horizon)
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-3)
    first = None
    for _ in range(60):
        loss, info = policy(batch)
        first = first if first is not None else info["loss_chunk_prediction"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert info["loss_chunk_prediction"] < 0.5 * first, (first, info)


def test_an_image_blind_step_conditions_on_its_state_and_not_on_its_frame():
    """n_image_obs_steps=1 of 2: the earlier step's frame is not encoded (changing it changes nothing), its state
    still conditions the networks, and the conditioning is the two states plus one frame's features."""
    torch.manual_seed(0)
    policy = TDPPolicy(small_config(IMAGE_FEATURES, n_image_obs_steps=1))
    policy.eval()
    encoder = policy.model.encoder
    frame_dim = encoder.image_encoder("observation.image").feature_dim
    assert encoder.cond_dim == 2 * 2 + frame_dim  # (state per step) × 2 steps + the latest frame
    batch = random_batch(policy.config, seed=1)
    other_frame, other_state = dict(batch), dict(batch)
    other_frame["observation.image"] = batch["observation.image"].clone()
    other_frame["observation.image"][:, 0] = torch.rand_like(batch["observation.image"][:, 0])
    other_state["observation.state"] = batch["observation.state"].clone()
    other_state["observation.state"][:, 0] += 0.5
    latest_frame = dict(batch, **{"observation.image": batch["observation.image"].clone()})
    latest_frame["observation.image"][:, 1] = torch.rand_like(batch["observation.image"][:, 1])
    with torch.no_grad():
        cond = encoder(batch)
        assert cond.shape == (4, encoder.cond_dim)
        torch.testing.assert_close(encoder(other_frame), cond)
        assert not torch.allclose(encoder(other_state), cond)
        assert not torch.allclose(encoder(latest_frame), cond)
    loss, _ = policy(batch)
    loss.backward()
    _, missed = _grads_reached(policy.model)
    assert missed == []

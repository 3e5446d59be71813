"""The method's equations, checked exactly against stub networks whose outputs are known: the streaming tick,
the training targets of both losses, the τ range, the mode convention, and the chunk API."""

import pytest
import torch

from lerobot_tdp import TDPPolicy
from lerobot_tdp import tube as tube_math

from .conftest import random_batch, small_config


def _policy(**overrides):
    torch.manual_seed(0)
    policy = TDPPolicy(small_config(**overrides))
    policy.eval()
    return policy


def _obs(policy, seed, batch_size=3):
    return random_batch(policy.config, batch_size=batch_size, seed=seed, history=False)


class StubField:
    """v(a, τ | c) = −0.7 a + τ + c[:, :A]: known, and different for every τ and observation. Records calls."""

    def __init__(self):
        self.calls = []

    def __call__(self, action, tau, cond):
        self.calls.append((action.clone(), tau.clone(), cond.clone()))
        return -0.7 * action + tau.unsqueeze(-1) + cond[:, : action.shape[1]]


@pytest.mark.parametrize("substeps", [1, 3])
def test_each_streaming_tick_is_euler_on_the_field_at_the_previous_tau_with_the_current_observation(substeps):
    policy = _policy(n_action_steps=4, stream_substeps=substeps)
    model = policy.inference_model
    field = StubField()
    model.unet.velocity = field
    dtau = policy.config.stream_dtau
    noise = torch.randn(3, 2, generator=torch.Generator().manual_seed(0))
    actions, conds = [], []
    for tick in range(4):  # one chunk: the boundary sample, then three streamed ticks
        obs = _obs(policy, seed=tick)
        actions.append(policy.select_action(obs, noise=noise if tick == 0 else None))
        conds.append(torch.cat(list(policy._features), dim=-1))  # the conditioning of this tick's observation
    assert len(field.calls) == 3 * substeps
    for j in range(1, 4):
        a = actions[j - 1]
        for i in range(substeps):
            called_a, called_tau, called_cond = field.calls[(j - 1) * substeps + i]
            tau = (j - 1) * dtau + i * dtau / substeps  # τ_{j−1} plus the sub-step offset
            torch.testing.assert_close(called_a, a)
            torch.testing.assert_close(called_tau, torch.full((3,), tau))
            torch.testing.assert_close(called_cond, conds[j])  # o_now, not the chunk start
            a = a + (dtau / substeps) * (-0.7 * a + tau + conds[j][:, :2])
        torch.testing.assert_close(actions[j], a)


def test_predict_action_chunk_equals_select_action_when_the_observation_is_held():
    policy = _policy(n_action_steps=5)
    obs = _obs(policy, seed=4)
    noise = torch.randn(3, 2, generator=torch.Generator().manual_seed(2))
    chunk = policy.predict_action_chunk(obs, noise=noise)  # empty history: obs repeated n_obs_steps times
    policy.reset()
    ticks = torch.stack([policy.select_action(obs, noise=noise if t == 0 else None) for t in range(5)], dim=1)
    torch.testing.assert_close(chunk, ticks)


def test_predict_action_chunk_streams_a_given_init_as_it_would_its_own_draw():
    policy = _policy(n_action_steps=5)
    obs = _obs(policy, seed=4)
    noise = torch.randn(3, 2, generator=torch.Generator().manual_seed(2))
    drawn = policy.predict_action_chunk(obs, noise=noise)  # (B, H_e, A)
    given = policy.predict_action_chunk(obs, init=drawn[:, 0])
    torch.testing.assert_close(given, drawn)
    elsewhere = policy.predict_action_chunk(obs, init=drawn[:, 0] + 0.5)
    assert not torch.allclose(elsewhere[:, 1:], drawn[:, 1:])  # the chunk follows the init it is given
    with pytest.raises(ValueError, match=r"init has shape \(3,\); it must be \(batch, action_dim\) = \(3, 2\)"):
        policy.predict_action_chunk(obs, init=drawn[:, 0, 0])


def test_mode_convention_of_the_network():
    """Streaming embeds step 0, denoising at diffusers timestep t embeds t + 1, one-step generation K + 1."""
    policy = _policy()
    unet = policy.model.unet
    seen = []
    forward = unet.forward

    def spy(action, step, tau, cond):
        seen.append((step.clone(), tau.clone()))
        return forward(action, step, tau, cond)

    unet.forward = spy
    a, cond = torch.zeros(2, 2), torch.zeros(2, policy.model.encoder.cond_dim)
    unet.velocity(a, torch.tensor([0.2, 0.4]), cond)
    unet.denoise(a, torch.tensor([0, 99]), cond)
    unet.one_step(a, cond)
    K = policy.config.num_train_timesteps  # noqa: N806
    assert [s.tolist() for s, _ in seen] == [[0, 0], [1, 100], [K + 1, K + 1]]
    assert [t.tolist() for _, t in seen] == [pytest.approx([0.2, 0.4]), [0, 0], [0, 0]]


# ---- training targets -------------------------------------------------------------------------------
def _hand_made_batch(batch_size=4000, seed=0):
    g = torch.Generator().manual_seed(seed)
    policy = _policy()
    batch = random_batch(policy.config, batch_size=batch_size, seed=seed)
    batch["action"] = torch.randn(batch_size, 2, 2, generator=g) * 0.5  # (B, [now−1, now], A)
    return policy, batch


@pytest.mark.parametrize("prediction_type", ["epsilon", "sample"])
def test_diffusion_loss_target_is_the_noise_or_the_action_at_now(prediction_type):
    policy, batch = _hand_made_batch(batch_size=64)
    model = policy.model
    model.config.prediction_type = prediction_type
    seen = {}

    def zero_denoiser(noisy, timesteps, cond):
        seen.update(noisy=noisy, timesteps=timesteps)
        return torch.zeros_like(noisy)

    model.unet.denoise = zero_denoiser
    x0 = batch["action"][:, 1]  # a[now]
    loss = model.diffusion_loss(x0, model.encode(batch))
    a_bar = model.noise_scheduler.alphas_cumprod[seen["timesteps"]].unsqueeze(-1)
    eps = (seen["noisy"] - a_bar.sqrt() * x0) / (1 - a_bar).sqrt()  # the noise that made x_t from a[now]
    target = eps if prediction_type == "epsilon" else x0
    torch.testing.assert_close(loss, target.square().mean())
    if prediction_type == "epsilon":  # and the recovered noise is standard normal: x0 really was a[now]
        assert abs(float(eps.mean())) < 0.2 and abs(float(eps.std()) - 1) < 0.2


def test_stream_loss_target_is_v_star_on_the_segment_from_now_minus_1_to_now():
    policy, batch = _hand_made_batch()
    model, cfg = policy.model, policy.config
    seen = {}

    def zero_field(action, tau, cond):
        seen.update(action=action, tau=tau)
        return torch.zeros_like(action)

    model.unet.velocity = zero_field
    loss = model.stream_loss(batch["action"], model.encode(batch))
    a, tau = seen["action"], seen["tau"]
    prev, now = batch["action"][:, 0], batch["action"][:, 1]
    # one sub-step per tick: τ is the knot τ_{j−1}, so ξ(τ) = a[now−1] and ξ' = (a[now] − a[now−1]) / Δτ
    ticks = tau / cfg.stream_dtau
    torch.testing.assert_close(ticks, ticks.round())
    xi, xi_dot = prev, (now - prev) / cfg.stream_dtau
    v_star = tube_math.target_velocity(a, xi, xi_dot, cfg.k)
    torch.testing.assert_close(loss, v_star.square().mean(dim=-1).mean())
    # the tube sample: mean ξ(τ), spread σ0 e^{−kτ}
    z = (a - xi) / tube_math.tube_width(tau, cfg.sigma0, cfg.k).unsqueeze(-1)
    assert abs(float(z.mean())) < 0.05 and abs(float(z.std()) - 1) < 0.05


def test_stream_loss_masks_pairs_with_a_padded_action():
    policy, batch = _hand_made_batch(batch_size=8)
    model, cfg = policy.model, policy.config
    seen = {}

    def zero_field(action, tau, cond):
        seen.update(action=action, tau=tau)
        return torch.zeros_like(action)

    model.unet.velocity = zero_field
    pad = torch.zeros(8, 2, dtype=torch.bool)
    pad[:3, 0] = True  # three pairs start before the episode
    batch["action"][:3, 0] = 1e3  # whatever a padded frame holds must not count
    loss = model.stream_loss(batch["action"], model.encode(batch), pad)
    prev, now = batch["action"][:, 0], batch["action"][:, 1]
    v_star = tube_math.target_velocity(seen["action"], prev, (now - prev) / cfg.stream_dtau, cfg.k)
    per_sample = v_star.square().mean(dim=-1)
    torch.testing.assert_close(loss, per_sample[3:].mean())
    assert per_sample[:3].min() > 1e4 * per_sample[3:].max()  # they would have dominated


def test_training_tau_covers_exactly_the_range_inference_streams():
    """TDP streams ticks 1 … H_e−1 of a chunk at τ_{j−1} = 0 … (H_e−2)Δτ; stream_only also streams a chunk's
    boundary tick, up to (H_e−1)Δτ. Training draws τ_{j−1} for j ∈ {1 … H_e}: the union, nothing else."""
    policy, batch = _hand_made_batch(batch_size=2000)
    model, cfg = policy.model, policy.config
    seen = {}
    model.unet.velocity = lambda action, tau, cond: seen.update(tau=tau) or torch.zeros_like(action)
    model.stream_loss(batch["action"], model.encode(batch))
    trained = set((seen["tau"] / cfg.stream_dtau).round().int().tolist())
    assert trained == set(range(cfg.n_action_steps))

    for mode in ("tdp", "stream_only"):
        policy.config.inference_mode = mode
        field = StubField()
        policy.inference_model.unet.velocity = field
        policy.reset()
        for tick in range(3 * cfg.n_action_steps):
            policy.select_action(_obs(policy, seed=tick))
        used = {round(float(t[0]) / cfg.stream_dtau) for _, t, _ in field.calls}
        assert used <= trained, (mode, used, trained)
    assert max(used) == cfg.n_action_steps - 1  # stream_only reaches the top of the range


def test_observation_noise_reaches_only_the_chosen_dims_and_only_in_training():
    policy = _policy(observation_noise_std=0.5, observation_noise_dims={"observation.environment_state": [1, 3]})
    model = policy.model
    batch = random_batch(policy.config, batch_size=64)
    model.train()
    noisy = model.noisy_observations(batch)
    changed = (noisy["observation.environment_state"] != batch["observation.environment_state"]).any(dim=(0, 1))
    assert changed.nonzero().flatten().tolist() == [1, 3]
    assert torch.equal(noisy["observation.state"], batch["observation.state"])
    spread = (noisy["observation.environment_state"] - batch["observation.environment_state"])[..., [1, 3]].std()
    assert abs(float(spread) - 0.5) < 0.05
    model.eval()
    assert model.noisy_observations(batch) is batch

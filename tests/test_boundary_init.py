"""Chunk-boundary initialisations on a toy with an exact denoiser: a 1-D action whose demonstrations are two
modes (±1, σ 0.1). A good init lands on a mode; an init that averages modes lands between them (|x| < 0.5),
an action no demonstration shows, which the tube then has to absorb.

The denoiser is the Bayes-optimal ε-predictor of that mixture, so what is measured is the sampler, not a
network: E[ε | x_t] = Σ_i w_i(x_t) √(1−ᾱ_t) (x_t − √ᾱ_t μ_i) / v_t,  v_t = ᾱ_t s² + 1 − ᾱ_t,
w_i ∝ N(x_t; √ᾱ_t μ_i, v_t).
"""

import math

import pytest
import torch

from lerobot_tdp import TDPPolicy
from lerobot_tdp.modeling_tdp import warm_start_timesteps

from .conftest import small_config

MODES = torch.tensor([-1.0, 1.0])
SPREAD = 0.1
N = 4000


def exact_epsilon(model):
    """The mixture's optimal ε(x_t, t) under the model's DDPM schedule, shaped like the U-Net's denoise."""
    alphas = model.noise_scheduler.alphas_cumprod

    def denoise(noisy, timesteps, cond):
        a = alphas[timesteps].to(noisy.dtype).unsqueeze(-1)  # (B, 1)
        var = a * SPREAD**2 + 1 - a
        means = a.sqrt() * MODES  # (B, 2)
        logw = -((noisy - means) ** 2) / (2 * var)  # (B, 2), equal mode weights
        w = torch.softmax(logw, dim=-1)
        eps = (1 - a).sqrt() * (noisy - means) / var  # (B, 2)
        return (w * eps).sum(dim=-1, keepdim=True)  # (B, 1)

    return denoise


def exact_sample(model):
    """The mixture's optimal x0(x_t, t) = (x_t − √(1−ᾱ_t) E[ε | x_t]) / √ᾱ_t, for ``prediction_type="sample"``."""
    alphas, eps = model.noise_scheduler.alphas_cumprod, exact_epsilon(model)

    def denoise(noisy, timesteps, cond):
        a = alphas[timesteps].to(noisy.dtype).unsqueeze(-1)  # (B, 1)
        return (noisy - (1 - a).sqrt() * eps(noisy, timesteps, cond)) / a.sqrt()  # (B, 1)

    return denoise


def toy_model(**overrides):
    from lerobot.configs.types import FeatureType, PolicyFeature

    config = small_config({"observation.state": PolicyFeature(FeatureType.STATE, (1,))}, **overrides)
    config.output_features = {"action": PolicyFeature(FeatureType.ACTION, (1,))}
    torch.manual_seed(0)
    model = TDPPolicy(config).model
    model.unet.denoise = exact_sample(model) if config.prediction_type == "sample" else exact_epsilon(model)
    return model


def between_modes(samples: torch.Tensor) -> float:
    return float((samples.abs() < 0.5).float().mean())


def draw(model, previous=None, seed=0):
    g = torch.Generator().manual_seed(seed)
    cond = torch.zeros(N, model.encoder.cond_dim)  # a constant observation
    noise = torch.randn(N, 1, generator=g)
    return model.generate(cond, noise=noise, generator=g, previous=previous)


def test_exact_denoiser_reproduces_the_data_at_many_steps():
    model = toy_model(num_inference_steps=50)
    samples = draw(model)
    assert between_modes(samples) < 0.01
    assert abs(float((samples > 0).float().mean()) - 0.5) < 0.05  # both modes, equally often


@pytest.mark.parametrize(
    "overrides, low, high",
    [
        ({"num_inference_steps": 2}, 0.15, 0.45),  # the paper's DDIM-2: averages modes (measured 30.6 %)
        ({"num_inference_steps": 2, "ddim_eta": 1.0}, 0.15, 0.60),  # fresh noise per step does not undo it
        ({"num_inference_steps": 2, "noise_scheduler_type": "DDPM"}, 0.15, 0.60),  # nor ancestral DDPM
        # x0 (sample) prediction: the same optimal denoiser in other units, so the same averaging at 2 steps
        ({"num_inference_steps": 2, "prediction_type": "sample"}, 0.15, 0.45),
        ({"num_inference_steps": 3}, 0.05, 0.40),
        ({"num_inference_steps": 10}, 0.0, 0.02),  # measured 0.3 %
    ],
    ids=["ddim2", "ddim2_eta1", "ddpm2", "ddim2_sample", "ddim3", "ddim10"],
)
def test_fraction_of_fresh_samples_between_modes(overrides, low, high):
    assert low <= between_modes(draw(toy_model(**overrides))) <= high


@pytest.mark.parametrize(
    "candidates, low, high",
    [(2, 0.05, 0.16), (8, 0.0, 0.01)],  # measured 10.1 % (≈ 0.306², either draw on a mode) and 0.0 %
)
def test_likeliest_of_several_ddim2_candidates_lands_on_a_mode(candidates, low, high):
    """K DDIM-2 draws in one batch, the one with the lowest denoising error kept: an averaged draw lies off the
    data, so it is kept only when every draw is averaged (≈ 0.306^K); both modes stay equally likely."""
    model = toy_model(num_inference_steps=2, boundary_candidates=candidates)
    g = torch.Generator().manual_seed(0)
    samples = model.generate(torch.zeros(N, model.encoder.cond_dim), generator=g)  # (N, 1)
    assert samples.shape == (N, 1)
    assert low <= between_modes(samples) <= high
    assert abs(float((samples > 0).float().mean()) - 0.5) < 0.05


def test_denoising_error_ranks_a_mode_below_the_point_between_modes():
    model = toy_model()
    g = torch.Generator().manual_seed(0)
    actions = torch.tensor([[1.0], [0.0], [-1.0], [0.4]]).repeat(500, 1)  # (2000, 1)
    errors = model.denoising_error(actions, torch.zeros(len(actions), model.encoder.cond_dim), g).view(500, 4)
    on_mode, between, other_mode, off = errors.mean(dim=0).tolist()
    assert max(on_mode, other_mode) < 0.5 * min(between, off)


def test_nearest_candidate_keeps_the_mode_being_streamed():
    """With candidate_selection="nearest" every candidate is a fresh DDIM-2 draw and the one closest to the
    streamed action is kept: the streamed mode stays unless none of the 8 draws lands on it (≈ 0.65^8 = 3 %;
    measured 2.9 % between modes)."""
    model = toy_model(num_inference_steps=2, boundary_candidates=8, candidate_selection="nearest")
    previous = torch.where(torch.arange(N) % 2 == 0, 1.0, -1.0).unsqueeze(-1)  # (N, 1) on the modes
    g = torch.Generator().manual_seed(0)
    samples = model.generate(torch.zeros(N, model.encoder.cond_dim), generator=g, previous=previous)
    assert between_modes(samples) < 0.05
    assert float((samples.sign() == previous.sign()).float().mean()) > 0.95


def test_candidates_pick_one_of_the_given_draws_per_batch_item():
    model = toy_model(num_inference_steps=2, boundary_candidates=3)
    noise = torch.randn(5, 3, 1, generator=torch.Generator().manual_seed(0))  # (B, K, A)
    cond = torch.zeros(5, model.encoder.cond_dim)
    picked = model.generate(cond, noise=noise)  # (5, 1)
    drawn = model.init_candidate(cond.repeat_interleave(3, dim=0), noise.view(15, 1)).view(5, 3, 1)
    assert ((drawn - picked[:, None]).abs() < 1e-6).any(dim=1).all()
    with pytest.raises(ValueError, match=r"\(batch, candidates, action_dim\) = \(5, 3, 1\)"):
        model.generate(cond, noise=noise[:, 0])


@pytest.mark.parametrize("candidates, layout", [(1, r"\(batch, action_dim\) = \(5, 1\)"), (3, None)])
def test_generate_takes_noise_in_the_shape_noise_shape_gives(candidates, layout):
    """noise_shape is the one statement of the rule: (B, A) for one draw, (B, K, A) for K candidates."""
    model = toy_model(num_inference_steps=2, boundary_candidates=candidates)
    cond = torch.zeros(5, model.encoder.cond_dim)
    shape = model.noise_shape(5)
    assert shape == ((5, 1) if candidates == 1 else (5, 3, 1))
    noise = torch.randn(shape, generator=torch.Generator().manual_seed(0))
    assert model.generate(cond, noise=noise).shape == (5, 1)
    wrong = noise.unsqueeze(1) if candidates == 1 else noise[:, 0]
    with pytest.raises(ValueError, match=layout or r"\(batch, candidates, action_dim\) = \(5, 3, 1\)"):
        model.generate(cond, noise=wrong)


@pytest.mark.parametrize("strength, max_between, min_kept", [(0.25, 0.02, 0.98), (0.5, 0.10, 0.75)])
def test_warm_start_keeps_the_mode_being_streamed(strength, max_between, min_kept):
    """Re-noised to strength·T and denoised in 2 steps, an action on a mode mostly stays on it (measured:
    0.1 % between / 99 % kept at 0.25; 6 % / 84 % at 0.5, where the noise is strong enough to cross over)."""
    model = toy_model(num_inference_steps=2, boundary_init="warm_start", warm_start_strength=strength)
    previous = torch.where(torch.arange(N) % 2 == 0, 1.0, -1.0).unsqueeze(-1)  # (N, 1) on the modes
    samples = draw(model, previous=previous)
    assert between_modes(samples) < max_between
    assert float((samples.sign() == previous.sign()).float().mean()) > min_kept


def test_warm_start_at_full_strength_forgets_the_streamed_action():
    model = toy_model(num_inference_steps=2, boundary_init="warm_start", warm_start_strength=1.0)
    samples = draw(model, previous=torch.ones(N, 1))
    assert float((samples < 0).float().mean()) > 0.3  # the other mode comes back


def test_one_step_student_distilled_from_ddim10_lands_on_modes():
    """The one-step init trained by its own loss (one_step_loss) against the exact DDIM-10 teacher: since the
    teacher's sample is a function of the noise, the student learns that map instead of the mean."""
    teacher = toy_model(num_inference_steps=10, one_step_teacher_steps=10)
    student = toy_model(num_inference_steps=2, boundary_init="one_step", one_step_loss_weight=1.0, down_dims=(64, 128))
    opt = torch.optim.Adam(student.parameters(), lr=3e-3)
    batch = {"observation.state": torch.zeros(256, 2, 1)}
    torch.manual_seed(1)
    for _ in range(400):
        loss = student.one_step_loss(student.encode(batch), teacher, batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        samples = draw(student)
    assert between_modes(samples) < 0.06
    assert abs(float((samples > 0).float().mean()) - 0.5) < 0.1


@pytest.mark.parametrize("strength", [1.0, 0.75, 0.5, 0.25, 0.1])
def test_warm_start_schedule_spans_strength_times_t(strength):
    model = toy_model(num_inference_steps=2)
    steps = warm_start_timesteps(model.warm_start_sampler, 2, strength).tolist()
    T = model.config.num_train_timesteps  # noqa: N806
    total = round(2 / strength)
    assert len(steps) == 2 and steps[0] > steps[1]
    assert abs((steps[0] + 1) - strength * T) <= T / total / 2 + 1  # starts at ≈ strength·T
    assert steps[0] - steps[1] == pytest.approx(T / total, abs=1)  # evenly spaced down to 0


def test_distinct_strengths_give_distinct_schedules_and_zero_returns_the_streamed_action():
    model = toy_model(num_inference_steps=2)
    schedules = {
        tuple(warm_start_timesteps(model.warm_start_sampler, 2, s).tolist()) for s in (1.0, 0.75, 0.5, 0.3, 0.1)
    }
    assert len(schedules) == 5
    # s → 0: the smallest 2-step schedule, [1, 0], re-noises by √(1 − ᾱ_1) only, and the action comes back
    previous = torch.where(torch.arange(N) % 2 == 0, 0.95, -0.95).unsqueeze(-1)  # (N, 1) on the modes
    noise = torch.randn(N, 1, generator=torch.Generator().manual_seed(0))
    out = model.warm_start(previous, torch.zeros(N, model.encoder.cond_dim), noise, strength=1e-3)
    level = math.sqrt(1 - float(model.warm_start_sampler.alphas_cumprod[1]))
    assert level < 0.05
    assert float((out - previous).abs().mean()) < 2 * level

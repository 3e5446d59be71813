"""Tube Diffusion Policy: a thin ``TDPPolicy`` (queues, per-tick schedule, EMA, loading) over a core
``TDPModel`` (``diffusion_loss`` / ``stream_loss``, ``generate`` at chunk boundaries, ``stream`` every tick)."""

from __future__ import annotations

import logging
from collections import deque
from copy import deepcopy

import torch
import torch.nn.functional as F  # noqa: N812
from diffusers.schedulers.scheduling_ddim import DDIMScheduler
from diffusers.schedulers.scheduling_ddpm import DDPMScheduler
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION
from torch import Tensor, nn
from torch.optim.swa_utils import AveragedModel

from . import tube
from .configuration_tdp import TDPConfig
from .models import DualTimeConditionalUnet, ObservationEncoder

ACTION_IS_PAD = f"{ACTION}_is_pad"


class TDPModel(nn.Module):
    """Observation encoder + dual-time U-Net + the diffusers schedules.

    The network's modes (streaming / denoising / one-step) are selected through its ``velocity``, ``denoise``
    and ``one_step`` methods (``models/unet.py`` states the convention).
    """

    def __init__(self, config: TDPConfig):
        super().__init__()
        self.config = config
        self.action_dim = config.output_features[ACTION].shape[0]
        self.encoder = ObservationEncoder(config)
        self.unet = DualTimeConditionalUnet(
            action_dim=self.action_dim,
            obs_cond_dim=self.encoder.cond_dim,
            num_train_timesteps=config.num_train_timesteps,
            down_dims=tuple(config.down_dims),
            diffusion_step_embed_dim=config.diffusion_step_embed_dim,
            tau_embed_dim=config.tau_embed_dim,
            tau_embed_scale=config.tau_embed_scale,
            n_groups=config.n_groups,
            use_film_scale=config.use_film_scale_modulation,
        )
        # Only with the auxiliary chunk loss, so that checkpoints without it keep their keys.
        self.chunk_head = (
            nn.Linear(self.encoder.cond_dim, config.chunk_horizon * self.action_dim)
            if config.chunk_prediction_loss_weight > 0
            else None
        )
        self.noise_scheduler = DDPMScheduler(
            num_train_timesteps=config.num_train_timesteps,
            beta_start=config.beta_start,
            beta_end=config.beta_end,
            beta_schedule=config.beta_schedule,
            clip_sample=config.clip_sample,
            clip_sample_range=config.clip_sample_range,
            prediction_type=config.prediction_type,
        )
        # The boundary sampler (DDIM or ancestral DDPM) and the warm start's DDIM with trailing spacing, whose
        # last steps span [strength·T, 0] evenly.
        sampler_cls = DDIMScheduler if config.noise_scheduler_type == "DDIM" else DDPMScheduler
        self.sampler = sampler_cls.from_config(self.noise_scheduler.config)
        self.warm_start_sampler = DDIMScheduler.from_config(self.noise_scheduler.config, timestep_spacing="trailing")

    # ---- conditioning --------------------------------------------------------------------------------
    def encode(self, obs_history: dict[str, Tensor]) -> Tensor:
        """{key: (B, n_obs_steps, ...)} → FiLM conditioning (B, D). Compute once per tick and reuse."""
        return self.encoder(obs_history)

    # ---- chunk-boundary initialisation -----------------------------------------------------------------
    def noise_shape(self, batch_size: int) -> tuple[int, ...]:
        """The shape ``generate`` takes its ``noise`` in: (B, A), or (B, K, A) with K = boundary_candidates > 1."""
        candidates = self.config.boundary_candidates
        return (batch_size, self.action_dim) if candidates == 1 else (batch_size, candidates, self.action_dim)

    def generate(
        self,
        cond: Tensor,
        noise: Tensor | None = None,
        generator: torch.Generator | None = None,
        previous: Tensor | None = None,
    ) -> Tensor:
        """The action (B, A) at a chunk boundary, normalised: one draw of ``config.boundary_init``
        (``init_candidate``), or with ``boundary_candidates`` K > 1 one of K draws made as one batch (``noise`` is
        then (B, K, A)): the likeliest, or with ``candidate_selection="nearest"`` the one closest to ``previous``."""
        candidates = self.config.boundary_candidates
        batch_size = cond.shape[0]
        if noise is not None and noise.shape != self.noise_shape(batch_size):
            layout = "(batch, action_dim)" if candidates == 1 else "(batch, candidates, action_dim)"
            raise ValueError(
                f"noise has shape {tuple(noise.shape)}; with boundary_candidates={candidates} it must be "
                f"{layout} = {self.noise_shape(batch_size)}."
            )
        if candidates == 1:
            return self.init_candidate(cond, noise, generator, previous)
        if noise is not None:
            noise = noise.reshape(batch_size * candidates, self.action_dim)  # (B·K, A)
        cond_k = cond.repeat_interleave(candidates, dim=0)  # (B·K, D)
        previous_k = None if previous is None else previous.repeat_interleave(candidates, dim=0)  # (B·K, A)
        drawn = self.init_candidate(cond_k, noise, generator, previous_k)  # (B·K, A)
        if self.config.candidate_selection == "nearest" and previous is not None:
            errors = (drawn - previous_k).pow(2).sum(dim=-1).view(batch_size, candidates)  # (B, K)
        else:
            errors = self.denoising_error(drawn, cond_k, generator).view(batch_size, candidates)  # (B, K)
        best = errors.argmin(dim=1)  # (B,)
        return drawn.view(batch_size, candidates, self.action_dim)[torch.arange(batch_size), best]  # (B, A)

    def denoising_error(self, actions: Tensor, cond: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """Mean ‖ε_θ(√ᾱ_t x + √(1−ᾱ_t) ε, t | o) − ε‖² (B,) over ``candidate_score_timesteps``, one ε each, for
        actions x (B, A): low where the denoiser takes x for data. Sample prediction is scored in the same ε
        units, ᾱ_t / (1−ᾱ_t) ‖x̂0 − x‖²."""
        steps = torch.tensor(self.config.candidate_score_timesteps, device=actions.device)  # (M,)
        num_steps = steps.shape[0]
        x = actions.repeat_interleave(num_steps, dim=0)  # (B·M, A)
        t = steps.repeat(actions.shape[0])  # (B·M,)
        eps = torch.randn(x.shape, device=x.device, dtype=x.dtype, generator=generator)  # (B·M, A)
        noisy = self.noise_scheduler.add_noise(x, eps, t)  # (B·M, A)
        output = self.unet.denoise(noisy, t, cond.repeat_interleave(num_steps, dim=0))  # (B·M, A)
        if self.config.prediction_type == "epsilon":
            error = (output - eps).pow(2).sum(dim=-1)  # (B·M,)
        else:
            alpha = self.noise_scheduler.alphas_cumprod.to(x.device, x.dtype)[t]  # (B·M,)
            error = alpha / (1 - alpha) * (output - x).pow(2).sum(dim=-1)
        return error.view(actions.shape[0], num_steps).mean(dim=1)  # (B,)

    def init_candidate(
        self,
        cond: Tensor,
        noise: Tensor | None = None,
        generator: torch.Generator | None = None,
        previous: Tensor | None = None,
    ) -> Tensor:
        """One boundary action (B, A) by ``config.boundary_init``: "noise" samples N(0, I) →
        ``num_inference_steps`` of the sampler; "warm_start" re-noises ``previous`` (the streamed action) and
        denoises it; "one_step" maps N(0, I) in one call. Without ``previous`` (an episode's first tick)
        "warm_start" falls back to "noise"."""
        noise = (
            noise
            if noise is not None
            else torch.randn(
                (cond.shape[0], self.action_dim), device=cond.device, dtype=cond.dtype, generator=generator
            )
        )  # (B, A)
        init = self.config.boundary_init
        if init == "one_step":
            return self.unet.one_step(noise, cond)  # (B, A)
        if init == "warm_start" and previous is not None:
            return self.warm_start(previous, cond, noise, self.config.warm_start_strength, generator)
        return self.sample(cond, noise, generator)

    def sample(
        self, cond: Tensor, noise: Tensor, generator: torch.Generator | None = None, num_steps: int | None = None
    ) -> Tensor:
        """``num_steps`` (default ``num_inference_steps``) steps of the boundary sampler from ``noise`` (B, A)."""
        num_steps = num_steps or self.config.num_inference_steps
        self.sampler.set_timesteps(num_steps)
        return self._denoise_over(self.sampler, self.sampler.timesteps, noise, cond, generator)

    def warm_start(
        self, previous: Tensor, cond: Tensor, noise: Tensor, strength: float, generator: torch.Generator | None = None
    ) -> Tensor:
        """SDEdit-style: ``previous`` (B, A) noised to diffusion step ≈ strength·T, then ``num_inference_steps``
        DDIM steps spread evenly over [strength·T, 0] (trailing spacing of round(N / strength) steps, the last N
        of them). strength → 0 returns ``previous``; 1 re-noises it completely."""
        steps = self.config.num_inference_steps
        timesteps = warm_start_timesteps(self.warm_start_sampler, steps, strength)
        start = timesteps[:1].to(cond.device).expand(previous.shape[0])
        noisy = self.warm_start_sampler.add_noise(previous, noise, start)  # (B, A)
        return self._denoise_over(self.warm_start_sampler, timesteps, noisy, cond, generator)

    def _denoise_over(
        self, scheduler, timesteps: Tensor, sample: Tensor, cond: Tensor, generator: torch.Generator | None
    ) -> Tensor:
        kwargs = {"eta": self.config.ddim_eta} if isinstance(scheduler, DDIMScheduler) else {}
        for t in timesteps:
            t_batch = torch.full((sample.shape[0],), int(t), dtype=torch.long, device=cond.device)
            output = self.unet.denoise(sample, t_batch, cond)  # (B, A)
            sample = scheduler.step(output, int(t), sample, generator=generator, **kwargs).prev_sample
        return sample

    # ---- streaming -----------------------------------------------------------------------------------
    def stream(self, action: Tensor, tau: float, cond: Tensor) -> Tensor:
        """Advance ``action`` (B, A) by one control tick, τ → τ + Δτ, in ``stream_substeps`` Euler steps:

        a ← a + (Δτ / S) · v_θ(a, τ + i Δτ / S | o),   i = 0 … S−1
        """
        substeps = self.config.stream_substeps
        dtau = self.config.stream_dtau / substeps
        for i in range(substeps):
            tau_i = torch.full((action.shape[0],), tau + i * dtau, device=action.device, dtype=action.dtype)
            action = tube.euler_stream(action, self.unet.velocity(action, tau_i, cond), dtau)  # (B, A)
        return action

    # ---- training ------------------------------------------------------------------------------------
    def compute_loss(self, batch: dict[str, Tensor], teacher: TDPModel | None = None) -> tuple[Tensor, dict]:
        """L = L_diff + λ L_stream (+ λ_1 L_one_step once a ``teacher`` is given, + λ_c L_chunk with
        ``chunk_prediction_loss_weight``); L_stream reaches the encoder only with ``stream_loss_trains_encoder``.
        ``batch[ACTION]`` is (B, 2, A) = [a[now−1], a[now]] (``action_delta_indices`` = [−1, 0]), or with the chunk
        loss (B, 1 + H_c, A) = [a[now−1], a[now], …, a[now+H_c−1]] (H_c = ``config.chunk_horizon``); the observations
        are the history ending at "now"."""
        cond = self.encode(self.noisy_observations(batch))  # (B, D)
        actions, action_is_pad = batch[ACTION], batch.get(ACTION_IS_PAD)  # (B, 2 or 1 + H_c, A), (B, ·)
        loss_diffusion = self.diffusion_loss(actions[:, 1], cond)
        stream_cond = cond if self.config.stream_loss_trains_encoder else cond.detach()
        pair_is_pad = None if action_is_pad is None else action_is_pad[:, :2]
        loss_stream = self.stream_loss(actions[:, :2], stream_cond, pair_is_pad)
        loss = loss_diffusion + self.config.stream_loss_weight * loss_stream
        info = {"loss_diffusion": loss_diffusion.item(), "loss_stream": loss_stream.item()}
        if self.chunk_head is not None:
            chunk_is_pad = None if action_is_pad is None else action_is_pad[:, 1:]
            loss_chunk = self.chunk_prediction_loss(actions[:, 1:], cond, chunk_is_pad)
            loss = loss + self.config.chunk_prediction_loss_weight * loss_chunk
            info["loss_chunk_prediction"] = loss_chunk.item()
        if self.config.one_step_loss_weight > 0 and teacher is not None:
            loss_one_step = self.one_step_loss(cond, teacher, batch)
            loss = loss + self.config.one_step_loss_weight * loss_one_step
            info["loss_one_step"] = loss_one_step.item()
        return loss, info

    def noisy_observations(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The batch with N(0, observation_noise_std²) added to ``observation_noise_dims`` (training only)."""
        std = self.config.observation_noise_std
        if std <= 0 or not self.training or not self.config.observation_noise_dims:
            return batch
        noisy = dict(batch)
        for key, dims in self.config.observation_noise_dims.items():
            x = batch[key].clone()  # (B, S, D)
            x[..., dims] += std * torch.randn_like(x[..., dims])
            noisy[key] = x
        return noisy

    def diffusion_loss(self, x0: Tensor, cond: Tensor) -> Tensor:
        """DDPM on the action at the end of the observation history, x0 = a[now] (B, A):
        x_t = √ᾱ_t x0 + √(1−ᾱ_t) ε,  L_diff = ‖ε − ε_θ(x_t, t | o)‖² (or ‖x0 − x̂0‖² for sample prediction)."""
        eps = torch.randn_like(x0)  # (B, A)
        timesteps = torch.randint(0, self.config.num_train_timesteps, (x0.shape[0],), device=x0.device)
        noisy = self.noise_scheduler.add_noise(x0, eps, timesteps)  # (B, A)
        target = eps if self.config.prediction_type == "epsilon" else x0
        return F.mse_loss(self.unet.denoise(noisy, timesteps, cond), target)

    def stream_loss(self, actions: Tensor, cond: Tensor, action_is_pad: Tensor | None = None) -> Tensor:
        """ "now" is tick j ∈ {1 … H_e} of a chunk, so the streaming step into it runs over τ ∈ [τ_{j−1}, τ_j] of
        the segment of ξ from a[now−1] to a[now] (``actions`` (B, 2, A)). Draw τ there (τ_{j−1} itself with one
        sub-step per tick, uniform inside the tick otherwise), a ~ N(ξ(τ), σ(τ)²), and match
        v*(a, τ) = ξ'(τ) − k (a − ξ(τ)). j reaches H_e (one tick past a chunk's last streamed tick) because
        ``stream_only`` streams that tick too. Pairs with a padded action are masked out."""
        cfg = self.config
        batch_size, device, dtype = actions.shape[0], actions.device, actions.dtype
        tick = torch.randint(1, cfg.n_action_steps + 1, (batch_size,), device=device)  # j ∈ {1 … H_e}
        tau_start = (tick - 1).to(dtype) * cfg.stream_dtau  # (B,) τ_{j−1}
        knot_times = torch.stack([tau_start, tau_start + cfg.stream_dtau], dim=1)  # (B, 2)
        tau = tau_start
        if cfg.stream_substeps > 1:
            tau = tau + torch.rand(batch_size, device=device, dtype=dtype) * cfg.stream_dtau  # (B,)
        xi, xi_dot = tube.nominal_trajectory(actions, knot_times, tau)  # (B, A), (B, A)
        a = tube.sample_tube(xi, tau, cfg.sigma0, cfg.k)  # (B, A)
        v_target = tube.target_velocity(a, xi, xi_dot, cfg.k)  # (B, A)
        per_sample = F.mse_loss(self.unet.velocity(a, tau, cond), v_target, reduction="none").mean(dim=-1)  # (B,)
        if action_is_pad is None:
            return per_sample.mean()
        return _masked_mean(per_sample, ~action_is_pad.any(dim=1))  # both knots inside the episode

    def chunk_prediction_loss(self, chunk: Tensor, cond: Tensor, chunk_is_pad: Tensor | None = None) -> Tensor:
        """The auxiliary loss (not in the paper): a linear head reads the next H_c actions (B, H_c, A) from the
        observation features, L_chunk = ‖W o + b − a[now : now + H_c]‖², actions past the episode's end masked out."""
        predicted = self.chunk_head(cond).view(chunk.shape)  # (B, H_c, A)
        per_action = (predicted - chunk).pow(2).mean(dim=-1)  # (B, H_c)
        if chunk_is_pad is None:
            return per_action.mean()
        return _masked_mean(per_action, ~chunk_is_pad)

    def one_step_loss(self, cond: Tensor, teacher: TDPModel, batch: dict[str, Tensor]) -> Tensor:
        """Distil the teacher's deterministic sampler into one call (Luhman & Luhman's one-step distillation):
        for noise z, the teacher's ``one_step_teacher_steps``-step DDIM sample x̂0(z | o) is a function of z, so
        regressing it keeps the mode z leads to instead of averaging modes. L_one = ‖f_θ(z | o) − x̂0(z | o)‖²."""
        noise = torch.randn((cond.shape[0], self.action_dim), device=cond.device, dtype=cond.dtype)  # (B, A)
        with torch.no_grad():
            teacher_cond = teacher.encode(batch)
            target = teacher.teacher_sample(teacher_cond, noise)  # (B, A)
        return F.mse_loss(self.unet.one_step(noise, cond), target)

    def teacher_sample(self, cond: Tensor, noise: Tensor) -> Tensor:
        """Deterministic DDIM (η = 0) over ``one_step_teacher_steps`` steps, the one-step student's target."""
        teacher = DDIMScheduler.from_config(self.noise_scheduler.config)
        teacher.set_timesteps(self.config.one_step_teacher_steps)
        sample = noise
        for t in teacher.timesteps:
            t_batch = torch.full((noise.shape[0],), int(t), dtype=torch.long, device=cond.device)
            sample = teacher.step(self.unet.denoise(sample, t_batch, cond), int(t), sample, eta=0.0).prev_sample
        return sample


def _masked_mean(values: Tensor, valid: Tensor) -> Tensor:
    """Mean of ``values`` where ``valid`` (same shape) is true; 0 when none is."""
    return (values * valid).sum() / valid.sum().clamp_min(1)


def warm_start_timesteps(scheduler: DDIMScheduler, num_steps: int, strength: float) -> Tensor:
    """The last ``num_steps`` timesteps of a trailing-spaced DDIM schedule of round(num_steps / strength) steps:
    they start at ≈ strength·T and are spaced T / round(num_steps / strength) apart down to the last one."""
    total = min(max(num_steps, round(num_steps / strength)), scheduler.config.num_train_timesteps)
    scheduler.set_timesteps(total)
    return scheduler.timesteps[-num_steps:]


def _ema_warmup_avg_fn(power: float, max_decay: float):
    """AveragedModel multi-average function with Diffusion Policy's EMA warm-up schedule."""

    def update(ema_params: list[Tensor], params: list[Tensor], num_averaged: Tensor) -> None:
        decay = min(1.0 - (1.0 + float(num_averaged)) ** -power, max_decay)
        torch._foreach_lerp_(ema_params, params, 1.0 - decay)

    return update


class TDPPolicy(PreTrainedPolicy):
    """Tube Diffusion Policy. One ``select_action`` call per control tick, batched over environments.

    Per tick: the observation is checked, its features are pushed to the history and encoded once. At a chunk
    boundary (every ``n_action_steps`` ticks) the action is a fresh sample (``boundary_init``); at the other
    ticks the previous action is streamed one tick along the learned field, conditioned on the current
    observation.
    """

    config_class = TDPConfig
    name = "tdp"

    def __init__(self, config: TDPConfig, dataset_meta=None, **kwargs):
        super().__init__(config)
        config.apply_drop_input_features(set(dataset_meta.features) if dataset_meta is not None else None)
        if dataset_meta is not None:
            _take_tactile_layout_from_dataset(config, dataset_meta.features)
        config.validate_features()
        self.config = config
        self.model = TDPModel(config)
        if dataset_meta is not None and self.model.encoder.pca_keys:
            self.fit_tactile_pca(dataset_meta)
        self.ema = (
            AveragedModel(
                self.model, multi_avg_fn=_ema_warmup_avg_fn(config.ema_power, config.ema_max_decay), use_buffers=True
            )
            if config.use_ema
            else None
        )
        if self.ema is not None:
            self.ema.requires_grad_(False)
            self.ema.module.config = config  # one config for both copies (deepcopy made a second)
        if config.compile_model:
            self._compile_acting_unet()
        self.reset()

    @torch.no_grad()
    def fit_tactile_pca(self, dataset_meta) -> dict[str, float]:
        """Fit the "pca" tactile encoders on the training data, as the policy will receive it (the TDP
        pre-processor's normalisation): up to ``tactile_pca_fit_frames`` evenly spaced frames of the dataset at
        ``dataset_meta.root``. Returns, per key, the variance fraction the kept components explain."""
        from .dataset_tools import feature_frames
        from .processor_tdp import make_tdp_pre_post_processors

        preprocessor, _ = make_tdp_pre_post_processors(self.config, dataset_meta.stats)
        explained = {}
        for key in self.model.encoder.pca_keys:
            frames = torch.from_numpy(feature_frames(dataset_meta.root, key, self.config.tactile_pca_fit_frames))
            normalised = preprocessor({key: frames})[key].cpu()  # (N, D)
            ratios = self.model.encoder.tactile_encoder(key).fit(normalised)
            explained[key] = float(ratios.sum())
        return explained

    # ---- LeRobot hooks -------------------------------------------------------------------------------
    def get_optim_params(self):
        return self.model.parameters()

    def update(self) -> None:
        """Called by lerobot-train after every optimizer step."""
        if self.ema is not None:
            self.ema.update_parameters(self.model)

    def reset(self) -> None:
        """Start a new episode: clear the observation history and the streaming state."""
        # Per-step observation features of the last n_obs_steps ticks: each observation is encoded once.
        self._features: deque[Tensor] = deque(maxlen=self.config.n_obs_steps)
        self._tick = 0
        self._action: Tensor | None = None  # normalised action being streamed, (B, A)
        self._tau = 0.0
        self._chunk_cond: Tensor | None = None
        self._checked_shapes: tuple | None = None  # observation shapes checked at this episode's first tick

    def generate_model_card(self, dataset_repo_id, model_type, license, tags, cfg=None, dataset_meta=None):
        """The TDP model card pushed by ``push_model_to_hub`` (see ``lerobot_tdp.hub``)."""
        from .hub import build_model_card

        return build_model_card(
            self.config,
            dataset_repo_id,
            license,
            tags,
            cfg=cfg,
            dataset_meta=dataset_meta,
            ema_weights=self.ema is not None and not self.config.use_ema,
        )

    @property
    def inference_model(self) -> TDPModel:
        """The EMA weights when kept, else the trained ones."""
        return self.ema.module if self.ema is not None else self.model

    def _compile_acting_unet(self) -> None:
        """Wrap the acting U-Net's forward in ``torch.compile`` (compiled lazily on its first call). The method
        is wrapped, not the module, so state-dict keys and checkpoints stay the same."""
        unet = self.inference_model.unet
        unet.forward = torch.compile(unet.forward, mode=self.config.compile_mode, dynamic=False)
        unet._tdp_compiled = True

    # ---- checkpoints ---------------------------------------------------------------------------------
    @classmethod
    def _load_as_safetensor(cls, model: TDPPolicy, model_file: str, map_location: str, strict: bool) -> TDPPolicy:
        """Load strictly: a missing or unexpected key is an error naming the keys (LeRobot's loader would
        only log them, and TDP would then act with untrained EMA weights). A file of acting weights only (a
        Hub push, see ``push_model_to_hub``) loads into a policy with ``use_ema=False``. So does a training
        checkpoint, which then acts with its trained weights: its EMA copy is left out, and the log says so."""
        from safetensors.torch import load_file

        state = load_file(model_file, device="cpu")
        expected = set(model.state_dict())
        missing, unexpected = sorted(expected - set(state)), sorted(set(state) - expected)
        if model.ema is None and not missing and unexpected and all(k.startswith("ema.") for k in unexpected):
            logging.getLogger(__name__).warning(
                "%s holds an EMA copy of the weights (%d tensors); with use_ema=false the policy acts with the "
                "trained weights and leaves the EMA copy out.",
                model_file,
                len(unexpected),
            )
            state = {k: v for k, v in state.items() if k in expected}
            unexpected = []
        if missing or unexpected:
            hint = ""
            if any(k.startswith("ema.") for k in missing) and not any(k.startswith("ema.") for k in state):
                hint = (
                    " The file holds no EMA weights (a Hub push holds the acting weights only, with use_ema=false "
                    "in its config.json): load it with use_ema=false, or use a training checkpoint."
                )
            raise ValueError(
                f"{model_file} does not match this TDP policy: {len(missing)} missing key(s) {missing[:6]}"
                f"{'…' if len(missing) > 6 else ''}, {len(unexpected)} unexpected key(s) {unexpected[:6]}"
                f"{'…' if len(unexpected) > 6 else ''}.{hint}"
            )
        model.load_state_dict(state, strict=True)
        return model

    def acting_state_dict(self, state_dict: dict[str, Tensor] | None = None) -> dict[str, Tensor]:
        """The weights that act, under the keys of a ``use_ema=False`` policy: the EMA copy when kept."""
        state_dict = state_dict if state_dict is not None else self.state_dict()
        if self.ema is None:
            return dict(state_dict)
        prefix = "ema.module."
        return {"model." + k[len(prefix) :]: v for k, v in state_dict.items() if k.startswith(prefix)}

    def push_model_to_hub(self, cfg, peft_model=None, state_dict=None, dataset_meta=None):
        """Push what acts: the EMA weights stored as the model's own (half the size of a training checkpoint,
        which keeps both to resume from), with ``use_ema=false`` in the pushed config. Loading the repo id
        gives the same actions as the training checkpoint."""
        if peft_model is not None or self.ema is None:
            return super().push_model_to_hub(
                cfg, peft_model=peft_model, state_dict=state_dict, dataset_meta=dataset_meta
            )
        acting = deepcopy(self.config)
        acting.use_ema = False
        original = self.config
        self.config = acting
        try:
            return super().push_model_to_hub(
                cfg, state_dict=self.acting_state_dict(state_dict), dataset_meta=dataset_meta
            )
        finally:
            self.config = original

    # ---- training ------------------------------------------------------------------------------------
    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        self._check_shapes(batch, history=True)
        if ACTION not in batch:
            raise ValueError(f"Training batch has no '{ACTION}' key; keys seen: {sorted(batch)}.")
        expected = (len(self.config.action_delta_indices), self.model.action_dim)
        if tuple(batch[ACTION].shape[1:]) != expected:
            raise ValueError(
                f"'{ACTION}' has shape {tuple(batch[ACTION].shape)}, expected (B, {expected[0]}, {expected[1]}) "
                f"(action_delta_indices={self.config.action_delta_indices})."
            )
        self._check_finite(batch, [*self.model.encoder.input_keys, ACTION])
        return self.model.compute_loss(batch, teacher=self._one_step_teacher())

    def _one_step_teacher(self) -> TDPModel | None:
        """The EMA model once it has averaged ``one_step_start_step`` updates (the distillation's teacher)."""
        if self.config.one_step_loss_weight <= 0 or self.ema is None:
            return None
        return self.ema.module if int(self.ema.n_averaged) >= self.config.one_step_start_step else None

    # ---- inference -----------------------------------------------------------------------------------
    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """One control tick → normalised action (B, A) (the post-processor unnormalises it)."""
        batch_size = self._check_tick(batch)
        if self._action is not None and self._action.shape[0] != batch_size:
            raise ValueError(
                f"Batch size changed from {self._action.shape[0]} to {batch_size} within an episode; "
                "call reset() first."
            )
        model = self.inference_model
        mode = self.config.inference_mode
        boundary = self._tick % self.config.n_action_steps == 0
        # (B, D), shared by the boundary init and streaming; None on the open-loop ticks that need no encoding
        cond = self._push_features(model, batch) if self._encodes_this_tick(boundary) else None
        if mode == "diffusion_only" or self._action is None or (boundary and mode != "stream_only"):
            previous = self._action if mode == "tdp" else None
            self._action = model.generate(cond, noise=noise, previous=previous)  # (B, A)
            self._tau = 0.0
            self._chunk_cond = cond
        else:
            if boundary:  # stream_only: no re-initialisation, but τ restarts with the chunk
                self._tau = 0.0
                self._chunk_cond = cond
            field_cond = self._chunk_cond if mode == "open_loop_stream" else cond
            self._action = model.stream(self._action, self._tau, field_cond)  # (B, A)
            self._tau += self.config.stream_dtau
        self._tick += 1
        return self._action

    @torch.no_grad()
    def predict_action_chunk(
        self, batch: dict[str, Tensor], noise: Tensor | None = None, init: Tensor | None = None
    ) -> Tensor:
        """``n_action_steps`` normalised actions (B, H_e, A) from the current observation: the boundary sample
        (or ``init`` (B, A), normalised, e.g. the one ``select_action`` just drew), then the field integrated one
        tick at a time with that same observation (for chunk consumers such as LeRobot's async inference). Uses the
        history ``select_action`` filled (under ``open_loop_stream``, the ticks it encoded), else the batch itself
        (one step, repeated ``n_obs_steps`` times, as LeRobot's queues start an episode; or (B, n_obs_steps, ...))."""
        model = self.inference_model
        if self._features:
            cond = model.encoder.condition(torch.stack(list(self._features), dim=1))  # (B, D) select_action's
        else:
            cond = model.encode(self._history_from_batch(batch))  # (B, D)
        expected = (cond.shape[0], model.action_dim)
        if init is not None and init.shape != expected:
            raise ValueError(f"init has shape {tuple(init.shape)}; it must be (batch, action_dim) = {expected}.")
        action = model.generate(cond, noise=noise) if init is None else init  # (B, A)
        chunk = [action]
        for j in range(self.config.n_action_steps - 1):
            action = model.stream(action, j * self.config.stream_dtau, cond)
            chunk.append(action)
        return torch.stack(chunk, dim=1)  # (B, H_e, A)

    # ---- helpers -------------------------------------------------------------------------------------
    def _encodes_this_tick(self, boundary: bool) -> bool:
        """Whether this tick's observation must be encoded. Open-loop streaming conditions the field on the
        chunk-start observation, so inside a chunk it encodes only the last n_obs_steps − 1 ticks before the next
        boundary, whose features enter that boundary's history; every other mode encodes every tick."""
        if self.config.inference_mode != "open_loop_stream" or boundary or self._action is None:
            return True
        ticks_to_boundary = self.config.n_action_steps - self._tick % self.config.n_action_steps
        return ticks_to_boundary < self.config.n_obs_steps

    def _push_features(self, model: TDPModel, batch: dict[str, Tensor]) -> Tensor:
        """Encode this tick's observation, append it to the feature history (filled with copies of the
        first observation at an episode start, as LeRobot's queues do) and return the conditioning."""
        current = {key: batch[key].unsqueeze(1) for key in model.encoder.input_keys}  # (B, 1, ...)
        features = model.encoder.encode_steps(current)[:, 0]  # (B, per_step)
        while len(self._features) < self.config.n_obs_steps - 1:
            self._features.append(features)
        self._features.append(features)
        return model.encoder.condition(torch.stack(list(self._features), dim=1))  # (B, D)

    def _history_from_batch(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        history = {}
        for key in self.model.encoder.input_keys:
            if key not in batch:
                self._check_shapes(batch, history=False)  # names the missing key
            x = batch[key]
            single = x.ndim == len(self.config.input_features[key].shape) + 1
            history[key] = x.unsqueeze(1).expand(-1, self.config.n_obs_steps, *x.shape[1:]) if single else x
        self._check_shapes(history, history=True)
        self._check_finite(history, self.model.encoder.input_keys)
        return history

    def _check_tick(self, batch: dict[str, Tensor]) -> int:
        """Per tick: shapes checked in full at the episode's first tick (and whenever they change), then one
        fused finiteness check over every input (a single host sync). Returns the batch size."""
        keys = self.model.encoder.input_keys
        shapes = tuple(tuple(batch[k].shape) if isinstance(batch.get(k), Tensor) else None for k in keys)
        if shapes != self._checked_shapes:
            self._check_shapes(batch, history=False)
            self._checked_shapes = shapes
        self._check_finite(batch, keys)
        return shapes[0][0]

    def _check_shapes(self, batch: dict[str, Tensor], history: bool) -> int:
        """Every input key present and shaped (B, [n_obs_steps,] *feature_shape). Returns B."""
        batch_sizes = set()
        for key in self.model.encoder.input_keys:
            feature_shape = tuple(self.config.input_features[key].shape)
            lead = ("B", self.config.n_obs_steps) if history else ("B",)
            expected = "(" + ", ".join(str(d) for d in (*lead, *feature_shape)) + ")"
            if key not in batch:
                raise ValueError(
                    f"Observation '{key}' is missing (expected shape {expected}); keys seen: {sorted(batch)}."
                )
            x = batch[key]
            if not isinstance(x, Tensor):
                raise ValueError(
                    f"Observation '{key}' must be a torch.Tensor of shape {expected}, got {type(x).__name__}."
                )
            ok = x.ndim == len(lead) + len(feature_shape) and tuple(x.shape[len(lead) :]) == feature_shape
            if history and ok:
                ok = x.shape[1] == self.config.n_obs_steps
            if not ok:
                raise ValueError(f"Observation '{key}' has shape {tuple(x.shape)}, expected {expected}.")
            batch_sizes.add(x.shape[0])
        if len(batch_sizes) > 1:
            raise ValueError(f"Observations disagree on the batch size: {sorted(batch_sizes)}.")
        return batch_sizes.pop()

    @staticmethod
    def _check_finite(batch: dict[str, Tensor], keys: list[str]) -> None:
        """One fused check (one host sync); only on failure is the offending key looked for."""
        floats = [batch[k] for k in keys if batch[k].is_floating_point()]
        if not floats or bool(torch.stack([torch.isfinite(x).all() for x in floats]).all()):
            return
        for key in keys:
            x = batch[key]
            if x.is_floating_point() and not torch.isfinite(x).all():
                bad = int((~torch.isfinite(x)).sum())
                raise ValueError(f"'{key}' contains {bad} non-finite value(s) (NaN or inf) out of {x.numel()}.")


def _take_tactile_layout_from_dataset(config: TDPConfig, dataset_features: dict) -> None:
    """Set ``config.tactile_layout`` from the dataset's features when the config leaves it open and every
    tactile vector declares the same layout (see ``dataset_tools.tactile_feature``)."""
    if config.tactile_layout is not None:
        return
    from .dataset_tools import layout_from_feature

    layouts = {
        layout_from_feature(dataset_features[k])
        for k, ft in config.tactile_features.items()
        if len(ft.shape) == 1 and k in dataset_features
    }
    if len(layouts) == 1 and None not in layouts:
        config.tactile_layout = layouts.pop()
        logging.getLogger(__name__).info("tactile_layout %s taken from the dataset's features.", config.tactile_layout)

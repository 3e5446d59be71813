"""Tube Diffusion Policy: a thin ``TDPPolicy`` (queues, per-tick schedule, EMA) over a core ``TDPModel``
(``compute_loss``, ``denoise``, ``stream``)."""

from __future__ import annotations

from collections import deque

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
    """Observation encoder + dual-time U-Net + the DDPM/DDIM schedules.

    Mode convention of the U-Net: denoising embeds diffusers' timestep t ∈ {0..K-1} as t + 1 with τ = 0;
    streaming embeds 0 with τ ∈ [0, 1]. So 0 unambiguously means streaming.
    """

    def __init__(self, config: TDPConfig):
        super().__init__()
        self.config = config
        self.action_dim = config.output_features[ACTION].shape[0]
        self.encoder = ObservationEncoder(config)
        self.unet = DualTimeConditionalUnet(
            action_dim=self.action_dim,
            obs_cond_dim=self.encoder.cond_dim,
            down_dims=tuple(config.down_dims),
            diffusion_step_embed_dim=config.diffusion_step_embed_dim,
            tau_embed_dim=config.tau_embed_dim,
            tau_embed_scale=config.tau_embed_scale,
            n_groups=config.n_groups,
            use_film_scale=config.use_film_scale_modulation,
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
        self.ddim_scheduler = DDIMScheduler.from_config(self.noise_scheduler.config)

    # ---- conditioning --------------------------------------------------------------------------------
    def encode(self, obs_history: dict[str, Tensor]) -> Tensor:
        """{key: (B, n_obs_steps, ...)} → FiLM conditioning (B, D). Compute once per tick and reuse."""
        return self.encoder(obs_history)

    # ---- the two modes -------------------------------------------------------------------------------
    def predict_noise(self, noisy_action: Tensor, timesteps: Tensor, cond: Tensor) -> Tensor:
        zeros = torch.zeros_like(timesteps, dtype=noisy_action.dtype)
        return self.unet(noisy_action, timesteps + 1, zeros, cond)  # (B, A)

    def predict_velocity(self, action: Tensor, tau: Tensor, cond: Tensor) -> Tensor:
        zeros = torch.zeros_like(tau)
        return self.unet(action, zeros, tau, cond)  # (B, A)

    # ---- inference -----------------------------------------------------------------------------------
    def denoise(self, cond: Tensor, noise: Tensor | None = None, generator: torch.Generator | None = None,
                init: Tensor | None = None, strength: float = 1.0) -> Tensor:
        """DDIM with ``num_inference_steps`` steps → normalised action (B, A). From N(0, I) by default; with
        ``init`` (B, A), from ``init`` noised to step ``strength · T`` (only the DDIM steps at or below it run)."""
        if self.ddim_scheduler.num_inference_steps != self.config.num_inference_steps:
            self.ddim_scheduler.set_timesteps(self.config.num_inference_steps)  # follows config edits
        batch = cond.shape[0]
        sample = noise if noise is not None else torch.randn(
            (batch, self.action_dim), device=cond.device, dtype=cond.dtype, generator=generator
        )  # (B, A)
        timesteps = self.ddim_scheduler.timesteps
        if init is not None:
            below = timesteps[timesteps <= strength * self.config.num_train_timesteps]
            timesteps = below if len(below) else timesteps[-1:]
            start = torch.full((batch,), int(timesteps[0]), dtype=torch.long, device=cond.device)
            sample = self.ddim_scheduler.add_noise(init, sample, start)  # (B, A)
        for t in timesteps:
            timesteps_b = torch.full((batch,), int(t), dtype=torch.long, device=cond.device)
            model_output = self.predict_noise(sample, timesteps_b, cond)  # (B, A)
            sample = self.ddim_scheduler.step(model_output, t, sample, generator=generator).prev_sample
        return sample

    def stream(self, action: Tensor, tau: float, cond: Tensor) -> Tensor:
        """Advance ``action`` (B, A) by one control tick, τ → τ + Δτ, in ``stream_substeps`` Euler steps."""
        substeps = self.config.stream_substeps
        dtau = self.config.stream_dtau / substeps
        for i in range(substeps):
            tau_i = torch.full((action.shape[0],), tau + i * dtau, device=action.device, dtype=action.dtype)
            action = tube.euler_stream(action, self.predict_velocity(action, tau_i, cond), dtau)  # (B, A)
        return action

    # ---- training ------------------------------------------------------------------------------------
    def compute_loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """L = L_diff + λ L_stream on one batch.

        ``batch[ACTION]`` is (B, 2, A) = [a[now-1], a[now]] (``action_delta_indices`` = [-1, 0]), the
        observations are the history ending at "now".
        - L_diff: DDPM noising of x0 = a[now], the action at the end of the observation history.
        - L_stream: "now" is tick j ∈ {1..H_e-1} of a chunk, so the streaming step into it runs over the
          segment τ ∈ [τ_{j-1}, τ_j] of ξ between a[now-1] and a[now]; draw τ there (the knot itself with
          one sub-step per tick, uniformly inside the tick otherwise), a from the tube, match v*.
        """
        cfg = self.config
        actions = batch[ACTION]  # (B, 2, A)
        batch_size = actions.shape[0]
        cond = self.encode(batch)  # (B, D)
        device, dtype = actions.device, actions.dtype

        x0 = actions[:, 1]  # (B, A)
        eps = torch.randn_like(x0)  # (B, A)
        timesteps = torch.randint(0, cfg.num_train_timesteps, (batch_size,), device=device)
        noisy = self.noise_scheduler.add_noise(x0, eps, timesteps)  # (B, A)
        pred = self.predict_noise(noisy, timesteps, cond)  # (B, A)
        loss_diffusion = F.mse_loss(pred, eps if cfg.prediction_type == "epsilon" else x0)

        tick = torch.randint(1, max(cfg.n_action_steps, 2), (batch_size,), device=device)  # j ∈ {1..H_e-1}
        tau_start = (tick - 1).to(dtype) * cfg.stream_dtau  # (B,) τ_{j-1}
        knot_times = torch.stack([tau_start, tau_start + cfg.stream_dtau], dim=1)  # (B, 2)
        tau = tau_start
        if cfg.stream_substeps > 1:
            tau = tau + torch.rand(batch_size, device=device, dtype=dtype) * cfg.stream_dtau  # (B,)
        xi, xi_dot = tube.nominal_trajectory(actions, knot_times, tau)  # (B, A), (B, A)
        a = tube.sample_tube(xi, tau, cfg.sigma0, cfg.k)  # (B, A)
        v_target = tube.target_velocity(a, xi, xi_dot, cfg.k)  # (B, A)
        v_pred = self.predict_velocity(a, tau, cond)  # (B, A)
        per_sample = F.mse_loss(v_pred, v_target, reduction="none").mean(dim=-1)  # (B,)
        if ACTION_IS_PAD in batch:
            valid = ~batch[ACTION_IS_PAD].any(dim=1)  # (B,) both knots inside the episode
            loss_stream = (per_sample * valid).sum() / valid.sum().clamp_min(1)
        else:
            loss_stream = per_sample.mean()

        loss = loss_diffusion + cfg.stream_loss_weight * loss_stream
        return loss, {"loss_diffusion": loss_diffusion.item(), "loss_stream": loss_stream.item()}


def _ema_warmup_avg_fn(power: float, max_decay: float):
    """AveragedModel multi-average function with Diffusion Policy's EMA warm-up schedule."""

    def update(ema_params: list[Tensor], params: list[Tensor], num_averaged: Tensor) -> None:
        decay = min(1.0 - (1.0 + float(num_averaged)) ** -power, max_decay)
        torch._foreach_lerp_(ema_params, params, 1.0 - decay)

    return update


class TDPPolicy(PreTrainedPolicy):
    """Tube Diffusion Policy. One ``select_action`` call per control tick, batched over environments.

    Per tick: the observation is checked, pushed to the history queues and encoded once. At a chunk
    boundary (every ``n_action_steps`` ticks) the action is a fresh DDIM sample; at the other ticks the
    previous action is streamed one tick along the learned field, conditioned on the current observation.
    """

    config_class = TDPConfig
    name = "tdp"

    def __init__(self, config: TDPConfig, dataset_meta=None, **kwargs):
        super().__init__(config)
        config.apply_drop_input_features(set(dataset_meta.features) if dataset_meta is not None else None)
        config.validate_features()
        self.config = config
        self.model = TDPModel(config)
        self.ema = (
            AveragedModel(self.model, multi_avg_fn=_ema_warmup_avg_fn(config.ema_power, config.ema_max_decay),
                          use_buffers=True)
            if config.use_ema
            else None
        )
        if self.ema is not None:
            self.ema.requires_grad_(False)
            self.ema.module.config = config  # one config for both copies (deepcopy made a second)
        if config.compile_model:
            self._compile_acting_unet()
        self.reset()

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

    def generate_model_card(self, dataset_repo_id, model_type, license, tags, cfg=None, dataset_meta=None):
        """The TDP model card pushed by ``push_model_to_hub`` (see ``lerobot_tdp.hub``)."""
        from .hub import build_model_card

        return build_model_card(self.config, dataset_repo_id, license, tags, cfg=cfg, dataset_meta=dataset_meta)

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

    # ---- training ------------------------------------------------------------------------------------
    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        self._check_observations(batch, history=True)
        if ACTION not in batch:
            raise ValueError(f"Training batch has no '{ACTION}' key; keys seen: {sorted(batch)}.")
        expected = (len(self.config.action_delta_indices), self.model.action_dim)
        if tuple(batch[ACTION].shape[1:]) != expected:
            raise ValueError(
                f"'{ACTION}' has shape {tuple(batch[ACTION].shape)}, expected (B, {expected[0]}, {expected[1]}) "
                f"(action_delta_indices={self.config.action_delta_indices})."
            )
        _check_finite(ACTION, batch[ACTION])
        return self.model.compute_loss(batch)

    # ---- inference -----------------------------------------------------------------------------------
    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """One control tick → normalised action (B, A) (the post-processor unnormalises it)."""
        batch_size = self._check_observations(batch, history=False)
        if self._action is not None and self._action.shape[0] != batch_size:
            raise ValueError(
                f"Batch size changed from {self._action.shape[0]} to {batch_size} within an episode; "
                "call reset() first."
            )
        model = self.inference_model
        cond = self._push_features(model, batch)  # (B, D), shared by DDIM and streaming
        mode = self.config.inference_mode
        boundary = self._tick % self.config.n_action_steps == 0
        if mode == "diffusion_only" or self._action is None or (boundary and mode != "stream_only"):
            warm = self.config.boundary_init == "warm_start" and mode == "tdp" and self._action is not None
            self._action = model.denoise(  # (B, A)
                cond, noise=noise, init=self._action if warm else None, strength=self.config.warm_start_strength
            )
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
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """``n_action_steps`` normalised actions (B, H_e, A) from the current observation: the DDIM sample,
        then the field integrated one tick at a time with that same observation (for chunk consumers such
        as LeRobot's async inference). Uses the queued history when ``select_action`` filled it, else the
        batch itself (single step or (B, n_obs_steps, ...))."""
        model = self.inference_model
        if self._features:
            cond = torch.cat(list(self._features), dim=-1)  # (B, D) history filled by select_action
        else:
            cond = model.encode(self._history_from_batch(batch))  # (B, D)
        action = model.denoise(cond, noise=noise)  # (B, A)
        chunk = [action]
        for j in range(self.config.n_action_steps - 1):
            action = model.stream(action, j * self.config.stream_dtau, cond)
            chunk.append(action)
        return torch.stack(chunk, dim=1)  # (B, H_e, A)

    # ---- helpers -------------------------------------------------------------------------------------
    def _push_features(self, model: TDPModel, batch: dict[str, Tensor]) -> Tensor:
        """Encode this tick's observation, append it to the feature history (filled with copies of the
        first observation at an episode start, as LeRobot's queues do) and return the conditioning."""
        current = {key: batch[key].unsqueeze(1) for key in model.encoder.input_keys}  # (B, 1, ...)
        features = model.encoder.encode_steps(current)[:, 0]  # (B, per_step)
        while len(self._features) < self.config.n_obs_steps - 1:
            self._features.append(features)
        self._features.append(features)
        return torch.cat(list(self._features), dim=-1)  # (B, S·per_step)

    def _history_from_batch(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        history = {}
        for key in self.model.encoder.input_keys:
            x = batch[key]
            single = x.ndim == len(self.config.input_features[key].shape) + 1
            history[key] = x.unsqueeze(1).expand(-1, self.config.n_obs_steps, *x.shape[1:]) if single else x
        self._check_observations(history, history=True)
        return history

    def _check_observations(self, batch: dict[str, Tensor], history: bool) -> int:
        """Every input key present, shaped (B, [n_obs_steps,] *feature_shape) and finite. Returns B."""
        batch_sizes = set()
        for key in self.model.encoder.input_keys:
            feature_shape = tuple(self.config.input_features[key].shape)
            lead = ("B", self.config.n_obs_steps) if history else ("B",)
            expected = "(" + ", ".join(str(d) for d in (*lead, *feature_shape)) + ")"
            if key not in batch:
                raise ValueError(f"Observation '{key}' is missing (expected shape {expected}); keys seen: {sorted(batch)}.")
            x = batch[key]
            if not isinstance(x, Tensor):
                raise ValueError(f"Observation '{key}' must be a torch.Tensor of shape {expected}, got {type(x).__name__}.")
            ok = x.ndim == len(lead) + len(feature_shape) and tuple(x.shape[len(lead):]) == feature_shape
            if history and ok:
                ok = x.shape[1] == self.config.n_obs_steps
            if not ok:
                raise ValueError(f"Observation '{key}' has shape {tuple(x.shape)}, expected {expected}.")
            batch_sizes.add(x.shape[0])
            _check_finite(key, x)
        if len(batch_sizes) > 1:
            raise ValueError(f"Observations disagree on the batch size: {sorted(batch_sizes)}.")
        return batch_sizes.pop()


def _check_finite(key: str, x: Tensor) -> None:
    if x.is_floating_point() and not torch.isfinite(x).all():
        bad = int((~torch.isfinite(x)).sum())
        raise ValueError(f"'{key}' contains {bad} non-finite value(s) (NaN or inf) out of {x.numel()}.")

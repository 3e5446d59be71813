"""Dual-time conditional network over a single action: a FiLM residual MLP with U-Net skips.

The network ε_θ / v_θ(a, s, τ | o) takes one action ``a`` (B, A), a step input ``s`` and a trajectory time
``τ``, each with its own sinusoidal embedding, and FiLM-conditions every residual block on
[emb(s), emb(τ), obs features]. In the paper's terms it is the "dual-time conditional 1D U-Net"; over one
action there is no time axis to down-sample, so it is Diffusion Policy's ConditionalUnet1D with linear layers
where the strided convolutions were: residual blocks of widths ``down_dims`` going in, the same widths coming
back out, each joined to the block of equal width on the way in (the skips).

The step input selects the mode. This is the one place that convention lives (``MODES``):

    s = 0            streaming: v_θ(a, τ | o), τ ∈ [0, 1]
    s = t + 1        denoising at diffusers timestep t ∈ {0 … K−1}, τ = 0: the DDPM noise ε (or x0)
    s = K + 1        one-step generation from noise, τ = 0: a sample in one call (distilled, optional)

Use ``velocity`` / ``denoise`` / ``one_step`` rather than ``forward`` with raw step values.
"""

from __future__ import annotations

import torch
from lerobot.policies.diffusion.modeling_diffusion import DiffusionSinusoidalPosEmb
from torch import Tensor, nn


class FiLMResidualBlock(nn.Module):
    """Two Linear-GroupNorm-Mish layers with FiLM (scale and bias) from ``cond`` in between, plus a residual."""

    def __init__(self, in_dim: int, out_dim: int, cond_dim: int, n_groups: int, use_film_scale: bool = True):
        super().__init__()
        self.use_film_scale = use_film_scale
        self.layer1 = nn.Sequential(nn.Linear(in_dim, out_dim), nn.GroupNorm(n_groups, out_dim), nn.Mish())
        self.layer2 = nn.Sequential(nn.Linear(out_dim, out_dim), nn.GroupNorm(n_groups, out_dim), nn.Mish())
        film_dim = 2 * out_dim if use_film_scale else out_dim
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, film_dim))
        self.residual = nn.Linear(in_dim, out_dim) if in_dim != out_dim else nn.Identity()

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        h = self.layer1(x)  # (B, out)
        film = self.film(cond)  # (B, 2·out) or (B, out)
        if self.use_film_scale:
            scale, bias = film.chunk(2, dim=-1)
            h = scale * h + bias
        else:
            h = h + film
        return self.layer2(h) + self.residual(x)  # (B, out)


def _time_mlp(dim: int) -> nn.Sequential:
    return nn.Sequential(DiffusionSinusoidalPosEmb(dim), nn.Linear(dim, 4 * dim), nn.Mish(), nn.Linear(4 * dim, dim))


class DualTimeConditionalUnet(nn.Module):
    def __init__(
        self,
        action_dim: int,
        obs_cond_dim: int,
        num_train_timesteps: int,
        down_dims: tuple[int, ...] = (256, 512, 1024),
        diffusion_step_embed_dim: int = 128,
        tau_embed_dim: int = 128,
        tau_embed_scale: float = 100.0,
        n_groups: int = 8,
        use_film_scale: bool = True,
    ):
        super().__init__()
        self.num_train_timesteps = num_train_timesteps
        self.tau_embed_scale = tau_embed_scale
        self.diffusion_step_encoder = _time_mlp(diffusion_step_embed_dim)
        self.tau_encoder = _time_mlp(tau_embed_dim)
        cond_dim = diffusion_step_embed_dim + tau_embed_dim + obs_cond_dim

        def block(i: int, o: int) -> FiLMResidualBlock:
            return FiLMResidualBlock(i, o, cond_dim, n_groups, use_film_scale)

        widths = [action_dim, *down_dims]
        levels = list(zip(widths[:-1], widths[1:], strict=True))
        self.down = nn.ModuleList()
        for i, (w_in, w_out) in enumerate(levels):
            is_last = i == len(levels) - 1
            resample = nn.Identity() if is_last else nn.Linear(w_out, w_out)
            self.down.append(nn.ModuleList([block(w_in, w_out), block(w_out, w_out), resample]))
        self.mid = nn.ModuleList([block(down_dims[-1], down_dims[-1]), block(down_dims[-1], down_dims[-1])])
        self.up = nn.ModuleList()
        for i, (w_in, w_out) in enumerate(reversed(levels[1:])):
            is_last = i == len(levels) - 2
            resample = nn.Identity() if is_last else nn.Linear(w_in, w_in)
            self.up.append(nn.ModuleList([block(2 * w_out, w_in), block(w_in, w_in), resample]))
        self.final = nn.Sequential(
            nn.Linear(down_dims[0], down_dims[0]),
            nn.GroupNorm(n_groups, down_dims[0]),
            nn.Mish(),
            nn.Linear(down_dims[0], action_dim),
        )

    # ---- the modes (see the module docstring) ---------------------------------------------------------
    def velocity(self, action: Tensor, tau: Tensor, obs_cond: Tensor) -> Tensor:
        """Streaming mode: v_θ(a, τ | o). ``action`` (B, A), ``tau`` (B,) → (B, A)."""
        return self(action, torch.zeros_like(tau), tau, obs_cond)

    def denoise(self, noisy_action: Tensor, timesteps: Tensor, obs_cond: Tensor) -> Tensor:
        """Denoising mode at diffusers timesteps t ∈ {0 … K−1} (B,): the ε (or x0) prediction (B, A)."""
        zeros = torch.zeros(timesteps.shape, device=noisy_action.device, dtype=noisy_action.dtype)
        return self(noisy_action, timesteps + 1, zeros, obs_cond)

    def one_step(self, noise: Tensor, obs_cond: Tensor) -> Tensor:
        """One-step generation mode: a sample (B, A) from noise (B, A) in one call."""
        batch = noise.shape[0]
        step = torch.full((batch,), self.num_train_timesteps + 1, device=noise.device, dtype=noise.dtype)
        return self(noise, step, torch.zeros(batch, device=noise.device, dtype=noise.dtype), obs_cond)

    def forward(self, action: Tensor, step: Tensor, tau: Tensor, obs_cond: Tensor) -> Tensor:
        """
        Args:
            action: (B, A) noisy action (denoising), noise (one-step) or current action (streaming).
            step: (B,) step input that selects the mode (module docstring).
            tau: (B,) trajectory time in [0, 1]; 0 outside streaming.
            obs_cond: (B, D) observation features.
        Returns:
            (B, A): the predicted noise (or clean action), a one-step sample, or the streaming velocity.
        """
        cond = torch.cat(
            [
                self.diffusion_step_encoder(step.to(action.dtype)),  # (B, Ek)
                self.tau_encoder(tau.to(action.dtype) * self.tau_embed_scale),  # (B, Eτ)
                obs_cond,  # (B, D)
            ],
            dim=-1,
        )
        x = action
        skips = []
        for i, (res1, res2, downsample) in enumerate(self.down):
            x = res2(res1(x, cond), cond)
            if (
                i > 0
            ):  # the up path joins every level but the first (as Diffusion Policy's U-Net, which keeps it unused)
                skips.append(x)
            x = downsample(x)
        for res in self.mid:
            x = res(x, cond)
        for res1, res2, upsample in self.up:
            x = torch.cat([x, skips.pop()], dim=-1)
            x = res2(res1(x, cond), cond)
            x = upsample(x)
        return self.final(x)  # (B, A)

"""Action-tube math of Tube Diffusion Policy, as small closed-form tensor functions.

A demonstration segment gives knots ``a_0 … a_{M-1}`` at trajectory times ``τ_0 < … < τ_{M-1}``
(for a whole chunk of ``H_p`` actions, ``τ_i = i / (H_p - 1)``). Joined piecewise-linearly they form
the nominal trajectory

    ξ(τ) = a_i + (τ - τ_i) / (τ_{i+1} - τ_i) · (a_{i+1} - a_i),      τ ∈ [τ_i, τ_{i+1}]
    ξ'(τ) = (a_{i+1} - a_i) / (τ_{i+1} - τ_i)

The streaming target is the contracting field (feed-forward along ξ plus a pull back onto it)

    v*(a, τ) = ξ'(τ) - k · (a - ξ(τ)),           k > 0

under which a(τ) - ξ(τ) = (a(0) - ξ(0)) · e^{-kτ}. Training actions are drawn from the Gaussian tube

    a ~ N(ξ(τ), σ(τ)² I),    σ(τ) = σ0 · e^{-kτ}.

Everything here is a pure function of tensors, batched over the leading dimension B, with A the action
dimension. No network, no config. The stream loss passes M = 2 knots (one segment, a[now−1] → a[now], with
per-sample knot times); the M-knot form stays because it is the paper's definition over a whole chunk, which the
unit tests check the 2-knot use against, and one ``searchsorted`` costs nothing at M = 2.
"""

from __future__ import annotations

import torch
from torch import Tensor


def uniform_knot_times(num_knots: int, device=None, dtype=torch.float32) -> Tensor:
    """Knot times τ_i = i / (num_knots - 1) of a full chunk of ``num_knots`` actions. Shape (M,)."""
    if num_knots < 2:
        raise ValueError(f"A nominal trajectory needs at least 2 knots, got num_knots={num_knots}.")
    return torch.linspace(0.0, 1.0, num_knots, device=device, dtype=dtype)


def nominal_trajectory(knots: Tensor, knot_times: Tensor, tau: Tensor) -> tuple[Tensor, Tensor]:
    """Evaluate the piecewise-linear nominal trajectory ξ(τ) and its slope ξ'(τ).

    Args:
        knots: (B, M, A) demonstration actions.
        knot_times: (M,) or (B, M) strictly increasing trajectory times of the knots.
        tau: (B,) query times; values outside [τ_0, τ_{M-1}] extrapolate the end segments.

    Returns:
        ξ(τ) of shape (B, A) and ξ'(τ) of shape (B, A). At a knot shared by two segments the slope is
        the one of the segment that starts there (right-continuous), except at the last knot.
    """
    if knots.ndim != 3:
        raise ValueError(f"knots must be (B, M, A), got shape {tuple(knots.shape)}.")
    batch, num_knots, _ = knots.shape
    if knot_times.ndim == 1:
        knot_times = knot_times.expand(batch, num_knots)  # (B, M)
    if knot_times.shape != (batch, num_knots):
        raise ValueError(f"knot_times must be ({num_knots},) or ({batch}, {num_knots}), got {tuple(knot_times.shape)}.")
    if tau.shape != (batch,):
        raise ValueError(f"tau must be ({batch},), got {tuple(tau.shape)}.")
    # Index of the segment [τ_i, τ_{i+1}] that τ falls in, clamped to the first and last segments.
    seg = torch.searchsorted(knot_times.contiguous(), tau.unsqueeze(-1).contiguous(), right=True) - 1  # (B, 1)
    seg = seg.clamp(0, num_knots - 2)
    t0 = knot_times.gather(1, seg).squeeze(1)  # (B,)
    t1 = knot_times.gather(1, seg + 1).squeeze(1)  # (B,)
    idx = seg.unsqueeze(-1).expand(-1, 1, knots.shape[-1])  # (B, 1, A)
    a0 = knots.gather(1, idx).squeeze(1)  # (B, A)
    a1 = knots.gather(1, idx + 1).squeeze(1)  # (B, A)
    slope = (a1 - a0) / (t1 - t0).unsqueeze(-1)  # (B, A)
    xi = a0 + (tau - t0).unsqueeze(-1) * slope  # (B, A)
    return xi, slope


def target_velocity(action: Tensor, xi: Tensor, xi_dot: Tensor, k: float) -> Tensor:
    """The contracting streaming target v*(a, τ) = ξ'(τ) - k (a - ξ(τ)). All tensors (B, A)."""
    return xi_dot - k * (action - xi)


def tube_width(tau: Tensor, sigma0: float, k: float) -> Tensor:
    """σ(τ) = σ0 · e^{-kτ}, same shape as ``tau``."""
    return sigma0 * torch.exp(-k * tau)


def sample_tube(xi: Tensor, tau: Tensor, sigma0: float, k: float, generator: torch.Generator | None = None) -> Tensor:
    """Draw a ~ N(ξ(τ), σ(τ)² I) around the nominal trajectory. ``xi`` (B, A), ``tau`` (B,) → (B, A)."""
    noise = torch.randn(xi.shape, generator=generator, device=xi.device, dtype=xi.dtype)  # (B, A)
    return xi + tube_width(tau, sigma0, k).unsqueeze(-1) * noise


def euler_stream(action: Tensor, velocity: Tensor, dtau: float | Tensor) -> Tensor:
    """One explicit Euler step a ← a + Δτ · v of the streaming flow. (B, A) → (B, A)."""
    return action + dtau * velocity

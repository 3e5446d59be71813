"""Closed-form checks of the action-tube math (no network)."""

import math

import pytest
import torch

from lerobot_tdp import tube


def _demo(batch=3, horizon=16, action_dim=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.cumsum(torch.randn(batch, horizon, action_dim, generator=g) * 0.1, dim=1)  # (B, H, A)


def test_nominal_trajectory_passes_through_demo_actions_at_their_tau():
    knots = _demo()
    times = tube.uniform_knot_times(knots.shape[1])
    for i, t in enumerate(times):
        xi, _ = tube.nominal_trajectory(knots, times, t.expand(knots.shape[0]))
        torch.testing.assert_close(xi, knots[:, i])


def test_slope_is_segment_slope_and_xi_is_linear_inside_a_segment():
    knots = _demo()
    times = tube.uniform_knot_times(knots.shape[1])
    dt = float(times[1])
    tau = torch.full((knots.shape[0],), 4.3 * dt)
    xi, xi_dot = tube.nominal_trajectory(knots, times, tau)
    torch.testing.assert_close(xi_dot, (knots[:, 5] - knots[:, 4]) / dt)
    torch.testing.assert_close(xi, knots[:, 4] + 0.3 * (knots[:, 5] - knots[:, 4]))


def test_per_sample_knot_times():
    knots = _demo(batch=2, horizon=2)
    times = torch.tensor([[0.0, 0.1], [0.5, 0.6]])
    xi, xi_dot = tube.nominal_trajectory(knots, times, torch.tensor([0.05, 0.55]))
    torch.testing.assert_close(xi, knots.mean(dim=1))
    torch.testing.assert_close(xi_dot, (knots[:, 1] - knots[:, 0]) / 0.1)


def test_target_velocity_on_the_trajectory_is_its_slope():
    knots = _demo()
    times = tube.uniform_knot_times(knots.shape[1])
    tau = torch.tensor([0.03, 0.41, 0.97])
    xi, xi_dot = tube.nominal_trajectory(knots, times, tau)
    torch.testing.assert_close(tube.target_velocity(xi, xi, xi_dot, k=5.0), xi_dot)


@pytest.mark.parametrize("k", [1.0, 5.0])
def test_integrating_target_velocity_shrinks_offset_by_exp_minus_k_tau(k):
    knots = _demo()
    times = tube.uniform_knot_times(knots.shape[1])
    offset = torch.tensor([0.3, -0.2])
    steps, tau_end = 4000, 1.0
    dtau = tau_end / steps
    a = knots[:, 0] + offset
    for n in range(steps):
        tau = torch.full((knots.shape[0],), n * dtau)
        xi, xi_dot = tube.nominal_trajectory(knots, times, tau)
        a = tube.euler_stream(a, tube.target_velocity(a, xi, xi_dot, k), dtau)
    xi_end, _ = tube.nominal_trajectory(knots, times, torch.full((knots.shape[0],), tau_end))
    expected = offset * math.exp(-k * tau_end)
    torch.testing.assert_close(a - xi_end, expected.expand_as(a), atol=2e-3 * k, rtol=0)


def test_tube_samples_have_expected_mean_and_spread():
    g = torch.Generator().manual_seed(1)
    n = 200_000
    xi = torch.tensor([[0.2, -0.5]]).expand(n, 2)
    tau = torch.full((n,), 0.3)
    samples = tube.sample_tube(xi, tau, sigma0=0.1, k=5.0, generator=g)
    sigma = 0.1 * math.exp(-5.0 * 0.3)
    torch.testing.assert_close(samples.mean(0), xi[0], atol=4 * sigma / math.sqrt(n) * 3, rtol=0)
    torch.testing.assert_close(samples.std(0), torch.full((2,), sigma), atol=0.01 * sigma, rtol=0)


def test_tube_width_decays_exponentially():
    tau = torch.tensor([0.0, 0.5, 1.0])
    torch.testing.assert_close(tube.tube_width(tau, 0.2, 3.0), 0.2 * torch.exp(-3.0 * tau))


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="knots must be"):
        tube.nominal_trajectory(torch.zeros(3, 2), torch.zeros(2), torch.zeros(3))
    with pytest.raises(ValueError, match="tau must be"):
        tube.nominal_trajectory(torch.zeros(3, 4, 2), tube.uniform_knot_times(4), torch.zeros(2))
    with pytest.raises(ValueError, match="at least 2 knots"):
        tube.uniform_knot_times(1)

"""The per-tick schedule of select_action, its reactivity, batching, persistence and input checks."""

import pytest
import torch

from lerobot_tdp import TDPPolicy

from .conftest import IMAGE_FEATURES, STATE_FEATURES, TACTILE_FEATURES, random_batch, small_config


def _policy(features=STATE_FEATURES, **overrides):
    torch.manual_seed(0)
    policy = TDPPolicy(small_config(features, **overrides))
    policy.eval()
    return policy


def _obs(policy, batch_size=2, seed=0):
    return random_batch(policy.config, batch_size=batch_size, seed=seed, history=False)


class CallCounter:
    """Wraps the inference model's generate (chunk-boundary init) / stream to record which one ran at each tick."""

    def __init__(self, policy):
        self.log = []
        model = policy.inference_model
        for name in ("generate", "stream"):
            original = getattr(model, name)

            def wrapped(*args, _original=original, _name=name, **kwargs):
                self.log.append(_name)
                return _original(*args, **kwargs)

            setattr(model, name, wrapped)


@pytest.mark.parametrize(
    "mode, expected",
    [
        ("tdp", ["generate"] + ["stream"] * 3 + ["generate"] + ["stream"] * 3 + ["generate", "stream"]),
        ("open_loop_stream", ["generate"] + ["stream"] * 3 + ["generate"] + ["stream"] * 3 + ["generate", "stream"]),
        ("stream_only", ["generate"] + ["stream"] * 9),
        ("diffusion_only", ["generate"] * 10),
    ],
)
def test_ddim_exactly_at_chunk_boundaries_and_streaming_every_other_tick(mode, expected):
    policy = _policy(n_action_steps=4, inference_mode=mode)
    calls = CallCounter(policy)
    for tick in range(10):
        policy.select_action(_obs(policy, seed=tick))
    assert calls.log == expected


@pytest.mark.parametrize("n_obs_steps, encoded_ticks", [(1, [0, 4, 8]), (2, [0, 3, 4, 7, 8])])
def test_open_loop_streaming_encodes_only_the_ticks_a_boundary_will_see_and_acts_the_same(n_obs_steps, encoded_ticks):
    """Inside a chunk the open-loop field reads the chunk-start features, so only the boundary ticks and the
    n_obs_steps − 1 ticks before each are encoded; the actions equal those of encoding every tick."""
    actions = {}
    for skipping in (True, False):
        policy = _policy(IMAGE_FEATURES, n_obs_steps=n_obs_steps, n_action_steps=4, inference_mode="open_loop_stream")
        if not skipping:
            policy._encodes_this_tick = lambda boundary: True
        encoder, ticks = policy.inference_model.encoder, []
        original = encoder.encode_steps

        def counted(steps, _original=original, _policy=policy, _ticks=ticks):
            _ticks.append(_policy._tick)
            return _original(steps)

        encoder.encode_steps = counted
        torch.manual_seed(1)
        actions[skipping] = torch.stack([policy.select_action(_obs(policy, seed=t)) for t in range(10)])
        assert ticks == (encoded_ticks if skipping else list(range(10)))
    torch.testing.assert_close(actions[True], actions[False], rtol=0, atol=0)


def test_tau_restarts_every_chunk_and_advances_one_tick_per_call():
    policy = _policy(n_action_steps=4, inference_mode="stream_only")
    taus = []
    for tick in range(9):
        policy.select_action(_obs(policy, seed=tick))
        taus.append(round(policy._tau * (policy.config.horizon - 1), 6))
    assert taus == [0, 1, 2, 3, 1, 2, 3, 4, 1]


def test_action_inside_a_chunk_responds_to_the_current_observation():
    policy = _policy()
    obs_a, obs_b = _obs(policy, seed=1), _obs(policy, seed=2)
    noise = torch.randn(2, 2, generator=torch.Generator().manual_seed(0))
    actions = {}
    for name, second in (("same", obs_a), ("changed", obs_b)):
        policy.reset()
        first = policy.select_action(obs_a, noise=noise)
        actions[name] = policy.select_action(second)  # a streaming tick
    assert not torch.allclose(actions["same"], actions["changed"])
    # ...while the chunk-start observation alone drives open-loop streaming:
    policy.config.inference_mode = "open_loop_stream"
    open_loop = {}
    for name, second in (("same", obs_a), ("changed", obs_b)):
        policy.reset()
        policy.select_action(obs_a, noise=noise)
        second_history = dict(second)
        open_loop[name] = policy.select_action(second_history)
    # the history queue still differs (n_obs_steps=2), but the field's conditioning is the chunk start
    torch.testing.assert_close(open_loop["same"], open_loop["changed"])
    assert first.shape == (2, 2)


@pytest.mark.parametrize("n_obs_steps", [1, 2])
def test_only_the_last_n_obs_steps_observations_condition_an_action(n_obs_steps):
    policy = _policy(n_obs_steps=n_obs_steps, inference_mode="diffusion_only")
    noise = torch.randn(2, 2, generator=torch.Generator().manual_seed(0))
    actions = []
    for first_seed in (0, 1):  # two episodes that differ only in their first observation
        policy.reset()
        policy.select_action(_obs(policy, seed=first_seed), noise=noise)
        actions.append(policy.select_action(_obs(policy, seed=2), noise=noise))
    if n_obs_steps == 1:
        torch.testing.assert_close(actions[0], actions[1])
    else:
        assert not torch.allclose(actions[0], actions[1])


def test_batched_environments_match_single_environment_rollouts():
    policy = _policy(n_action_steps=3)
    noise = torch.randn(3, 2, generator=torch.Generator().manual_seed(0))
    obs_seq = [_obs(policy, batch_size=3, seed=t) for t in range(5)]
    policy.reset()
    batched = torch.stack([policy.select_action(o, noise=noise if t % 3 == 0 else None) for t, o in enumerate(obs_seq)])
    for env in range(3):
        policy.reset()
        single = []
        for t, o in enumerate(obs_seq):
            one = {k: v[env : env + 1] for k, v in o.items()}
            single.append(policy.select_action(one, noise=noise[env : env + 1] if t % 3 == 0 else None))
        torch.testing.assert_close(torch.stack(single)[:, 0], batched[:, env], atol=1e-5, rtol=1e-5)


def test_reset_starts_a_new_episode():
    policy = _policy(n_action_steps=4)
    calls = CallCounter(policy)
    for tick in range(3):
        policy.select_action(_obs(policy, seed=tick))
    policy.reset()
    assert policy._tick == 0 and len(policy._features) == 0
    policy.select_action(_obs(policy, batch_size=5))  # a new batch size is fine after reset
    assert calls.log == ["generate", "stream", "stream", "generate"]
    with pytest.raises(ValueError, match="Batch size changed from 5 to 2"):
        policy.select_action(_obs(policy, batch_size=2))


@pytest.mark.parametrize(
    "features, overrides",
    [
        (STATE_FEATURES, {}),
        (IMAGE_FEATURES, {}),
        (IMAGE_FEATURES, {"n_image_obs_steps": 1}),
        (TACTILE_FEATURES, {"n_image_obs_steps": 1}),  # tactile vectors come after the images in a step's features
    ],
    ids=["state", "image", "image_of_the_latest_step", "tactile_images_of_the_latest_step"],
)
def test_per_tick_features_equal_encoding_the_whole_history(features, overrides):
    """select_action encodes each observation once and keeps earlier features; the conditioning must equal
    encoding the stacked observation history (first observation repeated at the episode start)."""
    policy = _policy(features, **overrides)
    model = policy.inference_model
    observations = [_obs(policy, seed=t) for t in range(3)]
    for t, obs in enumerate(observations):
        policy.select_action(obs)
        previous = observations[max(t - 1, 0)]
        history = {k: torch.stack([previous[k], obs[k]], dim=1) for k in obs}
        with torch.no_grad():
            expected = model.encode(history)
        cond = model.encoder.condition(torch.stack(list(policy._features), dim=1))
        torch.testing.assert_close(cond, expected, atol=1e-5, rtol=1e-5)


def test_save_then_load_gives_identical_actions(tmp_path):
    policy = _policy(IMAGE_FEATURES)
    policy.save_pretrained(tmp_path)
    loaded = TDPPolicy.from_pretrained(tmp_path)
    loaded.eval()
    assert loaded.config.down_dims == policy.config.down_dims
    noise = torch.randn(2, 2, generator=torch.Generator().manual_seed(3))
    for p in (policy, loaded):
        p.reset()
    for tick in range(5):
        obs = _obs(policy, seed=tick)
        kwargs = {"noise": noise} if tick == 0 else {}
        torch.testing.assert_close(policy.select_action(obs, **kwargs), loaded.select_action(obs, **kwargs))
    for a, b in zip(policy.state_dict().values(), loaded.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b)


def test_missing_observation_key_is_named():
    policy = _policy()
    obs = _obs(policy)
    del obs["observation.environment_state"]
    with pytest.raises(ValueError, match=r"'observation.environment_state' is missing \(expected shape \(B, 16\)\)"):
        policy.select_action(obs)


def test_misshaped_observation_names_key_seen_and_expected():
    policy = _policy()
    obs = _obs(policy)
    obs["observation.state"] = torch.zeros(2, 3)
    with pytest.raises(ValueError, match=r"'observation.state' has shape \(2, 3\), expected \(B, 2\)"):
        policy.select_action(obs)
    batch = random_batch(policy.config)
    batch["observation.state"] = batch["observation.state"][:, :1]
    with pytest.raises(ValueError, match=r"'observation.state' has shape \(4, 1, 2\), expected \(B, 2, 2\)"):
        policy(batch)


def test_nan_observation_is_reported_not_turned_into_actions():
    policy = _policy()
    obs = _obs(policy)
    obs["observation.environment_state"][1, 3] = float("nan")
    with pytest.raises(ValueError, match="'observation.environment_state' contains 1 non-finite"):
        policy.select_action(obs)
    batch = random_batch(policy.config)
    batch["observation.state"][0, 0, 0] = float("inf")
    with pytest.raises(ValueError, match="'observation.state' contains 1 non-finite"):
        policy(batch)


def test_compiled_unet_acts_like_eager_and_saves_the_same_weights(tmp_path):
    eager = _policy()
    compiled = _policy(compile_model=True)
    compiled.load_state_dict(eager.state_dict())
    noise = torch.randn(2, 2, generator=torch.Generator().manual_seed(1))
    for t in range(3):
        obs = _obs(eager, seed=t)
        torch.testing.assert_close(
            compiled.select_action(obs, noise=noise), eager.select_action(obs, noise=noise), rtol=1e-4, atol=1e-5
        )
    assert getattr(compiled.inference_model.unet, "_tdp_compiled", False)
    assert set(compiled.state_dict()) == set(eager.state_dict())  # no _orig_mod prefixes in checkpoints
    compiled.save_pretrained(tmp_path)
    assert TDPPolicy.from_pretrained(tmp_path).config.compile_model is True


def test_warm_start_denoises_the_streamed_action_at_boundaries():
    policy = _policy(n_action_steps=4, boundary_init="warm_start", warm_start_strength=0.5)
    model = policy.inference_model
    seen = []
    original = model.warm_start

    def spy(previous, cond, noise, strength, generator=None):
        seen.append((previous.clone(), strength))
        return original(previous, cond, noise, strength, generator)

    model.warm_start = spy
    actions = [policy.select_action(_obs(policy, seed=t)) for t in range(9)]
    assert len(seen) == 2  # ticks 4 and 8; tick 0 has nothing to warm-start from and samples noise
    torch.testing.assert_close(seen[0][0], actions[3])  # the action streamed at the tick before the boundary
    torch.testing.assert_close(seen[1][0], actions[7])
    assert seen[0][1] == 0.5

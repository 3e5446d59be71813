"""The MuJoCo tactile grasp task: env API, seeding, what the pads read, the expert and blind baselines,
collection, and TDP trained / evaluated on it through the real CLIs."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lerobot_tdp  # noqa: F401  registers lerobot_tdp/TactileGrasp-v0
from lerobot_tdp.envs.tactile_grasp import TactileGraspEnv, TactileGraspTask
from lerobot_tdp.experts.tactile_grasp_expert import GRASP_Z, FixedForceGrasp, TactileGraspExpert


def rollout(env, controller, seed, max_steps=300):
    env.reset(seed=seed)
    controller.reset(seed)
    for _ in range(max_steps):
        _, _, terminated, truncated, info = env.step(controller.act(env))
        if terminated or truncated:
            break
    return info


def test_gym_id_passes_the_env_checker():
    env = gym.make("lerobot_tdp/TactileGrasp-v0")
    check_env(env.unwrapped, skip_render_check=True)
    assert env.spec.max_episode_steps == 300
    assert env.observation_space["tactile"].shape == (2304,)  # 2 pads × 3 channels × 16 × 24 taxels
    assert env.observation_space["agent_pos"].shape == (8,)
    check_env(TactileGraspEnv(action_mode="target"), skip_render_check=True)
    assert TactileGraspEnv(action_mode="target").observation_space["agent_pos"].shape == (8,)


def test_rate_actions_move_the_squeeze_the_state_reports_and_target_the_hand():
    from lerobot_tdp.envs.tactile_grasp import squeeze_exp, squeeze_log

    env = TactileGraspEnv()
    obs, _ = env.reset(seed=0)
    f0 = env.command[3]
    obs, *_ = env.step(np.array([0.001, 0.0, 0.05, 0.1], np.float32))  # hand target, squeeze rate +0.1
    np.testing.assert_allclose(env.command[:3], [0.001, 0.0, 0.05], atol=1e-7)
    assert env.command[3] == pytest.approx(squeeze_exp(squeeze_log(f0) + 0.1))
    assert obs["agent_pos"][7] == pytest.approx(env.command[3])
    f1 = env.command[3]
    env.step(np.array([0.0, 0.0, 0.05, 3.0], np.float32))  # beyond the rate limit: clipped to +0.25
    assert env.command[3] == pytest.approx(squeeze_exp(squeeze_log(f1) + 0.25))
    # action_for inverts the command integration: stepping it lands on the target (within the rate limits)
    target = np.array([0.002, -0.001, env.command[2] + 0.003, 0.45])
    for _ in range(20):  # the squeeze needs about 12 ticks at the 0.25 rate limit
        env.step(env.action_for(target))
    np.testing.assert_allclose(env.command, target, atol=1e-5)


def test_reset_is_deterministic_per_seed_and_hides_different_objects():
    env = TactileGraspEnv()
    obs_a, _ = env.reset(seed=7)
    hidden_a = env.hidden
    actions = np.random.default_rng(0).uniform(env.action_space.low, env.action_space.high, (20, 4))
    traj_a = [env.step(a)[0]["agent_pos"] for a in actions]
    obs_b, _ = env.reset(seed=7)
    traj_b = [env.step(a)[0]["agent_pos"] for a in actions]
    assert env.hidden == hidden_a
    np.testing.assert_array_equal(obs_a["agent_pos"], obs_b["agent_pos"])
    np.testing.assert_array_equal(np.stack(traj_a), np.stack(traj_b))
    env.reset(seed=8)
    assert env.hidden.mass != hidden_a.mass and env.hidden.crush_force != hidden_a.crush_force


def test_tactile_is_zero_out_of_contact_and_lights_up_in_contact():
    env = TactileGraspEnv()
    obs, _ = env.reset(seed=0)
    assert not obs["tactile"].any()
    expert = TactileGraspExpert()
    expert.reset(0)
    while expert.phase != "lift":
        obs, *_ = env.step(expert.act(env))
    pads = env.tactile_readings()  # (2 pads, 3 channels, 24, 16)
    assert env.both_pads_touch()
    for pad in pads:
        touched = pad[0] > 0
        assert 20 < touched.sum() < touched.size  # a contact patch, not the whole pad
    np.testing.assert_allclose(obs["tactile"], pads.reshape(-1), rtol=1e-6)


def test_slip_channel_rises_when_the_box_slides():
    """Squeeze weakly and hold still: no slip. Then lift: the pads slide along the box and slip jumps."""
    env = TactileGraspEnv(action_mode="target")
    env.reset(seed=0)
    x, y = env.hidden.xy
    force = 0.3 * env.hidden.required_force
    for z in np.linspace(0.10, GRASP_Z, 30):
        env.step(np.array([x, y, z, -1.0], np.float32))
    holding = []
    for _ in range(30):
        env.step(np.array([x, y, GRASP_Z, force], np.float32))
        holding.append(env.slip_speed())
    assert env.both_pads_touch()
    sliding = []
    for k in range(1, 11):
        env.step(np.array([x, y, GRASP_Z + 0.001 * k, force], np.float32))
        sliding.append(env.slip_speed())
    assert max(holding[-5:]) < 0.3  # cm/s
    assert np.median(sliding) > 2.0  # the hand rises at 5 cm/s past a weak grip
    assert env.lift < 0.002  # and the box stays on the table


def test_disturbance_pulls_once_the_box_is_lifted():
    env = TactileGraspEnv(disturbance=True)
    info = rollout(env, TactileGraspExpert(), seed=3)
    assert info["disturbed"] and info["is_success"]
    assert env.hidden.pull_fraction > 0
    clean = TactileGraspEnv(disturbance=False)
    clean.reset(seed=3)
    assert clean.hidden.pull_fraction == 0 and clean.hidden.mass == env.hidden.mass


def test_crushing_ends_the_episode_as_a_failure():
    env = TactileGraspEnv(action_mode="target")
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.array([0, 0, 0.1, env.hidden.crush_force + 1], np.float32))
    assert terminated and info["crushed"] and not info["is_success"] and reward == 0.0


@pytest.mark.parametrize("bad", [np.zeros(3), np.array([0, 0, np.nan, 1.0])])
def test_bad_actions_are_refused(bad):
    env = TactileGraspEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)


@pytest.mark.parametrize("action_mode", ["rate", "target"])
def test_expert_succeeds_and_blind_fixed_forces_mostly_fail(action_mode):
    env = TactileGraspEnv(action_mode=action_mode)
    seeds = range(12)
    expert = [rollout(env, TactileGraspExpert(), s)["is_success"] for s in seeds]
    assert sum(expert) >= 11
    for force in (2.0, 4.0, 8.0):
        blind = [rollout(env, FixedForceGrasp(force), s)["is_success"] for s in seeds]
        assert sum(blind) <= 6, f"fixed {force} N succeeded on {sum(blind)}/12"


def test_an_easing_expert_lowers_a_held_squeeze_without_slip_and_still_lifts():
    env = TactileGraspEnv()
    for seed in range(4):
        env.reset(seed=seed)
        expert = TactileGraspExpert(ease_rate=0.005)
        expert.reset(seed)
        eased = 0
        for _ in range(300):
            action = expert.act(env)
            lifted_without_slip = env.lift >= 0.002 and env.slip_speed() < 0.5
            eased += lifted_without_slip and action[3] < 0  # rate mode: a negative squeeze rate
            _, _, terminated, _, info = env.step(action)
            if terminated:
                break
        assert info["is_success"] and eased >= 10, (seed, eased)
    with pytest.raises(ValueError, match="ease_rate must be in"):
        TactileGraspExpert(ease_rate=1.0)


def test_a_steady_close_changes_the_squeeze_rate_only_where_the_hand_arrives_and_the_pads_touch():
    """The default close jumps the squeeze to the touch force and holds it while the fingers travel on (the rate
    drops at a moment nothing observed marks); with ``close_rate`` the rate is that constant from the tick the
    hand reaches the grasp height until the tick both pads touch, and the box is still lifted."""
    env = TactileGraspEnv()

    def close_rates(expert, seed):
        env.reset(seed=seed)
        expert.reset(seed)
        rates, touched_at, info = [], None, {}
        for _ in range(300):
            action = expert.act(env)
            if expert.phase == "close":
                rates.append(float(action[3]))
            elif touched_at is None and expert.phase == "lift":
                touched_at = float(env.command[3])
            *_, terminated, _, info = env.step(action)
            if terminated:
                break
        return np.array(rates), touched_at, info["is_success"]

    for seed in range(3):
        rates, touch_force, success = close_rates(TactileGraspExpert(close_rate=0.075, open_force=-0.1), seed)
        assert success and len(rates) > 20, (seed, len(rates))
        np.testing.assert_allclose(rates, 0.075, atol=1e-6)
        assert 0.3 < touch_force < 0.5, touch_force
        default_rates, default_touch, success = close_rates(TactileGraspExpert(), seed)
        assert success and default_touch == pytest.approx(0.3, abs=1e-3)
        held = np.abs(default_rates) < 1e-6
        assert default_rates.max() > 0.2 and held[-1] and 5 <= held.sum() < len(default_rates), default_rates
    with pytest.raises(ValueError, match="close_rate must be in"):
        TactileGraspExpert(close_rate=0.3)
    with pytest.raises(ValueError, match="open_force must be < 0"):
        TactileGraspExpert(open_force=0.0)


def test_a_following_expert_labels_from_the_command_another_controller_reached():
    """DAgger labels: with ``follow_command`` the expert's next action starts from the env's command, not from
    its own last target. Mid-lift, a squeeze doubled behind its back is held (a rate >= 0, the slip rule's)
    instead of eased back to the expert's own force; a hand held high gets "one descend step below here"."""
    from lerobot_tdp.envs.tactile_grasp import squeeze_exp, squeeze_log
    from lerobot_tdp.experts.tactile_grasp_expert import DESCEND_STEP

    env, expert = TactileGraspEnv(), TactileGraspExpert()
    env.reset(seed=0)
    expert.reset(0)
    for _ in range(300):
        env.step(expert.act(env))
        if expert.phase == "lift" and env.lift > 0.005:
            break
    assert expert.phase == "lift"
    squeeze = float(env.command[3])
    env.data.ctrl[3] = squeeze_exp(squeeze_log(squeeze) + np.log(2.0))  # another controller squeezed harder
    own_rate = float(expert.act(env)[3])
    expert.force = squeeze  # undo that tick's update of the expert's own force
    expert.follow_command = True
    followed_rate = float(expert.act(env)[3])
    assert own_rate < -0.2, own_rate  # back down towards its own force
    assert 0.0 <= followed_rate <= np.log1p(0.15) + 1e-6, followed_rate  # its slip rule, from the command

    env.reset(seed=1)
    expert = TactileGraspExpert()
    expert.reset(1)
    expert.follow_command = True
    targets = []
    for _ in range(5):  # the hand never moves: every label is one step below the command, which stays put
        targets.append(float(expert.act(env)[2]))
        env.step(np.array([*env.command[:3], 0.0], dtype=np.float32))
    np.testing.assert_allclose(targets, float(env.command[2]) - DESCEND_STEP, atol=1e-6)


def test_a_following_expert_holds_a_close_the_policy_squeezed_past_the_touch_force():
    """Labels version 3: in the default close the expert's own command rises to the touch force; following a
    policy that squeezed past it, the label holds that squeeze (rate 0) instead of lowering it back, and one
    still below it is closed up to it."""
    from lerobot_tdp.experts.tactile_grasp_expert import TOUCH_FORCE

    env = TactileGraspEnv()
    env.reset(seed=0)
    expert = TactileGraspExpert()
    expert.reset(0)
    expert.follow_command = True
    rates = {}
    for squeeze in (0.2, 0.34):
        expert.phase = "close"
        env.data.ctrl[3] = squeeze  # the command the policy reached
        rates[squeeze] = float(expert.act(env)[3])
    assert rates[0.34] == 0.0  # held (version 2 labelled a negative rate back towards 0.3 N)
    assert rates[0.2] > 0.0 and TOUCH_FORCE > 0.2


def test_a_following_expert_leaves_a_regrasp_once_the_box_is_off_the_table():
    """The expert's own re-grasp ends at the grasp height; a policy lifting on never takes the hand there, so a
    following expert leaves the re-grasp once the box is lifted (and labels the lift again), its own stays."""
    from lerobot_tdp.experts.tactile_grasp_expert import GRASP_Z, ON_TABLE

    env = TactileGraspEnv()
    env.reset(seed=0)
    expert = TactileGraspExpert()
    expert.reset(0)
    for _ in range(300):
        env.step(expert.act(env))
        if expert.phase == "lift" and env.lift > 0.01:
            break
    assert env.lift >= ON_TABLE
    labels = {}
    for follow in (False, True):
        expert.phase, expert.follow_command = "regrasp", follow
        labels[follow] = (float(expert.act(env)[2]), expert.phase)
    assert labels[False][1] == "regrasp" and labels[False][0] < float(env.command[2])  # back down, as its own
    assert labels[True][1] == "lift" and labels[True][0] >= float(env.command[2]) > GRASP_Z + 0.005


def test_a_policy_driven_episode_executes_the_policy_and_records_the_expert():
    """``run_expert_episode(driver=...)``: the driver's action is executed (the hand stays where it holds it),
    the expert's is recorded (it keeps asking to descend), and the record says who drove."""
    task = TactileGraspTask()
    held = {}

    class HoldStill:
        def reset(self, seed):
            held["seed"] = seed

        def __call__(self, frame):
            state = frame["observation.state"]
            return np.array([*state[:3], 0.0], dtype=np.float32)  # hand target = where the hand is; squeeze held

    record = task.run_expert_episode("state", seed=3, max_steps=25, driver=HoldStill())
    assert record.driven_by_policy and not record.success and record.length == 25 and held["seed"] == 3
    states = np.stack([f["observation.state"] for f in record.frames])
    labels = np.stack([f["action"] for f in record.frames])
    assert np.ptp(states[:, 2]) < 0.002  # executed: the hand stayed at its start height
    assert np.all(labels[:, 2] < states[:, 2] - 0.002)  # recorded: the expert's "go down from here"


def test_an_episode_run_under_the_disturbance_records_the_ticks_the_pull_acted():
    """``run_expert_episode(disturbance=True)`` (what ``--dagger_disturbance`` asks of driven episodes): the
    same seed's box, pulled once it rises; the expert still lifts it, and the record counts the pulled ticks."""
    task = TactileGraspTask()
    clean = task.run_expert_episode("state", seed=50000)
    pulled = task.run_expert_episode("state", seed=50000, disturbance=True)
    assert clean.success and clean.disturbed_ticks == 0
    assert pulled.success and 0 < pulled.disturbed_ticks < pulled.length
    assert pulled.length > clean.length  # the pull slows the lift


def test_the_expert_finds_the_squeeze_before_its_pads_slide_off_a_resting_box():
    """The first expert version (slip gain 0.05) squeezed up so slowly that its pads slid up heavy boxes and it went
    back down to re-grasp them; at the default gain it lifts the same boxes without a re-grasp, sooner."""
    env = TactileGraspEnv()

    def regrasps_and_steps(expert, seed):
        env.reset(seed=seed)
        expert.reset(seed)
        regrasps, steps, info = 0, 0, {}
        while not info.get("is_success") and steps < 300:
            before = expert.phase
            action = expert.act(env)
            regrasps += expert.phase == "regrasp" and before != "regrasp"
            *_, info = env.step(action)
            steps += 1
        assert info["is_success"], f"seed {seed}: {type(expert).__name__} failed"
        return regrasps, steps

    seeds = range(8)
    old = [regrasps_and_steps(TactileGraspExpert(slip_gain=0.05), s) for s in seeds]
    new = [regrasps_and_steps(TactileGraspExpert(), s) for s in seeds]
    assert sum(r for r, _ in old) >= 4, old
    assert sum(r for r, _ in new) == 0, new
    assert np.mean([n for _, n in new]) < 0.85 * np.mean([n for _, n in old])
    with pytest.raises(ValueError, match="slip_gain must be > 0"):
        TactileGraspExpert(slip_gain=-1.0)


def test_cameras_render_headless():
    env = TactileGraspEnv(obs_type="pixels_agent_pos", image_size=64)
    obs, _ = env.reset(seed=0)
    assert set(obs["pixels"]) == {"top", "wrist"}
    for image in obs["pixels"].values():
        assert image.shape == (64, 64, 3) and image.dtype == np.uint8 and image.std() > 5
    assert env.render().shape == (256, 256, 3)
    env.close()


def test_collected_dataset_round_trips(tmp_path):
    from lerobot.datasets import LeRobotDataset

    from lerobot_tdp.collect import collect, parse_args

    root = collect(
        parse_args(
            [
                "--task=tactile_grasp",
                "--obs_type=image",
                "--num_episodes=2",
                "--seed=0",
                f"--root={tmp_path / 'data'}",
                "--num_workers=1",
            ]
        )
    )
    log = json.loads((root / "meta" / "collection.json").read_text())
    assert log["task"] == "tactile_grasp" and all(e["success"] for e in log["episodes"])
    expert = TactileGraspExpert()
    defaults = {"slip_gain": expert.slip_gain, "ease_rate": expert.ease_rate, "close_rate": 0.0}
    assert log["expert"] == {**defaults, "open_force": expert.open_force}  # defaults included
    ds = LeRobotDataset("local/tactile_grasp_image", root=root)
    assert ds.num_episodes == 2
    frame = ds[0]
    assert frame["observation.tactile"].shape == (2304,)
    assert frame["observation.state"].shape == (8,)
    assert frame["observation.environment_state"].shape == (2,)  # the box's position, fixed for the episode
    assert frame["observation.images.top"].shape == (3, 96, 96)
    assert frame["action"].shape == (4,)
    # The recorded episode replays: same seed, same actions → the same tactile readings.
    env = TactileGraspTask().make_env("state")
    env.reset(seed=log["episodes"][0]["seed"])
    first = ds.meta.episodes[0]
    actions = np.stack([ds[i]["action"].numpy() for i in range(first["dataset_from_index"], first["dataset_to_index"])])
    tactile = np.stack(
        [ds[i]["observation.tactile"].numpy() for i in range(first["dataset_from_index"], first["dataset_to_index"])]
    )
    replayed = [env._observation()["tactile"]]
    for a in actions[:-1]:
        replayed.append(env.step(a)[0]["tactile"])
    np.testing.assert_allclose(np.stack(replayed), tactile, atol=1e-5)


def test_recording_past_success_shows_the_expert_lifting_on():
    task = TactileGraspTask()
    stop = task.run_expert_episode("state", 0)
    on = task.run_expert_episode("state", 0, ticks_after_success=20)
    assert stop.success and on.success and on.length == stop.length + 20
    for a, b in zip(stop.frames, on.frames[: stop.length], strict=True):  # the same episode up to success
        np.testing.assert_array_equal(a["observation.state"], b["observation.state"])
    hand_z = np.array([f["observation.state"][2] for f in on.frames])
    assert hand_z[-1] > hand_z[stop.length - 1] + 0.008  # lifted on towards the expert's target height


@pytest.mark.e2e
def test_tdp_trains_on_tactile_data_and_evaluates_on_the_env_type(tmp_path):
    from lerobot_tdp.collect import collect, parse_args
    from tests.test_cli_e2e import TINY_POLICY, run_cli

    data = collect(
        parse_args(
            [
                "--task=tactile_grasp",
                "--obs_type=state",
                "--num_episodes=2",
                "--seed=0",
                f"--root={tmp_path / 'data'}",
                "--num_workers=1",
            ]
        )
    )
    out = tmp_path / "train"
    log = run_cli(
        "lerobot-train",
        *TINY_POLICY,
        "--dataset.repo_id=local/tactile",
        f"--dataset.root={data}",
        f"--output_dir={out}",
        "--steps=3",
        "--batch_size=4",
        "--num_workers=0",
        "--log_freq=1",
        "--save_freq=3",
    )
    assert "loss_stream" in log
    checkpoint = out / "checkpoints" / "last" / "pretrained_model"
    config = json.loads((checkpoint / "config.json").read_text())
    assert config["input_features"]["observation.tactile"]["shape"] == [2304]
    from safetensors.torch import load_file

    weights = load_file(checkpoint / "model.safetensors")
    assert any("tactile" in k for k in weights), "no tactile encoder weights in the checkpoint"
    run_cli(
        "lerobot-eval",
        f"--policy.path={checkpoint}",
        "--env.type=tactile_grasp",
        "--env.disturbance=true",
        "--env.episode_length=30",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        "--policy.device=cpu",
        f"--output_dir={tmp_path / 'eval'}",
    )
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())["overall"]
    assert info["n_episodes"] == 2 and len(info["video_paths"]) >= 1

    # DAgger: the checkpoint drives the second episode (saved whatever its outcome), the expert labels it
    from lerobot_tdp.dagger import LABELS_VERSION, weights_sha256

    dagger_root = tmp_path / "dagger"
    run_cli(
        "lerobot-tdp-collect",
        "--task=tactile_grasp",
        "--num_episodes=2",
        "--dagger_episodes=1",
        f"--dagger_policy_path={checkpoint}",
        '--dagger_policy_overrides=["--policy.boundary_init=warm_start"]',
        "--max_episode_steps=200",
        "--num_workers=1",
        f"--root={dagger_root}",
    )
    log = json.loads((dagger_root / "meta" / "collection.json").read_text())
    assert log["dagger"]["weights_sha256"] == weights_sha256(checkpoint)
    assert log["dagger"]["labels_version"] == LABELS_VERSION
    assert log["dagger"]["overrides"] == ["--policy.boundary_init=warm_start"]
    assert [(e["seed"], e["saved"], e.get("driven_by_policy", False)) for e in log["episodes"]] == [
        (0, True, False),
        (1, True, True),
    ]
    assert log["episodes"][0]["success"]  # the expert's own episode; the tiny policy's is kept either way

    # the episode figure's trace (examples/plot_results.py grasp) drives the same checkpoint closed loop
    from tests.test_benchmarks import _load_example

    episode = _load_example("plot_results").grasp_episode(checkpoint, 50000, True, ["--boundary_init=warm_start"])
    ticks = len(episode["squeeze"])
    assert 0 < ticks <= 300 and all(len(episode[k]) == ticks for k in ("slip", "touch", "hold", "lift_mm"))
    assert np.isfinite(episode["squeeze"]).all() and episode["crush"] > episode["hold"][0] > 0
    assert episode["chunk"] == config["n_action_steps"]


def collect_one_state_episode(root):
    """One expert episode (seed 0, state observations) recorded by lerobot-tdp-collect's collect()."""
    from lerobot_tdp.collect import collect, parse_args

    args = ["--task=tactile_grasp", "--obs_type=state", "--num_episodes=1", "--seed=0", f"--root={root}"]
    return collect(parse_args([*args, "--num_workers=1"]))


@pytest.mark.e2e
def test_drop_input_features_trains_a_tactile_blind_policy(tmp_path):
    from tests.test_cli_e2e import TINY_POLICY, run_cli

    data = collect_one_state_episode(tmp_path / "data")
    out = tmp_path / "train"
    run_cli(
        "lerobot-train",
        *TINY_POLICY,
        "--dataset.repo_id=local/tactile",
        f"--dataset.root={data}",
        f"--output_dir={out}",
        "--steps=2",
        "--batch_size=4",
        "--num_workers=0",
        "--save_freq=2",
        '--policy.drop_input_features=["observation.tactile"]',
    )
    checkpoint = out / "checkpoints" / "last" / "pretrained_model"
    assert set(json.loads((checkpoint / "config.json").read_text())["input_features"]) == {
        "observation.state",
        "observation.environment_state",
    }
    run_cli(
        "lerobot-eval",
        f"--policy.path={checkpoint}",
        "--env.type=tactile_grasp",
        "--env.episode_length=10",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        "--policy.device=cpu",
        f"--output_dir={tmp_path / 'eval'}",
    )


def test_convert_cli_writes_touch_as_environment_state_and_names_bad_roots(tmp_path):
    import subprocess

    from tests.test_cli_e2e import BIN, run_cli

    data = collect_one_state_episode(tmp_path / "data")
    out = tmp_path / "converted"
    printed = run_cli("lerobot-tdp-convert", f"--root={data}", f"--output_root={out}")
    assert "observation.environment_state = observation.environment_state + observation.tactile" in printed
    features = json.loads((out / "meta" / "info.json").read_text())["features"]
    assert features["observation.environment_state"]["shape"] == [2 + 2304]
    assert "observation.tactile" not in features
    proc = subprocess.run(
        [str(BIN / "lerobot-tdp-convert"), f"--root={tmp_path / 'nothing'}", f"--output_root={out}"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "is not a LeRobot dataset" in proc.stderr

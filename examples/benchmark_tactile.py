"""Does touch help, and does TDP beat Diffusion Policy given the same touch? The tactile grasp task, through the
real CLIs (``lerobot_tdp.benchmark_runner`` does the work; this file is the spec).

    python examples/benchmark_tactile.py --tier=cpu --jobs=2 # 6 variants, 100 seeds x 2 (README: its time on 2 cores)
    python examples/benchmark_tactile.py --tier=cpu_long     # 12k steps, curve at 4k / 8k (resumable)
    python examples/benchmark_tactile.py --tier=smoke        # a minute; what the test suite runs
    python examples/benchmark_tactile.py --seeds=validation --policies=...   # choose options on seeds 50000+

Runs (names since 2026-12-22: README, tactile step 31; results files and steps before it use the names of their
day). The demonstrations: ``lerobot-tdp-collect --task=tactile_grasp``, the expert at its default slip gain, without
recovery perturbations. Every run has the same steps, batch, seed, LR schedule and widths:

- ``tdp``: TDP with ``observation.tactile``, the configuration chosen on validation seeds (README): conv tactile
  encoder, signed-log squeeze state, one observation step with the hand's velocity hidden by training noise, the
  squeeze rate executed as 0 below 0.02 a tick, warm-started boundary init at strength 0.1. It trains on the DAgger
  aggregate: the 300 demonstrations and 300 episodes on the next seeds that ``tdp_no_dagger`` drove under the pull
  while the expert labelled every tick (step 30; then called ``tdp_dagger_pull_strength0.1``). The runner trains the
  driver first, then collects. ``tdp_seed1001`` / ``tdp_seed1002``: the same with other training seeds;
  ``tdp_strength0.25``: the same checkpoints at the previous warm-start strength; ``tdp_ddim2``: with the paper's
  init (DDIM-2 from noise at every chunk boundary);
- ``tdp_no_tactile``: the same data and options, trained blind
  (``--policy.drop_input_features='["observation.tactile"]'``);
- ``tdp_no_dagger``: ``tdp``'s recipe on the demonstrations alone, at strength 0.25 (the default of steps 27-29, then
  called ``tdp``), the checkpoint that drives the DAgger collection; ``tdp_no_dagger_no_tactile`` its blind twin,
  ``tdp_no_dagger_no_deadband`` without the deadband (the base of steps 15-26);
- ``diffusion_tactile``: LeRobot's Diffusion Policy given touch, on the same aggregate as ``tdp``: it reads no input
  but state, environment state and images, so it trains on a copy of the data with the tactile vector appended to
  the box position in ``observation.environment_state`` (``lerobot-tdp-convert``, per-channel statistics as TDP's)
  and is evaluated with ``--env.environment_state=object_tactile``;
- ``diffusion``: LeRobot's Diffusion Policy without touch, on the same aggregate (the state and the box position,
  which it reads as ``observation.environment_state``); ``diffusion_tactile_no_dagger`` / ``diffusion_no_dagger``:
  both on the demonstrations alone (the DP rows of every table before step 31).

Validation runs (not in the default set; README, tactile steps 9–30; where they say ``tdp``'s recipe or checkpoint
below, read ``tdp_no_dagger``'s): ``tdp_expert_v0`` trains ``tdp``'s
configuration on the first expert version's demonstrations (slip gain 0.05, an extra collection of the same
seeds), which every tactile result before step 14 used; ``tdp_recovery``, ``tdp_recovery_hand`` and
``tdp_recovery_hand_only`` train ``tdp``'s configuration on recollections of the same seeds with recovery
perturbations on the squeeze rate, on the hand's height and the squeeze, or on the hand's height alone (extra
collections, made only when chosen); ``tdp_no_hand_motion`` sees one observation step and trains with noise on
the hand's velocity (against copycat); ``tdp_k10`` and ``tdp_sigma0.3`` retrain ``tdp`` with a stronger tube
contraction or a wider tube, and ``tdp_no_dagger_ws*`` / ``_n4`` / ``_n6`` / ``_stream_only`` evaluate its
checkpoint with other boundary inits or boundary spacing (README, tactile step 15: none beat ``tdp``);
``tdp_past_success`` trains ``tdp``'s configuration on the same seeds recorded 20 ticks past success, ``tdp_easing``
on the same seeds demonstrated by an expert that eases a held squeeze while nothing slips (``tdp_easing0.002``: more
gently); ``tdp_no_dagger_seed1001`` and ``tdp_no_dagger_seed1002`` train it again with other training seeds (the spread
between trainings, README step 18: the spec's ``replicas`` table); ``tdp_demos600`` and its seed replicas train
``tdp``'s recipe on twice the demonstrations (seeds 0-599), and their ``_steps1`` / ``_steps3`` / ``_steps4``
variants run the warm start in another number of steps (README step 22: neither better); their ``_ws0.2`` /
``_ws0.3`` variants re-noise a little less or more than 0.25 (0.3: the same within noise; 0.2 not yet run);
``tdp_slip_log`` and its seed replicas train ``tdp``'s recipe with the pads' slip channels in signed log (README step
24: not better); ``tdp_steady_close`` and its seed replicas on the same seeds demonstrated by an expert whose close
a policy can observe (a constant squeeze rate until the pads touch; README step 25); ``tdp_dagger`` and its seed
replicas on DAgger data: the 300 demonstrations and 300 episodes on the next seeds that ``tdp_no_dagger``'s checkpoint
drives while the expert labels them (the runner trains it first; README step 26:
far worse, with labels version 1 and the squeeze hidden); ``tdp_dagger_squeeze_seen`` and its seed replicas train
``tdp``'s recipe, which sees the squeeze it commanded (the labels depend on it), on that data (README step 27: with
labels version 2); ``tdp_strength0.25`` is today's ``tdp`` at the warm-start strength of step 29 (then
``tdp_dagger_pull``), ``tdp_dagger_pull100`` trains on 100 driven episodes instead of 300;
``tdp_strength0.25_deadband0.05`` and ``tdp_dagger_pull100_deadband0.05`` execute the squeeze rate as 0 below 0.05
instead of 0.02, and ``tdp_no_dagger_strength0.1`` warm-starts the driver's trainings at 0.1 (README step 30).

Every episode's crush is read back from the evaluation's recording (the peak commanded squeeze against the
seed's hidden crush force) and reported as ``pc_crushed``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_tdp.benchmark_runner import BenchmarkSpec, Run, Tier, Variant, main, matched_train_args, smoke_tier

# The squeeze the state reports (the last command, state[7]) normalised in signed log, as its rate is.
SIGNED_LOG = ['--policy.signed_log_features={"observation.state": [7]}', "--policy.signed_log_scale=0.1"]
TDP_BEST = [*SIGNED_LOG, "--policy.tactile_encoder=conv"]  # chosen on validation seeds (README, tactile)
# ... and the squeeze *rate* (action dim 3) in signed log at s = 0.01 a tick: in the demonstrations 64 % of the
# rates are exactly 0 (holding) and the positive ones 0.10-0.25 (10th-90th percentile), while the creep that
# crushes boxes is +0.004 ... +0.011 a tick; min-max over ±0.25 gives that creep 2-4 % of the normalised range,
# the signed log 10-21 %, so the near-zero answer "hold" is resolved ~5× finer (README, tactile step 19).
RATE_LOG = [
    '--policy.signed_log_features={"observation.state": [7], "action": [3]}',
    "--policy.signed_log_scale=0.1",
    '--policy.signed_log_scales={"action": 0.01}',
    "--policy.tactile_encoder=conv",
]  # TDP_BEST with the rate's signed log
BLIND = ['--policy.drop_input_features=["observation.tactile"]']
# Against copycat (README, tactile step 9: the hand rises on over a slipping box, following its own motion): one
# observation step instead of two (no position history) and training noise that hides the hand's velocity.
NO_HAND_MOTION = [
    "--policy.n_obs_steps=1",
    "--policy.observation_noise_std=1.0",
    '--policy.observation_noise_dims={"observation.state": [3, 4, 5]}',
]
# ... and the squeeze the state reports hidden too: the expert's squeeze rate depends on slip alone, but in the
# first expert's demonstrations a high squeeze (a heavy box that slipped long) went with a rising one, and with the
# hand's motion hidden the policy crushed heavy boxes by squeezing on while nothing slipped (README, tactile step
# 12). The default until step 27 (`tdp_squeeze_hidden`); on today's expert's demonstrations seeing the squeeze is
# better over three trainings (README, tactile step 27), so `tdp` sees it.
NO_COPYCAT = [
    "--policy.n_obs_steps=1",
    "--policy.observation_noise_std=1.0",
    '--policy.observation_noise_dims={"observation.state": [3, 4, 5, 7]}',
]
TDP_RECIPE = [*TDP_BEST, *NO_HAND_MOTION]  # `tdp` since step 27
SQUEEZE_HIDDEN = [*TDP_BEST, *NO_COPYCAT]  # `tdp`'s recipe in steps 13-26, which every earlier lever changed
# No recovery perturbations: in the absolute-force action mode they biased the learned squeeze upward (more
# crushes, README); the rate mode's demonstrations are used as the expert drives them.
PERTURB: list[str] = []
# Recovery demonstrations for the squeeze alone (the `tdp_recovery` run): the same seeds, with seeded bursts added
# to the executed squeeze rate while the expert's own rate is recorded, so the data shows the expert winning back
# a box that slips after the squeeze dropped (and easing off after it rose).
RECOVERY_SQUEEZE = ["--perturb_scale=1.0", "--perturb_dims=[3]"]
# ... and for the hand's height with the squeeze (`tdp_recovery_hand`), twice the scale (4 mm, 0.06 a tick): the
# hand rising on while the pads slip is the failure measured on validation seeds (README, step 9).
RECOVERY_HAND_SQUEEZE = ["--perturb_scale=2.0", "--perturb_dims=[2,3]"]
# ... and for the hand's height alone (`tdp_recovery_hand_only`, 4 mm): the squeeze bursts of the run above slowed
# the learned squeeze (README, step 10), so here the squeeze is left as the expert drives it.
RECOVERY_HAND = ["--perturb_scale=2.0", "--perturb_dims=[2]"]
# The first expert version's demonstrations (slip gain 0.05: slow to find the squeeze, re-grasps; README, step 14),
# what every tactile result before step 14 trained on (`tdp_expert_v0`).
EXPERT_V0 = ['--expert_options={"slip_gain": 0.05}']
# The same seeds recorded 20 ticks past success, the expert lifting on to its target height (0.109 m instead of
# ~0.097 at success), aimed at crushes after a boundary init with the hand at the top of the demonstrated range, a
# pattern that re-tracing with fresh noise per episode showed to be an artefact (README, step 16: not better).
PAST_SUCCESS = ["--record_after_success=20"]
# The same seeds with an expert that eases a held squeeze by 0.5 % a tick while the lifted box does not slip (99.5 %
# clean / 100 % disturbed on validation seeds 50000-50199, as the default expert): most of `tdp`'s crushes are a
# squeeze above the expert's that creeps up while nothing slips, and the default expert never lowers a squeeze, so
# no demonstration shows one being eased (README, step 16: crushes 4 / 3 % on validation seeds, but boxes dropped under
# the pull, 85 % disturbed).
EASING = ['--expert_options={"ease_rate": 0.005}']
# ... and eased 2.5 times more gently (0.2 % a tick), so that the squeeze still sits above the force that just holds
# the box when the pull comes (README, step 17).
EASING_GENTLE = ['--expert_options={"ease_rate": 0.002}']
# Twice the demonstrations (seeds 0-599, the tier's 300 and 300 more), the same steps: the spread between trainings
# of one recipe is as large as every lever (README, tactile steps 17-19), and more data is the usual cure for a
# behaviour-cloning policy's variance; the crushes come from states near lift-off that a few demonstrations show.
MORE_DEMOS = ["--num_episodes=600"]

# The pads' two slip channels (1, 2: cm/s) in signed log at s = 0.5 cm/s (`tdp_slip_log`). The expert's squeeze
# answers slip between 0.5 and 1 cm/s (the dead band and the +15 % cap), 3-7 % of a channel that reaches 10-15 cm/s;
# linear, that band is 0.07-0.1 of the normalised range, in signed log 0.24. Traced on validation seeds (README,
# tactile step 24), `tdp` answers that band with a half to three quarters of the expert's rate and squeezes a little
# below it: a response smoothed over slip. The scale is the expert's dead band, read off its rule, not tuned.
SLIP_LOG = ["--policy.tactile_signed_log_channels=[1,2]", "--policy.tactile_signed_log_scale=0.5"]
# The same seeds with an expert whose close a policy can observe (`tdp_steady_close`): the fingers held open at
# -0.1 N instead of -2 N and the squeeze raised by a constant 0.075 a tick until both pads touch, instead of a jump
# to 0.3 N at the largest rate held for the 6-8 ticks the fingers still travel. The default close ends at a moment
# nothing observed marks (the command is hidden against copycat) and `tdp` squeezes on through it, ending its
# close ~0.5 N high (README, tactile step 24); this one changes its rate only where the hand reaches the grasp
# height and where the pads touch. Chosen on the expert alone (validation seeds 50000-50199: 99.0 / 100 %, touch at
# 0.38 N, 133 ticks to success against 99.5 / 100 %, 0.30 N, 132), not on a policy.
STEADY_CLOSE = ['--expert_options={"close_rate": 0.075, "open_force": -0.1}']
# DAgger (`tdp_dagger`): the tier's 300 demonstrations (the same seeds, the same frames) and 300 episodes on the
# seeds after them that `tdp_no_dagger`'s seed-1000 checkpoint drives, as it is evaluated (warm start, deadband),
# while the expert labels every tick from the command the policy reached. The crushes come from states the expert never
# meets (a squeeze already above its own, a burst of slip near lift-off: README, tactile steps 16 and 23-25); these
# episodes are the policy's own states, labelled. The control is `tdp_demos600`: 600 expert demonstrations.
DAGGER_SHARE = 1.0  # driven episodes per demonstration: 300 at the CPU tier
# `tdp_dagger_pull`: the same collection with the policy's episodes run under the pull. DAgger on clean episodes
# lowered the disturbed crushes and raised the clean ones (README, tactile step 28); the crushes that remain are
# under the pull, so this labels the states the policy reaches there. The expert's 300 demonstrations stay clean.
DAGGER_UNDER_PULL = ["--dagger_disturbance=true"]


# `tdp_dagger_pull100`: a third of the driven episodes (100 after the 300 demonstrations), the dose of DAgger data:
# both collections above raised the clean crushes by the same 5.7 points (README, tactile step 29).
FEWER_DAGGER_SHARE = 1 / 3
# The checkpoint that drives every DAgger collection: `tdp`'s recipe trained on the demonstrations alone (the
# runner trains it first when a chosen run needs a DAgger collection).
DAGGER_DRIVER = "tdp_no_dagger"


def dagger_under_pull_collection(work: Path, tier: Tier) -> list[str]:
    return [*dagger_collection(work, tier), *DAGGER_UNDER_PULL]


def fewer_dagger_under_pull_collection(work: Path, tier: Tier) -> list[str]:
    return [*dagger_collection(work, tier, FEWER_DAGGER_SHARE), *DAGGER_UNDER_PULL]


def dagger_collection(work: Path, tier: Tier, share: float = DAGGER_SHARE) -> list[str]:
    """The DAgger collection's flags for this work dir: `tdp_no_dagger`'s trained checkpoint (the runner's seed
    1000), linked with the deadband its evaluation uses, drives ``share`` × the tier's demonstrations episodes
    after them."""
    import json

    from lerobot_tdp.benchmark_runner import checkpoint_with_postprocessor

    checkpoint = work / "train" / DAGGER_DRIVER / "checkpoints" / "last" / "pretrained_model"
    if not (checkpoint / "model.safetensors").exists():
        raise FileNotFoundError(
            f"the DAgger collection is driven by `{DAGGER_DRIVER}`'s checkpoint, and {checkpoint} holds none yet: run "
            f"`python examples/benchmark_tactile.py --policies={DAGGER_DRIVER}` (same --tier, --seeds and --work_dir) "
            "first."
        )
    driver = work / "train" / "tdp_dagger_driver"
    checkpoint_with_postprocessor(checkpoint, HOLD, driver)  # anew: the driver may have been trained again
    driven = max(1, round(tier.episodes * share))
    return [
        f"--num_episodes={tier.episodes + driven}",
        f"--dagger_episodes={driven}",
        f"--dagger_policy_path={driver}",
        f"--dagger_policy_overrides={json.dumps(WARM_START)}",
    ]


TIERS = {
    "smoke": smoke_tier(30),
    "cpu": Tier(episodes=300, steps=4000, batch_size=64, widths=(64, 128, 256), lr=3e-4, warmup=200, eval_episodes=100),
    # The same recipe three times longer (14 epochs instead of 4.7), learning curve at 4k / 8k (~1.5 h a TDP run).
    "cpu_long": Tier(
        episodes=300,
        steps=12000,
        batch_size=64,
        widths=(64, 128, 256),
        lr=3e-4,
        warmup=200,
        eval_episodes=100,
        save_every=4000,
        curve_steps=(4000, 8000),
    ),
}
# Wider training tubes than the default σ0 = 0.1, chosen on validation seeds (README, tactile step 15)
SIGMA0S = (0.2, 0.3)
TRAIN_SEEDS = (1001, 1002)  # beside the runner's default 1000, which every other run trains with


def seed_replicas(run: str) -> dict[int, str]:
    """A recipe's runs at the other training seeds: {seed: "<run>_seed<seed>"}."""
    return {seed: f"{run}_seed{seed}" for seed in TRAIN_SEEDS}


TDP_REPLICAS = seed_replicas("tdp")  # `tdp` at those seeds
TDP_TRAININGS = ["tdp", *TDP_REPLICAS.values()]  # `tdp`'s three trainings on the DAgger aggregate, seed 1000 first
SEED_REPLICAS = seed_replicas(DAGGER_DRIVER)  # `tdp`'s recipe on the demonstrations alone, at those seeds
NO_DAGGER_TRAININGS = [DAGGER_DRIVER, *SEED_REPLICAS.values()]
RATE_LOG_REPLICAS = seed_replicas("tdp_rate_log")
DEMOS600_REPLICAS = seed_replicas("tdp_demos600")
DEMOS600_TRAININGS = ["tdp_demos600", *DEMOS600_REPLICAS.values()]  # its three trainings, seed 1000 first
SLIP_LOG_REPLICAS = seed_replicas("tdp_slip_log")
SLIP_LOG_TRAININGS = ["tdp_slip_log", *SLIP_LOG_REPLICAS.values()]
STEADY_CLOSE_REPLICAS = seed_replicas("tdp_steady_close")
STEADY_CLOSE_TRAININGS = ["tdp_steady_close", *STEADY_CLOSE_REPLICAS.values()]
DAGGER_REPLICAS = seed_replicas("tdp_dagger")
DAGGER_TRAININGS = ["tdp_dagger", *DAGGER_REPLICAS.values()]
SQUEEZE_HIDDEN_REPLICAS = seed_replicas("tdp_squeeze_hidden")
SQUEEZE_HIDDEN_TRAININGS = ["tdp_squeeze_hidden", *SQUEEZE_HIDDEN_REPLICAS.values()]
DAGGER_SQUEEZE_SEEN_REPLICAS = seed_replicas("tdp_dagger_squeeze_seen")
DAGGER_SQUEEZE_SEEN_TRAININGS = ["tdp_dagger_squeeze_seen", *DAGGER_SQUEEZE_SEEN_REPLICAS.values()]
DAGGER_PULL100_REPLICAS = seed_replicas("tdp_dagger_pull100")
DAGGER_PULL100_TRAININGS = ["tdp_dagger_pull100", *DAGGER_PULL100_REPLICAS.values()]
RUNS = {
    # the default (README, tactile step 30): `tdp`'s recipe on the demonstrations and the DAgger episodes that
    # `tdp_no_dagger` drove under the pull, labelled by the expert; three trainings
    "tdp": Run("tdp", TDP_RECIPE, dataset="dagger_pull"),
    **{name: Run("tdp", TDP_RECIPE, dataset="dagger_pull", seed=seed) for seed, name in TDP_REPLICAS.items()},
    # ... blind, on the same aggregate: what touch is worth
    "tdp_no_tactile": Run("tdp", [*TDP_RECIPE, *BLIND], dataset="dagger_pull"),
    # the same recipe on the demonstrations alone (the default of steps 27-29, then called `tdp`): the driver
    DAGGER_DRIVER: Run("tdp", TDP_RECIPE),
    "tdp_no_dagger_no_tactile": Run("tdp", [*TDP_RECIPE, *BLIND]),
    # the previous default, which sees the hand's motion and the squeeze it commanded (README, tactile steps 9-13)
    "tdp_hand_motion": Run("tdp", TDP_BEST),
    "tdp_hand_motion_no_tactile": Run("tdp", [*TDP_BEST, *BLIND]),
    "tdp_recovery": Run("tdp", TDP_BEST, dataset="recovery_squeeze"),
    "tdp_recovery_hand": Run("tdp", TDP_BEST, dataset="recovery_hand_squeeze"),
    # LeRobot's DP on the same aggregate as `tdp`, given touch and blind (it reads state + environment state: the
    # box position, and for `diffusion_tactile` the tactile vector after it); `_no_dagger`: on the demonstrations
    "diffusion_tactile": Run("diffusion", dataset="dagger_pull_touch_as_env_state"),
    "diffusion": Run("diffusion", dataset="dagger_pull"),
    "diffusion_tactile_no_dagger": Run("diffusion", dataset="touch_as_env_state"),
    "diffusion_no_dagger": Run("diffusion"),
    "tdp_mlp": Run("tdp", [*SIGNED_LOG, "--policy.tactile_encoder=mlp"]),
    "tdp_conv": Run("tdp", [*SIGNED_LOG, "--policy.tactile_encoder=conv"]),
    "tdp_pca": Run("tdp", [*SIGNED_LOG, "--policy.tactile_encoder=pca"]),
    "tdp_linear_state_force": Run("tdp", ["--policy.tactile_encoder=conv"]),
    "tdp_no_hand_motion": Run("tdp", [*TDP_BEST, *NO_HAND_MOTION]),
    "tdp_recovery_hand_only": Run("tdp", TDP_BEST, dataset="recovery_hand"),
    "tdp_expert_v0": Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="expert_v0"),
    "tdp_past_success": Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="past_success"),
    "tdp_easing": Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="easing"),
    "tdp_easing0.002": Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="easing0.002"),
    # `tdp_no_dagger` trained again with other seeds (README, tactile step 18: the spread between trainings)
    **{name: Run("tdp", TDP_RECIPE, seed=seed) for seed, name in SEED_REPLICAS.items()},
    # the previous default, the commanded squeeze hidden as well (three trainings; README, tactile step 27)
    "tdp_squeeze_hidden": Run("tdp", SQUEEZE_HIDDEN),
    **{name: Run("tdp", SQUEEZE_HIDDEN, seed=seed) for seed, name in SQUEEZE_HIDDEN_REPLICAS.items()},
    # the squeeze rate resolved near 0 (signed log, above), three trainings to compare with `tdp`'s three
    "tdp_rate_log": Run("tdp", [*RATE_LOG, *NO_COPYCAT]),
    **{name: Run("tdp", [*RATE_LOG, *NO_COPYCAT], seed=seed) for seed, name in RATE_LOG_REPLICAS.items()},
    # twice the demonstrations, three trainings to compare with `tdp`'s three
    "tdp_demos600": Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="demos600"),
    **{name: Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="demos600", seed=s) for s, name in DEMOS600_REPLICAS.items()},
    # the slip channels in signed log, three trainings to compare with `tdp`'s three
    "tdp_slip_log": Run("tdp", [*TDP_BEST, *SLIP_LOG, *NO_COPYCAT]),
    **{name: Run("tdp", [*TDP_BEST, *SLIP_LOG, *NO_COPYCAT], seed=seed) for seed, name in SLIP_LOG_REPLICAS.items()},
    # the expert's observable close, three trainings to compare with `tdp`'s three
    "tdp_steady_close": Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="steady_close"),
    **{
        name: Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="steady_close", seed=seed)
        for seed, name in STEADY_CLOSE_REPLICAS.items()
    },
    # DAgger: the 300 demonstrations and 300 episodes `tdp` drove, labelled by the expert (three trainings)
    "tdp_dagger": Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="dagger"),
    **{
        name: Run("tdp", [*TDP_BEST, *NO_COPYCAT], dataset="dagger", seed=seed)
        for seed, name in DAGGER_REPLICAS.items()
    },
    # the DAgger data's labels depend on the squeeze the policy commanded (the expert's rate from there), so this
    # twin sees it, as `tdp` now does (the hand's motion stays hidden)
    "tdp_dagger_squeeze_seen": Run("tdp", TDP_RECIPE, dataset="dagger"),
    **{
        name: Run("tdp", TDP_RECIPE, dataset="dagger", seed=seed) for seed, name in DAGGER_SQUEEZE_SEEN_REPLICAS.items()
    },
    # `tdp`'s recipe on a third of the driven episodes (three trainings)
    "tdp_dagger_pull100": Run("tdp", TDP_RECIPE, dataset="dagger_pull100"),
    **{
        name: Run("tdp", TDP_RECIPE, dataset="dagger_pull100", seed=seed)
        for seed, name in DAGGER_PULL100_REPLICAS.items()
    },
    # stronger tube contraction: a streamed error shrinks by 1 - k/15 a tick (k = 5: 0.67, 10: 0.33)
    "tdp_k10": Run("tdp", [*TDP_BEST, *NO_COPYCAT, "--policy.k=10"]),
    # wider training tubes: σ(τ) = σ0 e^{-kτ} is 0.008 by mid-chunk at σ0 = 0.1, so a streamed action that strays
    # further is where the field was never trained (streaming alone crushes 61 % of the boxes on validation seeds)
    **{f"tdp_sigma{s}": Run("tdp", [*TDP_BEST, *NO_COPYCAT, f"--policy.sigma0={s}"]) for s in SIGMA0S},
}
DP_DDIM10 = ["--policy.noise_scheduler_type=DDIM", "--policy.num_inference_steps=10"]
TOUCH_AS_ENV = ["--env.environment_state=object_tactile"]


# The boundary init chosen on validation seeds (50000–50029, README): the streamed action re-noised to 0.25·T and
# denoised, instead of the paper's fresh DDIM-2 sample (13 % there; DDIM-10 60 %, this 63 %).
def warm_start(strength: float) -> list[str]:
    return ["--policy.boundary_init=warm_start", f"--policy.warm_start_strength={strength}"]


WARM_START = warm_start(0.25)
# The squeeze rate (action dim 3) executed as 0 below DEADBAND a tick. Chosen from the demonstrations, not on seeds:
# 71.7 % of their rates are 0 to within 1e-6 (holding), 0.38 % lie between that and 0.02, and the rest are responses
# to slip (10th percentile of the positive ones 0.10) or the opening (-0.25); the creep that crushes boxes while
# nothing slips is +0.004 ... +0.011 a tick (README, tactile step 21). An inference-time option: the same weights
# with and without it, so the comparison pairs within each training and the spread between trainings cancels.
DEADBAND = 0.02
WARM_START_STEPS = (1, 3, 4)  # denoising steps of the warm start, beside the default 2 (validation only)
WARM_START_NEAR = (0.2, 0.3)  # strengths beside 0.25, paired over three trainings (validation only)
WIDER_DEADBAND = 0.05  # 0.97 % of the demonstrations' rates lie between 1e-6 and 0.05 (validation only)
# Fewer boundaries than every 8 ticks (validation only): on one training, every 4 / 6 / 8 ticks scored 87 / 92 / 97 %
# clean (README, step 15), so the trend asks what lies beyond 8; the field then streams past the ticks 1-8 of a
# chunk it was trained on (τ up to 11/15 or 15/15 instead of 8/15).
LONGER_CHUNKS = (10, 12, 16)


def deadband(threshold: float) -> dict[str, dict]:
    return {"tdp_action_deadband_processor": {"dims": [3], "threshold": threshold}}


def training_variants(suffix: str, trainings: list[str] = TDP_TRAININGS) -> dict[str, str]:
    """A recipe's trainings (`tdp`'s three by default) → the names of their variants ``<training>_<suffix>``."""
    return {name: f"{name}_{suffix}" for name in trainings}


# The default since step 21 (chosen on validation seeds): every TDP of today's recipes executes the squeeze rate with
# the deadband; `tdp_no_dagger_no_deadband` is the driver's checkpoint without it, the base every earlier lever
# (step 15 and later) was measured against.
HOLD = deadband(DEADBAND)
NO_DEADBAND_RUNS = training_variants("no_deadband", NO_DAGGER_TRAININGS)
SQUEEZE_HIDDEN_NO_DEADBAND_RUNS = training_variants("no_deadband", SQUEEZE_HIDDEN_TRAININGS)
WIDER_DEADBAND_RUNS = training_variants(f"deadband{WIDER_DEADBAND}", NO_DAGGER_TRAININGS)
# The default's warm start: re-noised to 0.1 instead of 0.25 (README, tactile step 30: in-process, DAgger's clean
# crushes start at a chunk boundary whose fresh hand height jumps by 4-14 mm; chosen on validation seeds, paired
# within each training); `_strength0.25` is the default's trainings at 0.25, `tdp_no_dagger_strength0.1` the
# driver's at 0.1
LOW_STRENGTH = 0.1
LOW_WARM_START = warm_start(LOW_STRENGTH)
TDP_LOW_STRENGTH_RUNS = training_variants(f"strength{LOW_STRENGTH}", NO_DAGGER_TRAININGS)
TDP_STRENGTH_025_RUNS = training_variants("strength0.25")
# DAgger's trainings creep on held squeezes by rates of 0.02-0.05, open loop (README, tactile step 30)
DAGGER_PULL_WIDER_DEADBAND_RUNS = {
    name: f"{variant}_deadband{WIDER_DEADBAND}" for name, variant in TDP_STRENGTH_025_RUNS.items()
}
DAGGER_PULL100_WIDER_DEADBAND_RUNS = training_variants(f"deadband{WIDER_DEADBAND}", DAGGER_PULL100_TRAININGS)
VARIANTS = {
    **{name: Variant(name, LOW_WARM_START, postprocessor_overrides=HOLD) for name in TDP_TRAININGS},
    "tdp_no_tactile": Variant("tdp_no_tactile", LOW_WARM_START, postprocessor_overrides=HOLD),
    "tdp_ddim2": Variant("tdp", postprocessor_overrides=HOLD),  # the paper's init: DDIM-2 from noise at each boundary
    **{name: Variant(run, WARM_START, postprocessor_overrides=HOLD) for run, name in TDP_STRENGTH_025_RUNS.items()},
    **{name: Variant(name, WARM_START, postprocessor_overrides=HOLD) for name in NO_DAGGER_TRAININGS},
    "tdp_no_dagger_no_tactile": Variant("tdp_no_dagger_no_tactile", WARM_START, postprocessor_overrides=HOLD),
    "tdp_recovery": Variant("tdp_recovery", WARM_START),
    "tdp_recovery_hand": Variant("tdp_recovery_hand", WARM_START),
    "tdp_no_hand_motion": Variant("tdp_no_hand_motion", WARM_START),
    "tdp_recovery_hand_only": Variant("tdp_recovery_hand_only", WARM_START),
    "tdp_hand_motion": Variant("tdp_hand_motion", WARM_START),
    "tdp_expert_v0": Variant("tdp_expert_v0", WARM_START),
    "tdp_past_success": Variant("tdp_past_success", WARM_START),
    "tdp_easing": Variant("tdp_easing", WARM_START),
    "tdp_easing0.002": Variant("tdp_easing0.002", WARM_START),
    **{name: Variant(name, WARM_START, postprocessor_overrides=HOLD) for name in DEMOS600_TRAININGS},
    **{name: Variant(name, WARM_START, postprocessor_overrides=HOLD) for name in SLIP_LOG_TRAININGS},
    **{name: Variant(name, WARM_START, postprocessor_overrides=HOLD) for name in STEADY_CLOSE_TRAININGS},
    **{name: Variant(name, WARM_START, postprocessor_overrides=HOLD) for name in DAGGER_TRAININGS},
    **{
        name: Variant(name, WARM_START, postprocessor_overrides=HOLD)
        for name in (
            *DAGGER_SQUEEZE_SEEN_TRAININGS,
            *SQUEEZE_HIDDEN_TRAININGS,
            *DAGGER_PULL100_TRAININGS,
        )
    },
    **{name: Variant(run, WARM_START) for run, name in SQUEEZE_HIDDEN_NO_DEADBAND_RUNS.items()},
    **{name: Variant(run, WARM_START) for run, name in NO_DEADBAND_RUNS.items()},
    **{name: Variant(name, WARM_START) for name in ["tdp_rate_log", *RATE_LOG_REPLICAS.values()]},
    **{
        name: Variant(run, WARM_START, postprocessor_overrides=deadband(WIDER_DEADBAND))
        for runs in (WIDER_DEADBAND_RUNS, DAGGER_PULL_WIDER_DEADBAND_RUNS, DAGGER_PULL100_WIDER_DEADBAND_RUNS)
        for run, name in runs.items()
    },
    **{name: Variant(run, LOW_WARM_START, postprocessor_overrides=HOLD) for run, name in TDP_LOW_STRENGTH_RUNS.items()},
    # the warm start's re-noised action denoised in another number of steps than the default 2 (validation): 1 step is
    # its x0 prediction from t = 24; 3 and 4 steps denoise [24, 16, 7] and [24, 18, 11, 5] instead of [24, 11]
    **{
        f"{name}_steps{n}": Variant(
            name, [*WARM_START, f"--policy.num_inference_steps={n}"], postprocessor_overrides=HOLD
        )
        for name in DEMOS600_TRAININGS
        for n in WARM_START_STEPS
    },
    # ... and re-noised a little less or more than 0.25 (step 15 measured 0.1 and 0.35 on one training)
    **{
        f"{name}_ws{w}": Variant(name, warm_start(w), postprocessor_overrides=HOLD)
        for name in DEMOS600_TRAININGS
        for w in WARM_START_NEAR
    },
    **{
        f"{name}_n{n}": Variant(name, [*WARM_START, f"--policy.n_action_steps={n}"], postprocessor_overrides=HOLD)
        for name in NO_DAGGER_TRAININGS
        for n in LONGER_CHUNKS
    },
    "tdp_k10": Variant("tdp_k10", WARM_START),
    **{f"tdp_sigma{s}": Variant(f"tdp_sigma{s}", WARM_START) for s in SIGMA0S},
    **{f"tdp_sigma{s}_stream_only": Variant(f"tdp_sigma{s}", ["--policy.inference_mode=stream_only"]) for s in SIGMA0S},
    "tdp_sigma0.3_ddim2": Variant("tdp_sigma0.3"),
    # other boundary inits for the driver's checkpoint (validation): less or more re-noising than 0.25
    **{f"tdp_no_dagger_ws{s}": Variant(DAGGER_DRIVER, warm_start(s)) for s in (0.05, 0.1, 0.35, 0.5)},
    # ... or more often: a boundary every 4 / 6 ticks instead of 8 (the field is trained on ticks 1-8 of a chunk)
    "tdp_no_dagger_n4": Variant(DAGGER_DRIVER, [*WARM_START, "--policy.n_action_steps=4"]),
    "tdp_no_dagger_n6": Variant(DAGGER_DRIVER, [*WARM_START, "--policy.n_action_steps=6"]),
    "tdp_hand_motion_no_tactile": Variant("tdp_hand_motion_no_tactile", WARM_START),
    "tdp_hand_motion_ddim2": Variant("tdp_hand_motion"),
    # its boundary inits, chosen on validation seeds
    "tdp_no_hand_motion_ws0.1": Variant("tdp_no_hand_motion", warm_start(0.1)),
    "tdp_no_hand_motion_ws0.5": Variant("tdp_no_hand_motion", warm_start(0.5)),
    "tdp_no_hand_motion_ddim10": Variant("tdp_no_hand_motion", ["--policy.num_inference_steps=10"]),
    "tdp_no_hand_motion_stream_only": Variant("tdp_no_hand_motion", ["--policy.inference_mode=stream_only"]),
    "tdp_no_dagger_no_tactile_ddim2": Variant("tdp_no_dagger_no_tactile"),
    "diffusion_tactile": Variant("diffusion_tactile", DP_DDIM10, TOUCH_AS_ENV),
    "diffusion": Variant("diffusion", DP_DDIM10),
    "diffusion_tactile_no_dagger": Variant("diffusion_tactile_no_dagger", DP_DDIM10, TOUCH_AS_ENV),
    "diffusion_no_dagger": Variant("diffusion_no_dagger", DP_DDIM10),
    "tdp_no_dagger_ddim10": Variant(DAGGER_DRIVER, ["--policy.num_inference_steps=10"]),
    "tdp_no_dagger_stream_only": Variant(DAGGER_DRIVER, ["--policy.inference_mode=stream_only"]),
    "tdp_squeeze_hidden_stream_only": Variant("tdp_squeeze_hidden", ["--policy.inference_mode=stream_only"]),
    "tdp_mlp": Variant("tdp_mlp"),
    "tdp_conv": Variant("tdp_conv"),
    "tdp_pca": Variant("tdp_pca"),
    "tdp_linear_state_force": Variant("tdp_linear_state_force"),
}
# README, tactile step 15: each lever against the crushes, paired on both conditions. A training-side lever
# against the checkpoint of its recipe (the squeeze hidden) without the deadband, as it was measured; an
# inference option of `tdp`'s checkpoint against that checkpoint without it.
SQUEEZE_HIDDEN_BASE = SQUEEZE_HIDDEN_NO_DEADBAND_RUNS["tdp_squeeze_hidden"]
STEP_15_PAIRS = [
    ("tdp_k10", SQUEEZE_HIDDEN_BASE),
    *[(f"tdp_sigma{s}", SQUEEZE_HIDDEN_BASE) for s in SIGMA0S],
    ("tdp_sigma0.3_stream_only", "tdp_squeeze_hidden_stream_only"),
    *[(f"tdp_sigma{s}_stream_only", SQUEEZE_HIDDEN_BASE) for s in SIGMA0S],
    ("tdp_sigma0.3_ddim2", SQUEEZE_HIDDEN_BASE),
    *[(f"tdp_no_dagger_ws{s}", "tdp_no_dagger_no_deadband") for s in (0.1, 0.05, 0.35, 0.5)],
    ("tdp_no_dagger_n4", "tdp_no_dagger_no_deadband"),
    ("tdp_no_dagger_n6", "tdp_no_dagger_no_deadband"),
    ("tdp_no_dagger_stream_only", "tdp_no_dagger_no_deadband"),
    ("tdp_past_success", SQUEEZE_HIDDEN_BASE),
    ("tdp_easing", SQUEEZE_HIDDEN_BASE),
    ("tdp_easing0.002", SQUEEZE_HIDDEN_BASE),
    ("tdp_easing0.002", "tdp_easing"),
    *[(name, "tdp_no_dagger_no_deadband") for name in list(NO_DEADBAND_RUNS.values())[1:]],
    ("tdp_rate_log", SQUEEZE_HIDDEN_BASE),
]
COMPARISONS = [
    # the default against its blind twin, its paper init, its recipe without DAgger and LeRobot's DP on the same
    # aggregate, given touch and blind (all with the deadband where TDP); each DP on the aggregate against the same
    # DP on the demonstrations alone
    *[
        (a, b, condition)
        for a, b in (
            ("tdp", "tdp_no_tactile"),
            ("tdp", "tdp_ddim2"),
            ("tdp", "tdp_no_dagger"),
            ("tdp", "diffusion_tactile"),
            ("tdp", "diffusion"),
            ("diffusion_tactile", "diffusion"),
            ("tdp", "diffusion_tactile_no_dagger"),
            ("diffusion_tactile", "diffusion_tactile_no_dagger"),
            ("diffusion", "diffusion_no_dagger"),
            ("tdp_no_dagger", "tdp_no_dagger_no_tactile"),
            ("tdp_no_dagger", "diffusion_tactile_no_dagger"),
            ("diffusion_tactile_no_dagger", "diffusion_no_dagger"),
        )
        for condition in ("clean", "disturbed")
    ],
    # training-side levers against the checkpoint without the deadband (their base when they were measured)
    ("tdp_no_dagger_no_deadband", "tdp_expert_v0", "clean"),
    ("tdp_no_dagger_no_deadband", "tdp_expert_v0", "disturbed"),
    *[(a, b, condition) for a, b in STEP_15_PAIRS for condition in ("clean", "disturbed")],
    ("tdp_conv", "tdp_mlp", "clean"),
    ("tdp_pca", "tdp_mlp", "clean"),
    ("tdp_hand_motion", "tdp_linear_state_force", "clean"),
    ("tdp_no_dagger_no_deadband", "tdp_hand_motion", "clean"),
    ("tdp_no_dagger_no_deadband", "tdp_hand_motion", "disturbed"),
    ("tdp_no_dagger_no_deadband", "tdp_no_hand_motion", "clean"),
    ("tdp_no_dagger_no_deadband", "tdp_no_hand_motion", "disturbed"),
    ("tdp_no_hand_motion", "tdp_hand_motion", "clean"),
    ("tdp_no_hand_motion", "tdp_hand_motion", "disturbed"),
    ("tdp_recovery", "tdp_hand_motion", "clean"),
    ("tdp_recovery", "tdp_hand_motion", "disturbed"),
    ("tdp_recovery_hand", "tdp_hand_motion", "clean"),
    ("tdp_recovery_hand", "tdp_hand_motion", "disturbed"),
    ("tdp_recovery_hand_only", "tdp_hand_motion", "clean"),
    ("tdp_recovery_hand_only", "tdp_hand_motion", "disturbed"),
    ("tdp_hand_motion", "tdp_hand_motion_no_tactile", "clean"),
    ("tdp_hand_motion", "tdp_hand_motion_ddim2", "clean"),
    # DAgger against the checkpoint that drove its episodes (paired seeds, one training each)
    ("tdp_dagger", "tdp_squeeze_hidden", "clean"),
    ("tdp_dagger", "tdp_squeeze_hidden", "disturbed"),
    ("tdp_dagger_squeeze_seen", "tdp_dagger", "clean"),
    ("tdp_dagger_squeeze_seen", "tdp_no_dagger", "clean"),
    ("tdp_dagger_squeeze_seen", "tdp_no_dagger", "disturbed"),
    ("tdp_no_dagger", "tdp_squeeze_hidden", "clean"),
    ("tdp_no_dagger", "tdp_squeeze_hidden", "disturbed"),
    ("tdp_strength0.25", "tdp_no_dagger", "clean"),
    ("tdp_strength0.25", "tdp_no_dagger", "disturbed"),
    ("tdp_strength0.25", "tdp_dagger_squeeze_seen", "clean"),
    ("tdp_strength0.25", "tdp_dagger_squeeze_seen", "disturbed"),
]


def conditions(tier: Tier) -> dict[str, list[str]]:
    return {"clean": ["--env.type=tactile_grasp"], "disturbed": ["--env.type=tactile_grasp", "--env.disturbance=true"]}


def touch_as_env_state(src: Path, dst: Path) -> None:
    from lerobot_tdp.dataset_tools import as_environment_state

    as_environment_state(src, dst, ("observation.environment_state", "observation.tactile"), overwrite=True)


def crushed_episodes(recordings: Path, seed: int, episodes: int, env_args: list[str]) -> dict[str, list]:
    """Per episode (one env per seed, as lerobot-eval batches them): was the peak commanded squeeze above that
    seed's hidden crush force (the env's own rule, in the evaluated condition: the disturbance's pull raises the
    crush force with the load)? The squeeze each recorded action commanded is the recorded state's squeeze (the
    previous command) moved by the action's squeeze rate."""
    import pandas as pd

    from lerobot_tdp.envs.tactile_grasp import GRIP_RANGE, SQUEEZE_RATE_MAX, TactileGraspEnv, squeeze_exp, squeeze_log

    env = TactileGraspEnv(disturbance="--env.disturbance=true" in env_args, render_mode=None)
    crushed = []
    for i in range(episodes):
        root = next(recordings.rglob(f"env_{i}")) if episodes > 1 else next(recordings.rglob("meta")).parent
        files = sorted(root.glob("data/*/*.parquet"))
        # lerobot-eval records the env's raw observation keys ("agent_pos" is what becomes observation.state).
        frames = pd.concat([pd.read_parquet(f, columns=["agent_pos", "action"]) for f in files])
        state, action = (np.stack(frames[k].to_numpy()) for k in ("agent_pos", "action"))
        rate = np.clip(action[:, 3], -SQUEEZE_RATE_MAX, SQUEEZE_RATE_MAX)
        squeeze = np.clip(squeeze_exp(squeeze_log(state[:, 7]) + rate), *GRIP_RANGE)
        env.reset(seed=seed + i)
        crushed.append(bool(squeeze.max() > env.hidden.crush_force))
    return {"crushed": crushed}


SPEC = BenchmarkSpec(
    name="tactile_grasp",
    collect_args=["--task=tactile_grasp", "--obs_type=state", *PERTURB],
    dataset_repo_id="local/tactile_grasp_state",
    runs=RUNS,
    variants=VARIANTS,
    default_variants=["tdp", "tdp_no_tactile", "tdp_ddim2", "tdp_no_dagger", "diffusion_tactile", "diffusion"],
    conditions=conditions,
    tiers=TIERS,
    comparisons=COMPARISONS,
    derived_datasets={"touch_as_env_state": touch_as_env_state, "dagger_pull_touch_as_env_state": touch_as_env_state},
    derived_from={"dagger_pull_touch_as_env_state": "dagger_pull"},
    extra_collections={
        "recovery_squeeze": RECOVERY_SQUEEZE,
        "recovery_hand_squeeze": RECOVERY_HAND_SQUEEZE,
        "recovery_hand": RECOVERY_HAND,
        "expert_v0": EXPERT_V0,
        "past_success": PAST_SUCCESS,
        "easing": EASING,
        "easing0.002": EASING_GENTLE,
        "demos600": MORE_DEMOS,
        "steady_close": STEADY_CLOSE,
        "dagger": dagger_collection,
        "dagger_pull": dagger_under_pull_collection,
        "dagger_pull100": fewer_dagger_under_pull_collection,
    },
    collection_drivers=dict.fromkeys(("dagger", "dagger_pull", "dagger_pull100"), DAGGER_DRIVER),
    train_common=matched_train_args,
    replicas={
        "tdp": TDP_TRAININGS,
        # the same trainings as "tdp", in the same order
        "tdp_strength0.25": list(TDP_STRENGTH_025_RUNS.values()),
        f"tdp_strength0.25_deadband{WIDER_DEADBAND}": list(DAGGER_PULL_WIDER_DEADBAND_RUNS.values()),
        DAGGER_DRIVER: NO_DAGGER_TRAININGS,
        # the same trainings as DAGGER_DRIVER, in the same order
        "tdp_no_dagger_no_deadband": list(NO_DEADBAND_RUNS.values()),
        f"tdp_no_dagger_deadband{WIDER_DEADBAND}": list(WIDER_DEADBAND_RUNS.values()),
        f"tdp_no_dagger_strength{LOW_STRENGTH}": list(TDP_LOW_STRENGTH_RUNS.values()),
        **{f"tdp_no_dagger_n{n}": [f"{name}_n{n}" for name in NO_DAGGER_TRAININGS] for n in LONGER_CHUNKS},
        "tdp_rate_log": ["tdp_rate_log", *RATE_LOG_REPLICAS.values()],
        "tdp_demos600": DEMOS600_TRAININGS,
        "tdp_slip_log": SLIP_LOG_TRAININGS,
        "tdp_steady_close": STEADY_CLOSE_TRAININGS,
        "tdp_dagger": DAGGER_TRAININGS,
        "tdp_squeeze_hidden": SQUEEZE_HIDDEN_TRAININGS,
        "tdp_dagger_squeeze_seen": DAGGER_SQUEEZE_SEEN_TRAININGS,
        "tdp_dagger_pull100": DAGGER_PULL100_TRAININGS,
        "tdp_squeeze_hidden_no_deadband": list(SQUEEZE_HIDDEN_NO_DEADBAND_RUNS.values()),
        f"tdp_dagger_pull100_deadband{WIDER_DEADBAND}": list(DAGGER_PULL100_WIDER_DEADBAND_RUNS.values()),
        **{f"tdp_demos600_steps{n}": [f"{name}_steps{n}" for name in DEMOS600_TRAININGS] for n in WARM_START_STEPS},
        **{f"tdp_demos600_ws{w}": [f"{name}_ws{w}" for name in DEMOS600_TRAININGS] for w in WARM_START_NEAR},
    },
    replica_comparisons=[
        # the default against its recipe without DAgger (the step-30 claim), at either's warm start
        ("tdp", DAGGER_DRIVER),
        ("tdp", f"tdp_no_dagger_strength{LOW_STRENGTH}"),
        # the recipes of steps 19-26 against the default of their time, the squeeze hidden
        ("tdp_rate_log", "tdp_squeeze_hidden_no_deadband"),
        ("tdp_demos600", "tdp_squeeze_hidden"),
        ("tdp_slip_log", "tdp_squeeze_hidden"),
        ("tdp_steady_close", "tdp_squeeze_hidden"),
        ("tdp_dagger", "tdp_squeeze_hidden"),
        ("tdp_dagger", "tdp_demos600"),
        (DAGGER_DRIVER, "tdp_squeeze_hidden"),
        ("tdp_dagger_squeeze_seen", DAGGER_DRIVER),
        ("tdp_strength0.25", DAGGER_DRIVER),
        ("tdp_strength0.25", "tdp_dagger_squeeze_seen"),
        ("tdp_dagger_pull100", DAGGER_DRIVER),
        ("tdp_dagger_pull100", "tdp_strength0.25"),
        (f"tdp_strength0.25_deadband{WIDER_DEADBAND}", DAGGER_DRIVER),
        (f"tdp_dagger_pull100_deadband{WIDER_DEADBAND}", DAGGER_DRIVER),
    ],
    option_comparisons=[
        ("tdp", "tdp_strength0.25"),
        (DAGGER_DRIVER, "tdp_no_dagger_no_deadband"),
        (f"tdp_no_dagger_deadband{WIDER_DEADBAND}", "tdp_no_dagger_no_deadband"),
        (f"tdp_no_dagger_deadband{WIDER_DEADBAND}", DAGGER_DRIVER),
        (f"tdp_strength0.25_deadband{WIDER_DEADBAND}", "tdp_strength0.25"),
        (f"tdp_dagger_pull100_deadband{WIDER_DEADBAND}", "tdp_dagger_pull100"),
        (f"tdp_no_dagger_strength{LOW_STRENGTH}", DAGGER_DRIVER),
        *[(f"tdp_demos600_steps{n}", "tdp_demos600") for n in WARM_START_STEPS],
        *[(f"tdp_demos600_ws{w}", "tdp_demos600") for w in WARM_START_NEAR],
        *[(f"tdp_no_dagger_n{n}", DAGGER_DRIVER) for n in LONGER_CHUNKS],
    ],
    episode_metrics=crushed_episodes,
    description=__doc__,
)

if __name__ == "__main__":
    main(SPEC)

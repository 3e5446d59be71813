"""TDP vs LeRobot's Diffusion Policy on Fetch pick-and-place (gymnasium-robotics), through the real CLIs
(``lerobot_tdp.benchmark_runner`` does the work; this file is the spec). Needs the ``robotics`` extra.

    python examples/benchmark_fetch.py --tier=cpu      # tdp, diffusion, diffusion_n4; 100 seeds x 2 (resumable)
    python examples/benchmark_fetch.py --tier=smoke    # a minute; what the test suite runs
    python examples/benchmark_fetch.py --seeds=validation --policies=...   # choose options on seeds 50000+

Demonstrations: ``lerobot-tdp-collect --task=fetch_pick_place`` (the scripted expert, seeds from 0). Both
policies train on them with the same steps, batch, LR schedule, widths and horizon (16 predicted, 8 executed,
2 observations). Conditions: ``--env.type=fetch_pick_place`` clean, and with ``--env.disturbance=true`` (the
carried block knocked out of the fingers once, at a seeded tick and place: the policy has to pick it up again).
"""

from __future__ import annotations

from lerobot_tdp.benchmark_runner import BenchmarkSpec, Run, Tier, Variant, main, matched_train_args, smoke_tier

TIERS = {
    "smoke": smoke_tier(12),
    "cpu": Tier(
        episodes=200,
        steps=4000,
        batch_size=64,
        widths=(64, 128, 256),
        lr=3e-4,
        warmup=200,
        eval_episodes=100,
        episode_length=100,
    ),
}
RUNS = {
    "tdp": Run("tdp"),  # the paper's two observations (matched_train_args), as every committed row
    "diffusion": Run("diffusion"),
    # one observation step, state Push-T's recipe (validation seeds: worse here, README)
    "tdp_n_obs1": Run("tdp", ["--policy.n_obs_steps=1"]),
}
DP_DDIM10 = ["--policy.noise_scheduler_type=DDIM", "--policy.num_inference_steps=10"]
VARIANTS = {
    "tdp": Variant("tdp"),
    "tdp_warm_start": Variant("tdp", ["--policy.boundary_init=warm_start", "--policy.warm_start_strength=0.25"]),
    "tdp_ddim10": Variant("tdp", ["--policy.num_inference_steps=10"]),
    "diffusion": Variant("diffusion", DP_DDIM10),
    # Re-planning every 4 ticks instead of 8: the usual lever for a chunked policy's reactivity.
    "diffusion_n4": Variant("diffusion", [*DP_DDIM10, "--policy.n_action_steps=4"]),
    "tdp_n_obs1": Variant("tdp_n_obs1"),
}
COMPARISONS = [
    ("tdp", "diffusion", "clean"),
    ("tdp", "diffusion", "disturbed"),
    ("tdp", "diffusion_n4", "clean"),
    ("tdp", "diffusion_n4", "disturbed"),
    ("tdp_warm_start", "tdp", "clean"),
    ("tdp_warm_start", "tdp", "disturbed"),
    ("tdp", "tdp_ddim10", "clean"),
    ("tdp_n_obs1", "tdp", "clean"),
    ("tdp_n_obs1", "tdp", "disturbed"),
]


def conditions(tier: Tier) -> dict[str, list[str]]:
    return {
        "clean": ["--env.type=fetch_pick_place"],
        "disturbed": ["--env.type=fetch_pick_place", "--env.disturbance=true"],
    }


SPEC = BenchmarkSpec(
    name="fetch_pick_place",
    collect_args=["--task=fetch_pick_place", "--obs_type=state"],
    dataset_repo_id="local/fetch_pick_place_state",
    runs=RUNS,
    variants=VARIANTS,
    default_variants=["tdp", "diffusion", "diffusion_n4"],
    conditions=conditions,
    tiers=TIERS,
    comparisons=COMPARISONS,
    train_common=matched_train_args,
    description=__doc__,
)

if __name__ == "__main__":
    main(SPEC)

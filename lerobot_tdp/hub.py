"""The model card TDP pushes to the Hugging Face Hub (``lerobot-train --policy.repo_id=user/name``)."""

from __future__ import annotations

from dataclasses import asdict
from importlib.resources import files

from huggingface_hub import ModelCard, ModelCardData

CARD_TAGS = ("lerobot", "tdp", "robotics", "diffusion-policy", "tube-diffusion-policy")
TDP_CARD_FIELDS = (
    "n_obs_steps",
    "n_image_obs_steps",
    "horizon",
    "n_action_steps",
    "num_inference_steps",
    "num_train_timesteps",
    "beta_schedule",
    "prediction_type",
    "noise_scheduler_type",
    "boundary_init",
    "warm_start_strength",
    "boundary_candidates",
    "candidate_selection",
    "k",
    "sigma0",
    "stream_loss_weight",
    "stream_loss_trains_encoder",
    "chunk_prediction_loss_weight",
    "chunk_prediction_horizon",
    "stream_substeps",
    "inference_mode",
    "down_dims",
    "use_ema",
    "tactile_encoder",
    "tactile_signed_log_channels",
    "tactile_signed_log_scale",
    "signed_log_features",
    "signed_log_scale",
    "signed_log_scales",
    "action_deadband_dims",
    "action_deadband",
)


def card_context(cfg, dataset_meta, input_features: dict | None, output_features: dict | None) -> dict:
    """Plain values for the card template: the training run (``cfg``, a TrainPipelineConfig) and the dataset,
    each None when unknown (the template then leaves its section out)."""
    from lerobot import __version__

    training = None
    if cfg is not None:
        optimizer = getattr(cfg, "optimizer", None)
        training = {
            "steps": cfg.steps,
            "batch_size": cfg.batch_size,
            "seed": cfg.seed,
            "optimizer": getattr(optimizer, "type", None),
            "lr": getattr(optimizer, "lr", None),
            "lerobot_version": __version__,
        }
    dataset = None
    if dataset_meta is not None:
        tasks = getattr(dataset_meta, "tasks", None)
        dataset = {
            "repo_id": dataset_meta.repo_id,
            "episodes": dataset_meta.total_episodes,
            "frames": dataset_meta.total_frames,
            "fps": dataset_meta.fps,
            "tasks": [str(t) for t in tasks.index] if tasks is not None else [],
        }
    return {
        "training": training,
        "dataset": dataset,
        "input_features": input_features or {},
        "output_features": output_features or {},
    }


def build_model_card(
    config,
    dataset_repo_id: str | None,
    license: str | None = None,
    tags=None,
    cfg=None,
    dataset_meta=None,
    eval_results: dict | None = None,
    ema_weights: bool = False,
) -> ModelCard:
    """A card saying what TDP is (with the paper), how this checkpoint was trained (dataset, policy and
    training settings), which weights it holds (``ema_weights``: the EMA copy, pushed as the model's own), how to
    evaluate it, and ``eval_results`` (lerobot-eval's ``overall`` dict) when given. Rendered offline: unlike
    LeRobot's default it does not call the Hub's card validator."""
    card_data = ModelCardData(
        license=license or "apache-2.0",
        library_name="lerobot",
        pipeline_tag="robotics",
        tags=sorted(set(tags or []).union(CARD_TAGS)),
        model_name="tdp",
        datasets=dataset_repo_id,
    )
    context = card_context(cfg, dataset_meta, config.input_features, config.output_features)
    settings = asdict(config)
    context["tdp"] = {name: settings[name] for name in TDP_CARD_FIELDS}
    context["tdp"]["down_dims"] = list(config.down_dims)
    context["has_tactile"] = bool(config.tactile_features)
    context["ema_weights"] = ema_weights
    context["policy_repo_id"] = config.repo_id
    context["eval_results"] = eval_results
    template = files("lerobot_tdp").joinpath("templates/tdp_modelcard.md").read_text(encoding="utf-8")
    return ModelCard.from_template(card_data, template_str=template, **context)

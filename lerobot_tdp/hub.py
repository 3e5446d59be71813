"""The model card TDP pushes to the Hugging Face Hub (``lerobot-train --policy.repo_id=user/name``)."""

from __future__ import annotations

from dataclasses import asdict
from importlib.resources import files

from huggingface_hub import ModelCard, ModelCardData
from lerobot.policies.pretrained import _build_card_context

CARD_TAGS = ("lerobot", "tdp", "robotics", "diffusion-policy", "tube-diffusion-policy")
TDP_CARD_FIELDS = (
    "n_obs_steps",
    "horizon",
    "n_action_steps",
    "num_inference_steps",
    "num_train_timesteps",
    "beta_schedule",
    "k",
    "sigma0",
    "stream_loss_weight",
    "stream_substeps",
    "inference_mode",
    "down_dims",
    "use_ema",
)


def build_model_card(
    config,
    dataset_repo_id: str | None,
    license: str | None = None,
    tags=None,
    cfg=None,
    dataset_meta=None,
    eval_results: dict | None = None,
) -> ModelCard:
    """A card saying what TDP is (with the paper), how this checkpoint was trained (dataset, policy and
    training settings), how to evaluate it, and ``eval_results`` (lerobot-eval's ``overall`` dict) when given.
    Rendered offline: unlike LeRobot's default it does not call the Hub's card validator."""
    card_data = ModelCardData(
        license=license or "apache-2.0",
        library_name="lerobot",
        pipeline_tag="robotics",
        tags=sorted(set(tags or []).union(CARD_TAGS)),
        model_name="tdp",
        datasets=dataset_repo_id,
    )
    context = _build_card_context(cfg, dataset_meta, config.input_features, config.output_features)
    settings = asdict(config)
    context["tdp"] = {name: settings[name] for name in TDP_CARD_FIELDS}
    context["tdp"]["down_dims"] = list(config.down_dims)
    context["policy_repo_id"] = config.repo_id
    context["eval_results"] = eval_results
    template = files("lerobot_tdp").joinpath("templates/tdp_modelcard.md").read_text(encoding="utf-8")
    return ModelCard.from_template(card_data, template_str=template, **context)

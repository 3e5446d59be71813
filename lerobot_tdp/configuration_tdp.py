"""Configuration of Tube Diffusion Policy (policy type ``tdp``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.configs.types import FeatureType
from lerobot.optim import AdamWConfig, DiffuserSchedulerConfig
from lerobot.utils.constants import ACTION, OBS_STR

INFERENCE_MODES = ("tdp", "stream_only", "open_loop_stream", "diffusion_only")
TACTILE_ENCODERS = ("auto", "mlp", "conv", "pca")
BOUNDARY_INITS = ("noise", "warm_start", "one_step")
CANDIDATE_SELECTIONS = ("likeliest", "nearest")
NOISE_SCHEDULERS = ("DDIM", "DDPM")
COMPILE_MODES = ("default", "reduce-overhead", "max-autotune", "max-autotune-no-cudagraphs")
TACTILE_KEY_PREFIX = f"{OBS_STR}.tactile"


class TDPConfigError(Exception):
    """An invalid ``TDPConfig`` field: the message names the field, the value and the allowed range.

    Deliberately not a ``ValueError``: draccus (the parser of ``lerobot-train`` / ``lerobot-eval``) replaces a
    ValueError or TypeError raised while building a config with "Couldn't instantiate class TDPConfig using the
    given arguments.", which hides which field was wrong; other exceptions reach the terminal with their message.
    """


@PreTrainedConfig.register_subclass("tdp")
@dataclass
class TDPConfig(PreTrainedConfig):
    """Tube Diffusion Policy (Xue et al., arXiv 2604.23609, 2026).

    One dual-time FiLM U-Net over a single action does two jobs: at each chunk boundary (every
    ``n_action_steps`` ticks) it denoises N(0, I) in ``num_inference_steps`` DDIM steps into the action;
    at every other tick it moves that action along a learned, observation-conditioned velocity field that
    contracts toward the demonstration (the "action tube"). See ``lerobot_tdp/tube.py`` for the math.

    Inputs: ``observation.state`` and/or ``observation.environment_state`` vectors, any number of RGB
    cameras (``observation.image*``, one ResNet-18 each) and tactile inputs (keys listed in
    ``tactile_keys``: vectors feed an MLP each, tactile images a ResNet-18 each). Output: ``action``.
    The boundary tick executes the DDIM sample itself; streaming starts at the next tick.
    """

    # --- Inputs / outputs -----------------------------------------------------------------------------
    # Number of observations (current one and the ones before it) the networks are conditioned on; the paper's
    # two. Measured per task (README): one step is better on state Push-T (+12 / +14 success points clean /
    # disturbed, validation seeds) and on the tactile task (against copycat), two on Fetch (-12 for one step).
    n_obs_steps: int = 2
    # How many of those steps, the latest ones, the image encoders (cameras and tactile images) see; the earlier
    # steps give their vectors only (`observation.state`, tactile vectors). None: all `n_obs_steps`. With
    # `n_obs_steps=2` and 1 here the field sees where the agent moved from, at one frame's encoder cost (the
    # ResNet dominates training and per-tick time). LeRobot's loader still reads every step's frames.
    n_image_obs_steps: int | None = None
    # Prediction horizon H_p: a demonstration chunk of H_p actions spans trajectory time τ ∈ [0, 1], so one
    # control tick advances τ by Δτ = 1 / (H_p - 1). Unlike Diffusion Policy's `horizon`, nothing predicts H_p
    # actions here (TDP generates one action and streams it): H_p only sets Δτ, i.e. how far the tube has
    # contracted after j ticks, e^{-k j Δτ}, and which τ the field is trained on. Raising it slows the contraction
    # per tick (with k fixed); it does not lengthen a chunk (that is n_action_steps).
    horizon: int = 16
    # Execution horizon H_e: ticks between two diffusion re-initialisations (the chunk length).
    n_action_steps: int = 8
    # Feature type → normalisation. ENV is listed so that `observation.environment_state` is normalised too
    # (LeRobot's DiffusionConfig leaves it raw by default).
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MIN_MAX,
            "ENV": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.MIN_MAX,
        }
    )
    # Every normalised element's spread (max - min, q99 - q01, or std) is raised to at least this fraction of its
    # magnitude max(|low|, |high|); a spread of 0 becomes max(1, |value|). So an element that (barely) varied in
    # the data cannot turn a small reading into a huge input; LeRobot's own normaliser divides a zero range by
    # 1e-8. Tactile vectors are also pooled per channel first. See processor_tdp.tdp_normalization_stats.
    normalization_range_floor: float = 0.05
    # Dimensions mapped through sign(x) ln(1 + |x| / signed_log_scale) before normalisation (and back after the
    # action is unnormalised), per feature key, e.g. '{"action": [3], "observation.state": [7]}' for a grip force
    # whose errors matter relative to its size. Needs MIN_MAX or QUANTILES normalisation for those features.
    signed_log_features: dict[str, list[int]] = field(default_factory=dict)
    # Scale s of the signed log, in the feature's units: linear below about s, logarithmic above.
    signed_log_scale: float = 1.0
    # Per-key scales that replace `signed_log_scale` for the keys named, e.g. '{"action": 0.01}' where the action
    # dimension is a rate whose useful resolution is near 0 and the state's a force in newtons.
    signed_log_scales: dict[str, float] = field(default_factory=dict)
    # Action dimensions whose commands below `action_deadband` in magnitude (in the action's own units, after
    # unnormalising) are executed as exactly 0, e.g. '[3]' for a squeeze *rate* whose demonstrations are either
    # 0 (hold) or well above the threshold: a regression's near-zero creep then holds instead of integrating
    # into a drift. Applied by the post-processor (`tdp_action_deadband_processor`), so every inference path
    # gets it and a trained checkpoint can change it in `policy_postprocessor.json`. Empty: no deadband.
    action_deadband_dims: list[int] = field(default_factory=list)
    action_deadband: float = 0.0

    # --- Diffusion (DDPM training, DDIM initialisation) --------------------------------------------------
    # Number of DDPM noise levels K used in training.
    num_train_timesteps: int = 100
    # diffusers beta schedule of the DDPM (and of the DDIM sampler derived from it).
    beta_schedule: str = "squaredcos_cap_v2"
    # Linear-schedule end points (used only by the "linear"/"scaled_linear" beta schedules).
    beta_start: float = 0.0001
    beta_end: float = 0.02
    # What the denoiser predicts: "epsilon" (the noise) or "sample" (the clean action).
    prediction_type: str = "epsilon"
    # Clip the denoised action to ±clip_sample_range at every DDIM step (actions are normalised to [-1, 1]).
    clip_sample: bool = True
    clip_sample_range: float = 1.0
    # Denoising steps at each chunk boundary. The tube corrects what a coarse initialisation leaves, so 2 suffice
    # (the paper's setting).
    num_inference_steps: int = 2
    # Sampler of the chunk-boundary denoise, as in LeRobot's DiffusionConfig: "DDIM" (the paper's) or "DDPM"
    # (ancestral sampling at num_inference_steps steps, stochastic).
    noise_scheduler_type: str = "DDIM"
    # DDIM's η: 0 is deterministic DDIM, 1 adds DDPM-like fresh noise at every step.
    ddim_eta: float = 0.0

    # --- Action tube / streaming ---------------------------------------------------------------------
    # Contraction gain k of v* = ξ' - k (a - ξ): errors shrink as e^{-kτ}. With one Euler step per tick the
    # per-tick shrink factor is 1 - k / (H_p - 1); it must stay in (-1, 1), i.e. k < 2 (H_p - 1) · stream_substeps.
    k: float = 5.0
    # Tube width σ0 at τ = 0 (normalised action units); σ(τ) = σ0 e^{-kτ}.
    sigma0: float = 0.1
    # Weight λ of the streaming loss in L = L_diff + λ L_stream.
    stream_loss_weight: float = 1.0
    # Whether L_stream's gradient reaches the observation encoder (False: the encoder learns from L_diff only, as
    # Diffusion Policy's does, and the field reads those features; the U-Net still learns from both losses).
    stream_loss_trains_encoder: bool = True
    # Weight of an auxiliary loss that is not in the paper (0: off, the paper's recipe). A linear head regresses
    # the demonstration's next `horizon` actions a[now] … a[now + H_p - 1] from the observation features, so the
    # encoder is taught where the scene sends the coming actions, as Diffusion Policy's chunk loss teaches its own
    # encoder. TDP's two losses look one action ahead only, which proprioception and the last action already
    # predict. Acting never calls the head; its weights are saved with the model.
    chunk_prediction_loss_weight: float = 0.0
    # How many actions ahead that head regresses, a[now] … a[now + n − 1]; None: `horizon` (H_p). Further ahead, where
    # the agent goes depends more on the scene (on Push-T, the block) and less on where the agent stands now.
    chunk_prediction_horizon: int | None = None
    # Std of Gaussian noise added in training (not at inference) to the chosen dimensions of normalised state /
    # environment-state inputs, e.g. '{"observation.state": [3, 4, 5]}' for a hand velocity. A remedy for
    # copycat / causal confusion: proprioception that mirrors the previous action (a velocity that reflects the
    # last target) lets the policy copy it instead of reading the scene, and then run away in closed loop.
    observation_noise_std: float = 0.0
    observation_noise_dims: dict[str, list[int]] = field(default_factory=dict)
    # Euler sub-steps of the streaming field per control tick. With more than one, training τ is jittered
    # uniformly inside a tick so the field is learned between ticks too.
    stream_substeps: int = 1
    # Multiplier applied to τ before its sinusoidal embedding (τ ∈ [0, 1] would barely move an embedding
    # designed for integer steps).
    tau_embed_scale: float = 100.0
    # Inference mode. "tdp": DDIM at each boundary + streaming with the current observation every tick.
    # Ablations: "stream_only" (DDIM only at the first tick of an episode; τ still resets every chunk),
    # "open_loop_stream" (the field sees the chunk-start observation, as in Streaming Flow Policy; inside a chunk
    # only the last n_obs_steps − 1 ticks before a boundary are encoded, for that boundary's history),
    # "diffusion_only" (DDIM every tick, no streaming).
    inference_mode: str = "tdp"
    # Chunk-boundary initialisation. "noise": num_inference_steps of the sampler from N(0, I), as in the paper.
    # "warm_start" (in "tdp" mode, after an episode's first tick): the action being streamed, noised to diffusion
    # step ≈ warm_start_strength · num_train_timesteps and denoised in num_inference_steps steps spread evenly
    # over [strength·T, 0] (SDEdit-style), so a new chunk starts near where the last one ended. "one_step": one
    # call of the network's one-step mode from N(0, I), trained by distilling its own DDIM (needs
    # one_step_loss_weight > 0 in training).
    boundary_init: str = "noise"
    warm_start_strength: float = 0.5
    # Candidates per chunk boundary. Above 1, the boundary init is drawn this many times in one batched call and
    # the candidate the denoiser finds likeliest is kept: the lowest denoising error
    # ‖ε_θ(√ᾱ_t x + √(1−ᾱ_t) ε, t | o) − ε‖², one noise draw per entry of candidate_score_timesteps (repeat an
    # entry for more draws), a few-sample estimate of the diffusion ELBO. A few-step sample that averages two
    # modes lies off the data, where the denoiser pulls it toward one of them, so it scores worse than a sample
    # on a mode. 1: the single sample of the paper.
    boundary_candidates: int = 1
    candidate_score_timesteps: list[int] = field(default_factory=lambda: [10, 20, 30])
    # Which candidate is kept: "likeliest" (the lowest denoising error, above) or "nearest" (the draw closest to
    # the action being streamed, so a boundary keeps the plan under way while every candidate is a fresh sample;
    # at an episode's first tick, with nothing streamed yet, the likeliest).
    candidate_selection: str = "likeliest"
    # One-step init, trained jointly: weight of L_one = ‖f_θ(z | o) − DDIM_teacher(z | o)‖², the teacher being the
    # EMA model sampling deterministically in one_step_teacher_steps steps, from EMA update one_step_start_step on
    # (0 weight: not trained; a checkpoint trained without it cannot use boundary_init="one_step").
    one_step_loss_weight: float = 0.0
    one_step_teacher_steps: int = 10
    one_step_start_step: int = 1000

    # --- Network ---------------------------------------------------------------------------------------
    # Widths of the dual-time U-Net levels (the paper-sized default follows Diffusion Policy's Push-T U-Net).
    down_dims: tuple[int, ...] = (256, 512, 1024)
    # Groups of the GroupNorm layers in the U-Net blocks (must divide every width).
    n_groups: int = 8
    # Output size of the sinusoidal diffusion-step embedding MLP.
    diffusion_step_embed_dim: int = 128
    # Output size of the sinusoidal trajectory-time (τ) embedding MLP.
    tau_embed_dim: int = 128
    # FiLM: modulate both scale and bias (True) or bias only (False).
    use_film_scale_modulation: bool = True

    # --- Vision (RGB cameras and tactile images) ------------------------------------------------------
    # torchvision ResNet used per camera and per tactile image.
    vision_backbone: str = "resnet18"
    # torchvision weights enum name, e.g. "ResNet18_Weights.IMAGENET1K_V1". None: random init (nothing can
    # be downloaded offline).
    pretrained_backbone_weights: str | None = None
    # Replace BatchNorm by GroupNorm in the backbones (only without pretrained weights).
    use_group_norm: bool = True
    # Crop (H, W) of camera images: random during training, centred at inference. None: no crop.
    crop_shape: tuple[int, int] | None = (84, 84)
    # Random crop in training (False: centre crop always).
    crop_is_random: bool = True
    # Keypoints of the spatial-softmax pooling; each image gives 2 × this many features.
    spatial_softmax_num_keypoints: int = 32
    # Run the backbones in channels-last memory format: the input always, the weights while acting (eval mode;
    # training keeps them, and so the optimizer state LeRobot saves, contiguous). Checkpoints are unchanged. On a
    # 2-core CPU (oneDNN) a ResNet-18 encodes an 84×84 frame in 0.77× the time; TDP encodes a frame every tick
    # (README, image Push-T).
    channels_last: bool = True

    # --- Tactile ---------------------------------------------------------------------------------------
    # Observation keys that are tactile. None: every input key starting with "observation.tactile".
    # Vectors go through their own MLP, images (rank 3) through their own ResNet (no weight sharing).
    tactile_keys: list[str] | None = None
    # (pads, channels, rows, cols) of the flat tactile vectors. None: read from the dataset's feature names when
    # they describe it (lerobot-tdp-collect writes them), else unknown (one statistic per taxel; "conv" needs it).
    # With a layout, tactile vectors are normalised with statistics pooled per channel over pads and taxels.
    tactile_layout: tuple[int, int, int, int] | None = None
    # Encoder of tactile vectors: "mlp" (the paper's, on the flat vector), "conv" (a small CNN per pad over its
    # taxel grid, no weight sharing; needs tactile_layout) or "pca" (a PCA basis fitted on the training data,
    # stored in the checkpoint, then an MLP, as Reactive Diffusion Policy embeds tactile signals). "auto" (the
    # default): "conv" when the taxel layout is known (set, or read from the dataset), else "mlp"; the choice is
    # written into the saved config. On the tactile grasp task the CNN reads slip and the flat MLP does not
    # (README, tactile results).
    tactile_encoder: str = "auto"
    # Hidden and output sizes of the tactile encoders (per tactile key; "conv" gives each pad half the output).
    tactile_mlp_hidden_dim: int = 256
    tactile_feature_dim: int = 64
    # Components kept by the "pca" encoder, and how many training frames (evenly spaced) fit it.
    tactile_pca_components: int = 32
    tactile_pca_fit_frames: int = 5000
    # Channels of `tactile_layout` (e.g. '[1, 2]', the two slip channels of lerobot-tdp-collect's tactile grasp
    # data) whose taxels are mapped through sign(x) ln(1 + |x| / tactile_signed_log_scale) before normalisation,
    # as `signed_log_features` maps other vectors: a response that turns on over a small part of a channel's range
    # (the grasp expert's slip response spans 0.5-1 cm/s of a 0-15 cm/s channel) is resolved more finely. Needs
    # the layout. Empty: every channel linear (checkpoints made before this field load as they were).
    tactile_signed_log_channels: list[int] = field(default_factory=list)
    # Scale s of that signed log, in the channels' units (cm/s for slip): linear below about s, logarithmic above.
    tactile_signed_log_scale: float = 1.0
    # Dataset observation keys the policy does not get (ablations, e.g. '["observation.tactile"]' to train
    # a tactile-blind policy on a visual-tactile dataset). They are removed from `input_features`.
    drop_input_features: list[str] = field(default_factory=list)

    # --- Inference speed -------------------------------------------------------------------------------
    # torch.compile the acting U-Net (the EMA copy when kept; else the trained one, training included). The
    # first call pays the compile time (tens of seconds on a CPU); weights and checkpoints are unchanged.
    compile_model: bool = False
    # torch.compile mode, one of COMPILE_MODES.
    compile_mode: str = "default"

    # --- Training ----------------------------------------------------------------------------------------
    # Keep an exponential moving average of the weights and act with it. A training checkpoint keeps both copies:
    # loaded with use_ema=false (e.g. `lerobot-eval --policy.use_ema=false`) it acts with the trained weights.
    use_ema: bool = True
    # EMA warm-up: decay = min(1 - (1 + step)^-ema_power, ema_max_decay) (Diffusion Policy's schedule).
    ema_power: float = 0.75
    ema_max_decay: float = 0.9999
    # AdamW preset (Diffusion Policy's values): learning rate, betas, eps, weight decay, gradient-norm clip.
    optimizer_lr: float = 1e-4
    optimizer_betas: tuple[float, float] = (0.95, 0.999)
    optimizer_eps: float = 1e-8
    optimizer_weight_decay: float = 1e-6
    optimizer_grad_clip_norm: float = 10.0
    # diffusers LR schedule name and its warm-up.
    scheduler_name: str = "cosine"
    scheduler_warmup_steps: int = 500

    def __post_init__(self):
        super().__post_init__()
        _check_int(self, "n_obs_steps", minimum=1)
        if self.n_image_obs_steps is not None:
            _check_int(self, "n_image_obs_steps", minimum=1)
            if self.n_image_obs_steps > self.n_obs_steps:
                raise TDPConfigError(
                    f"`n_image_obs_steps` must be in [1, n_obs_steps={self.n_obs_steps}] (or None for all of them), "
                    f"got {self.n_image_obs_steps}."
                )
        _check_int(self, "horizon", minimum=2)
        _check_int(self, "n_action_steps", minimum=1)
        if self.n_action_steps > self.horizon:
            raise TDPConfigError(
                f"`n_action_steps` must be in [1, horizon={self.horizon}] (a chunk cannot outrun the "
                f"trajectory time it was trained on), got {self.n_action_steps}."
            )
        _check_int(self, "num_train_timesteps", minimum=1)
        _check_int(self, "num_inference_steps", minimum=1)
        if self.num_inference_steps > self.num_train_timesteps:
            raise TDPConfigError(
                f"`num_inference_steps` must be in [1, num_train_timesteps={self.num_train_timesteps}], "
                f"got {self.num_inference_steps}."
            )
        if self.prediction_type not in ("epsilon", "sample"):
            raise TDPConfigError(f"`prediction_type` must be 'epsilon' or 'sample', got {self.prediction_type!r}.")
        for name in ("k", "sigma0", "clip_sample_range", "tau_embed_scale"):
            if not getattr(self, name) > 0:
                raise TDPConfigError(f"`{name}` must be > 0, got {getattr(self, name)}.")
        _check_int(self, "stream_substeps", minimum=1)
        max_gain = 2 * (self.horizon - 1) * self.stream_substeps
        if self.k >= max_gain:
            raise TDPConfigError(
                f"`k` must be < 2 (horizon - 1) stream_substeps = {max_gain}: larger gains make the Euler "
                f"streaming step diverge. Got k={self.k}."
            )
        if self.observation_noise_std < 0:
            raise TDPConfigError(f"`observation_noise_std` must be >= 0, got {self.observation_noise_std}.")
        if self.stream_loss_weight < 0:
            raise TDPConfigError(f"`stream_loss_weight` must be >= 0, got {self.stream_loss_weight}.")
        if self.chunk_prediction_loss_weight < 0:
            raise TDPConfigError(
                f"`chunk_prediction_loss_weight` must be >= 0, got {self.chunk_prediction_loss_weight}."
            )
        if self.chunk_prediction_horizon is not None and self.chunk_prediction_horizon < 1:
            raise TDPConfigError(
                f"`chunk_prediction_horizon` must be >= 1 or None (the horizon), got {self.chunk_prediction_horizon}."
            )
        if self.boundary_init not in BOUNDARY_INITS:
            raise TDPConfigError(f"`boundary_init` must be one of {BOUNDARY_INITS}, got {self.boundary_init!r}.")
        if self.noise_scheduler_type not in NOISE_SCHEDULERS:
            raise TDPConfigError(
                f"`noise_scheduler_type` must be one of {NOISE_SCHEDULERS}, got {self.noise_scheduler_type!r}."
            )
        if not 0.0 <= self.ddim_eta <= 1.0:
            raise TDPConfigError(f"`ddim_eta` must be in [0, 1], got {self.ddim_eta}.")
        if self.one_step_loss_weight < 0:
            raise TDPConfigError(f"`one_step_loss_weight` must be >= 0, got {self.one_step_loss_weight}.")
        _check_int(self, "one_step_teacher_steps", minimum=1)
        _check_int(self, "one_step_start_step", minimum=0)
        if not 0.0 < self.warm_start_strength <= 1.0:
            raise TDPConfigError(f"`warm_start_strength` must be in (0, 1], got {self.warm_start_strength}.")
        _check_int(self, "boundary_candidates", minimum=1)
        if self.candidate_selection not in CANDIDATE_SELECTIONS:
            raise TDPConfigError(
                f"`candidate_selection` must be one of {CANDIDATE_SELECTIONS}, got {self.candidate_selection!r}."
            )
        steps = self.candidate_score_timesteps
        if not steps or not all(
            isinstance(t, int) and not isinstance(t, bool) and 0 <= t < self.num_train_timesteps for t in steps
        ):
            raise TDPConfigError(
                f"`candidate_score_timesteps` must be a non-empty list of integers in [0, num_train_timesteps="
                f"{self.num_train_timesteps}), got {steps!r}."
            )
        if self.compile_mode not in COMPILE_MODES:
            raise TDPConfigError(f"`compile_mode` must be one of {COMPILE_MODES}, got {self.compile_mode!r}.")
        if self.tactile_encoder not in TACTILE_ENCODERS:
            raise TDPConfigError(f"`tactile_encoder` must be one of {TACTILE_ENCODERS}, got {self.tactile_encoder!r}.")
        if self.tactile_layout is not None and (
            len(self.tactile_layout) != 4
            or any(isinstance(d, bool) or not isinstance(d, int) or d < 1 for d in self.tactile_layout)
        ):
            raise TDPConfigError(
                f"`tactile_layout` must be None or four positive integers (pads, channels, rows, cols), "
                f"got {self.tactile_layout}."
            )
        if not 0.0 <= self.normalization_range_floor < 1.0:
            raise TDPConfigError(
                f"`normalization_range_floor` must be in [0, 1), got {self.normalization_range_floor}."
            )
        if not self.signed_log_scale > 0:
            raise TDPConfigError(f"`signed_log_scale` must be > 0, got {self.signed_log_scale}.")
        for key, scale in self.signed_log_scales.items():
            if key not in self.signed_log_features:
                raise TDPConfigError(
                    f"`signed_log_scales` names '{key}', which `signed_log_features` does not map: "
                    f"{sorted(self.signed_log_features)}."
                )
            if not scale > 0:
                raise TDPConfigError(f"`signed_log_scales['{key}']` must be > 0, got {scale}.")
        if not self.tactile_signed_log_scale > 0:
            raise TDPConfigError(f"`tactile_signed_log_scale` must be > 0, got {self.tactile_signed_log_scale}.")
        if not (math.isfinite(self.action_deadband) and self.action_deadband >= 0):
            raise TDPConfigError(f"`action_deadband` must be a finite value >= 0, got {self.action_deadband}.")
        if self.action_deadband > 0 and not self.action_deadband_dims:
            raise TDPConfigError(
                f"`action_deadband` is {self.action_deadband} but `action_deadband_dims` names no action dimension."
            )
        if self.inference_mode not in INFERENCE_MODES:
            raise TDPConfigError(f"`inference_mode` must be one of {INFERENCE_MODES}, got {self.inference_mode!r}.")
        if len(self.down_dims) == 0 or any(d <= 0 or d % self.n_groups for d in self.down_dims):
            raise TDPConfigError(
                f"`down_dims` must be a non-empty list of positive widths divisible by n_groups={self.n_groups}, "
                f"got {tuple(self.down_dims)}."
            )
        for name in (
            "diffusion_step_embed_dim",
            "tau_embed_dim",
            "spatial_softmax_num_keypoints",
            "tactile_mlp_hidden_dim",
            "tactile_feature_dim",
            "tactile_pca_components",
            "tactile_pca_fit_frames",
        ):
            _check_int(self, name, minimum=1)
        if not self.vision_backbone.startswith("resnet"):
            raise TDPConfigError(f"`vision_backbone` must be a torchvision ResNet, got {self.vision_backbone!r}.")
        if self.use_group_norm and self.pretrained_backbone_weights:
            raise TDPConfigError(
                "`use_group_norm=True` would discard the BatchNorm statistics of `pretrained_backbone_weights`; "
                "set one of them off."
            )
        if self.crop_shape is not None and (len(self.crop_shape) != 2 or min(self.crop_shape) <= 0):
            raise TDPConfigError(f"`crop_shape` must be None or two positive integers (H, W), got {self.crop_shape}.")
        if not 0 <= self.ema_max_decay < 1 or self.ema_power <= 0:
            raise TDPConfigError(
                f"`ema_max_decay` must be in [0, 1) and `ema_power` > 0, got {self.ema_max_decay}, {self.ema_power}."
            )

    # --- Features ------------------------------------------------------------------------------------------
    @property
    def tactile_features(self) -> dict:
        """Input features that are tactile (vectors or images)."""
        if self.tactile_keys is not None:
            return {k: self.input_features[k] for k in self.tactile_keys if k in self.input_features}
        return {k: ft for k, ft in self.input_features.items() if k.startswith(TACTILE_KEY_PREFIX)}

    @property
    def image_obs_steps(self) -> int:
        """The number of latest observation steps whose images are encoded (``n_image_obs_steps`` resolved)."""
        return self.n_obs_steps if self.n_image_obs_steps is None else self.n_image_obs_steps

    @property
    def camera_features(self) -> dict:
        """RGB camera inputs: visual features that are not tactile."""
        return {k: ft for k, ft in self.image_features.items() if k not in self.tactile_features}

    @property
    def vector_features(self) -> dict:
        """Low-dimensional inputs concatenated as they are: robot state, environment state, other vectors."""
        return {
            k: ft
            for k, ft in self.input_features.items()
            if ft.type in (FeatureType.STATE, FeatureType.ENV) and k not in self.tactile_features
        }

    def apply_drop_input_features(self, dataset_keys: set[str] | None = None) -> None:
        """Remove ``drop_input_features`` from ``input_features``. A saved config has already lost them; a key
        that the training dataset (``dataset_keys``, when known) does not have either is a typo: error."""
        for key in self.drop_input_features:
            if key in self.input_features:
                del self.input_features[key]
            elif dataset_keys is not None and key not in dataset_keys:
                raise ValueError(
                    f"`drop_input_features` names '{key}', which is not a dataset feature: {sorted(dataset_keys)}."
                )

    def validate_features(self) -> None:
        if not self.input_features:
            raise ValueError("TDP needs at least one observation feature in `input_features`, got none.")
        if ACTION not in self.output_features:
            raise ValueError(f"TDP needs an '{ACTION}' output feature, got {list(self.output_features)}.")
        if len(self.output_features[ACTION].shape) != 1:
            raise ValueError(f"'{ACTION}' must be a vector, got shape {tuple(self.output_features[ACTION].shape)}.")
        if self.tactile_keys is not None:
            missing = [k for k in self.tactile_keys if k not in self.input_features]
            if missing:
                raise ValueError(
                    f"`tactile_keys` {missing} are not among the input features {list(self.input_features)}."
                )
        for key, ft in self.input_features.items():
            if ft.type is FeatureType.VISUAL:
                if len(ft.shape) != 3:
                    raise ValueError(f"Image feature '{key}' must have shape (C, H, W), got {tuple(ft.shape)}.")
            elif len(ft.shape) != 1:
                raise ValueError(f"Vector feature '{key}' must have shape (D,), got {tuple(ft.shape)}.")
        if self.crop_shape is not None:
            for key, ft in self.camera_features.items():
                if self.crop_shape[0] > ft.shape[1] or self.crop_shape[1] > ft.shape[2]:
                    raise ValueError(
                        f"`crop_shape` {tuple(self.crop_shape)} must fit inside camera '{key}' "
                        f"of shape {tuple(ft.shape)}."
                    )
        for key, dims in self.signed_log_features.items():
            features = {**self.input_features, **self.output_features}
            if key not in features:
                raise ValueError(f"`signed_log_features` names '{key}', which is not a feature: {sorted(features)}.")
            size = features[key].shape[0] if len(features[key].shape) == 1 else 0
            bad = [d for d in dims if isinstance(d, bool) or not isinstance(d, int) or not 0 <= d < size]
            if size == 0 or bad or not dims:
                raise ValueError(
                    f"`signed_log_features['{key}']` must list dimensions in [0, {size}) of a vector feature, "
                    f"got {dims}."
                )
        action_size = self.output_features[ACTION].shape[0]
        bad = [d for d in self.action_deadband_dims if isinstance(d, bool) or not isinstance(d, int)]
        bad += [d for d in self.action_deadband_dims if d not in bad and not 0 <= d < action_size]
        if bad:
            raise ValueError(
                f"`action_deadband_dims` must list dimensions in [0, {action_size}) of '{ACTION}' "
                f"(shape {tuple(self.output_features[ACTION].shape)}), got {self.action_deadband_dims}."
            )
        for key, dims in self.observation_noise_dims.items():
            if key not in self.vector_features:
                raise ValueError(
                    f"`observation_noise_dims` names '{key}', which is not a state / environment-state input: "
                    f"{sorted(self.vector_features)}."
                )
            size = self.vector_features[key].shape[0]
            if not dims or any(isinstance(d, bool) or not isinstance(d, int) or not 0 <= d < size for d in dims):
                raise ValueError(f"`observation_noise_dims['{key}']` must list dimensions in [0, {size}), got {dims}.")
        vector_tactile = {k: ft for k, ft in self.tactile_features.items() if len(ft.shape) == 1}
        if self.tactile_encoder == "auto":
            self.tactile_encoder = "conv" if vector_tactile and self.tactile_layout is not None else "mlp"
        if vector_tactile and self.tactile_encoder == "conv" and self.tactile_layout is None:
            raise ValueError(
                "`tactile_encoder='conv'` needs `tactile_layout` (pads, channels, rows, cols) for "
                f"{sorted(vector_tactile)}; set it or use 'mlp' / 'pca'."
            )
        if self.tactile_layout is not None:
            size = math.prod(self.tactile_layout)
            wrong = {k: ft.shape[0] for k, ft in vector_tactile.items() if ft.shape[0] != size}
            if wrong:
                raise ValueError(
                    f"`tactile_layout` {tuple(self.tactile_layout)} has {size} values, but the tactile vectors "
                    f"have {wrong}."
                )
        self._check_tactile_signed_log(vector_tactile)
        if not (self.vector_features or self.camera_features or self.tactile_features):
            raise ValueError(f"No usable observation feature among {list(self.input_features)}.")

    def _check_tactile_signed_log(self, vector_tactile: dict) -> None:
        channels = self.tactile_signed_log_channels
        if not channels:
            return
        if not vector_tactile or self.tactile_layout is None:
            raise ValueError(
                f"`tactile_signed_log_channels` {channels} needs flat tactile vectors with a `tactile_layout` "
                f"(pads, channels, rows, cols); the tactile inputs are {sorted(self.tactile_features)}, the layout "
                f"{self.tactile_layout}."
            )
        num_channels = self.tactile_layout[1]
        bad = [c for c in channels if isinstance(c, bool) or not isinstance(c, int) or not 0 <= c < num_channels]
        if bad or len(set(channels)) != len(channels):
            raise ValueError(
                f"`tactile_signed_log_channels` must list distinct channels in [0, {num_channels}) of the layout "
                f"{tuple(self.tactile_layout)}, got {channels}."
            )
        clash = [k for k in vector_tactile if k in self.signed_log_features]
        if clash:
            raise ValueError(
                f"{clash} are named in both `signed_log_features` and (as tactile) `tactile_signed_log_channels`; "
                "use one of them."
            )

    @property
    def signed_log_dims(self) -> dict[str, list[int]]:
        """Every dimension the signed log maps, per key: `signed_log_features` plus, for each flat tactile vector,
        the elements of `tactile_signed_log_channels` (with the layout (pads, channels, rows, cols), element
        ((pad · channels) + channel) · rows · cols + taxel)."""
        dims = {key: list(d) for key, d in self.signed_log_features.items()}
        keys = self._tactile_signed_log_keys()
        if keys:
            pads, num_channels, rows, cols = self.tactile_layout
            taxels = rows * cols
            channels = sorted(self.tactile_signed_log_channels)
            elements = [
                (p * num_channels + c) * taxels + i for p in range(pads) for c in channels for i in range(taxels)
            ]
            dims.update({key: list(elements) for key in keys})
        return dims

    @property
    def signed_log_key_scales(self) -> dict[str, float]:
        """`signed_log_scales` plus `tactile_signed_log_scale` for the tactile keys `signed_log_dims` maps."""
        return {
            **self.signed_log_scales,
            **dict.fromkeys(self._tactile_signed_log_keys(), self.tactile_signed_log_scale),
        }

    def _tactile_signed_log_keys(self) -> list[str]:
        """The flat tactile vectors `tactile_signed_log_channels` applies to (none without a layout)."""
        if not self.tactile_signed_log_channels or self.tactile_layout is None:
            return []
        return [key for key, ft in self.tactile_features.items() if len(ft.shape) == 1]

    # --- LeRobot contract ------------------------------------------------------------------------------
    @property
    def observation_delta_indices(self) -> list:
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list:
        # The sample's frame is "now", the tick a streaming pair stands for. The diffusion target is a[now];
        # the streaming target on the segment that ends at now needs a[now - 1] and a[now] only. The auxiliary
        # chunk loss adds a[now + 1] … a[now + chunk_horizon - 1].
        if self.chunk_prediction_loss_weight > 0:
            return list(range(-1, self.chunk_horizon))
        return [-1, 0]

    @property
    def chunk_horizon(self) -> int:
        """The actions the auxiliary chunk head regresses: ``chunk_prediction_horizon``, else ``horizon``."""
        return self.horizon if self.chunk_prediction_horizon is None else self.chunk_prediction_horizon

    @property
    def reward_delta_indices(self) -> None:
        return None

    @property
    def stream_dtau(self) -> float:
        """Trajectory time advanced by one control tick."""
        return 1.0 / (self.horizon - 1)

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            betas=self.optimizer_betas,
            eps=self.optimizer_eps,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> DiffuserSchedulerConfig:
        return DiffuserSchedulerConfig(name=self.scheduler_name, num_warmup_steps=self.scheduler_warmup_steps)


def _check_int(config: TDPConfig, name: str, minimum: int) -> None:
    value = getattr(config, name)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise TDPConfigError(f"`{name}` must be an integer >= {minimum}, got {value!r}.")

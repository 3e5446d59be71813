"""Networks of Tube Diffusion Policy: the dual-time FiLM U-Net and the observation encoders."""

from .encoders import ObservationEncoder, ResNetImageEncoder, TactileVectorEncoder
from .unet import DualTimeConditionalUnet, FiLMResidualBlock

__all__ = [
    "DualTimeConditionalUnet",
    "FiLMResidualBlock",
    "ObservationEncoder",
    "ResNetImageEncoder",
    "TactileVectorEncoder",
]

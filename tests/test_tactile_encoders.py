"""Tactile encoders (config ``tactile_encoder``): the paper's MLP, a CNN per pad over the taxel grid, and a PCA
embedding fitted on training data and stored with the checkpoint."""

import json

import pytest
import torch

from lerobot_tdp import TDPPolicy
from lerobot_tdp.models.encoders import TactileGridEncoder, TactilePCAEncoder, TactileVectorEncoder

from .test_processor import LAYOUT, D, data, tactile_config


def test_grid_encoder_gives_each_pad_its_own_weights_and_features():
    torch.manual_seed(0)
    enc = TactileGridEncoder(LAYOUT, feature_dim=16)
    x = torch.rand(3, 2, D)  # (B, S, D)
    out = enc(x)
    assert out.shape == (3, 2, 16)
    changed = x.clone().reshape(3, 2, *LAYOUT)
    changed[:, :, 1] += 1.0  # touch pad 1 only
    out2 = enc(changed.reshape(3, 2, D))
    torch.testing.assert_close(out[..., :8], out2[..., :8])  # pad 0's features unchanged
    assert not torch.allclose(out[..., 8:], out2[..., 8:])
    w0, w1 = enc.pads[0][0].weight, enc.pads[1][0].weight
    assert w0.data_ptr() != w1.data_ptr() and not torch.equal(w0, w1)  # no weight sharing


def test_pca_fit_recovers_the_dominant_direction_and_scales_it():
    g = torch.Generator().manual_seed(0)
    direction = torch.nn.functional.normalize(torch.randn(D, generator=g), dim=0)
    samples = torch.randn(2000, 1, generator=g) * 3.0 * direction + 0.01 * torch.randn(2000, D, generator=g)
    enc = TactilePCAEncoder(D, num_components=4, hidden_dim=8, feature_dim=4)
    explained = enc.fit(samples)
    assert float(explained[0]) > 0.95
    assert abs(float(enc.components[0] @ direction)) > 0.999
    z = (samples - enc.mean) @ enc.components.T / enc.scale
    assert abs(float(z[:, 0].std()) - 1.0) < 0.01


def test_unfitted_pca_encoder_refuses_to_train():
    enc = TactilePCAEncoder(D, 4, 8, 4)
    enc.train()
    with pytest.raises(RuntimeError, match="has not been fitted"):
        enc(torch.zeros(2, D))


@pytest.mark.parametrize(
    "encoder, cls", [("mlp", TactileVectorEncoder), ("conv", TactileGridEncoder), ("pca", TactilePCAEncoder)]
)
def test_config_selects_the_encoder(encoder, cls):
    config = tactile_config(tactile_layout=LAYOUT, tactile_encoder=encoder)
    policy = TDPPolicy(config)
    assert isinstance(policy.model.encoder.tactile_encoder("observation.tactile"), cls)


@pytest.mark.parametrize(
    "layout, chosen, cls", [(LAYOUT, "conv", TactileGridEncoder), (None, "mlp", TactileVectorEncoder)]
)
def test_auto_encoder_is_the_grid_cnn_when_the_layout_is_known(layout, chosen, cls, tmp_path):
    policy = TDPPolicy(tactile_config(tactile_layout=layout))  # tactile_encoder left at its default, "auto"
    assert policy.config.tactile_encoder == chosen
    assert isinstance(policy.model.encoder.tactile_encoder("observation.tactile"), cls)
    policy.save_pretrained(tmp_path)
    assert json.loads((tmp_path / "config.json").read_text())["tactile_encoder"] == chosen


def test_conv_encoder_needs_a_layout():
    with pytest.raises(ValueError, match="tactile_encoder='conv'` needs `tactile_layout`"):
        TDPPolicy(tactile_config(tactile_encoder="conv"))
    with pytest.raises(ValueError, match=r"`tactile_layout` \(2, 3, 4, 4\) has 96 values, but the tactile vectors"):
        TDPPolicy(tactile_config(tactile_layout=(2, 3, 4, 4)))


def test_pca_basis_is_fitted_from_the_dataset_and_saved_with_the_checkpoint(tmp_path):
    """Built with dataset metadata (as lerobot-train builds it), the PCA encoder fits on the normalised training
    frames; the fitted basis is part of model.safetensors and the EMA copy has it too."""
    import numpy as np
    from lerobot.datasets import LeRobotDataset

    frames = data()
    root = tmp_path / "ds"
    features = {
        "observation.state": {"dtype": "float32", "shape": (3,), "names": None},
        "observation.tactile": {
            "dtype": "float32",
            "shape": (D,),
            "names": None,
            "info": {"tactile_layout": list(LAYOUT)},
        },
        "action": {"dtype": "float32", "shape": (2,), "names": None},
    }
    ds = LeRobotDataset.create("local/pca", fps=10, features=features, root=root, use_videos=False)
    for i in range(200):
        ds.add_frame({k: frames[k][i] for k in frames} | {"task": "t"})
        if i % 50 == 49:
            ds.save_episode()
    ds.finalize()
    meta = LeRobotDataset("local/pca", root=root).meta
    config = tactile_config(tactile_encoder="pca", tactile_pca_components=6)
    policy = TDPPolicy(config, dataset_meta=meta)
    assert policy.config.tactile_layout == LAYOUT  # taken from the dataset's feature info
    enc = policy.model.encoder.tactile_encoder("observation.tactile")
    assert float(enc.fitted) == 1.0 and float(enc.scale[0]) > float(enc.scale[5])
    torch.testing.assert_close(
        policy.ema.module.encoder.tactile_encoder("observation.tactile").components, enc.components
    )
    policy.save_pretrained(tmp_path / "ckpt")
    loaded = TDPPolicy.from_pretrained(tmp_path / "ckpt")
    torch.testing.assert_close(loaded.model.encoder.tactile_encoder("observation.tactile").components, enc.components)
    x = torch.from_numpy(np.stack([frames["observation.tactile"][:4]] * 2, axis=1))
    policy.eval()
    torch.testing.assert_close(loaded.model.encoder.tactile_encoder("observation.tactile")(x), enc(x))

"""The patch classifier: learns a separable toy problem, deterministic, resumable."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
import torch

from ipr_exp.contracts.distributions import Piecewise
from ipr_exp.introspection.patch_classifier import PatchClassifier
from ipr_exp.introspection.patch_decision import macro_f1, weighted_argmax
from ipr_exp.introspection.patch_net import InverseFrequencySampler, build_alexnet
from ipr_exp.labelers.cross_sensor import FN, FP, TN, TP

logging.getLogger("lightning").setLevel(logging.ERROR)
COLOURS = np.array([[200, 30, 30], [30, 200, 30], [30, 30, 200], [200, 200, 30]])


def _toy(n: int = 800, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Patch colour decides the class; TN dominates as in real labels."""
    rng = np.random.default_rng(seed)
    y = rng.choice(4, n, p=[0.15, 0.7, 0.05, 0.1])
    x = COLOURS[y][:, None, None, :] * 0.7 + rng.integers(0, 80, (n, 9, 9, 3))
    return x.clip(0, 255).astype(np.uint8), y


def _model(epochs: int = 3) -> PatchClassifier:
    return PatchClassifier(input_size=16, width_mult=0.25, hidden=[64, 32], epochs=epochs,
                           samples_per_epoch=800, batch_size=32)


def _weights(m: PatchClassifier) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in m.module.parameters()])


def test_alexnet_structure_and_head() -> None:
    net = build_alexnet(input_size=16, width_mult=0.25, hidden=[2048, 256])
    convs = [m for m in net.features if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == 5 and len([m for m in net.features
                                    if isinstance(m, torch.nn.MaxPool2d)]) == 3
    linear = [m for m in net.classifier if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linear][1:] == [(2048, 256), (256, 4)]
    assert net(torch.zeros(2, 3, 16, 16)).shape == (2, 4)


def test_inverse_frequency_sampling_balances_classes() -> None:
    y = np.array([0] * 900 + [2] * 100)
    s = InverseFrequencySampler(y, seed=1, num_samples=4000)
    drawn = y[list(s)]
    assert 0.4 < (drawn == 2).mean() < 0.6
    s.set_epoch(1)
    assert list(s)[:20] != list(InverseFrequencySampler(y, seed=1, num_samples=4000))[:20]


def test_learns_separable_toy_problem(tmp_path: Path) -> None:
    x, y = _toy()
    m = _model()
    m.fit(x, y, tmp_path / "ckpt", seed=0)
    xt, yt = _toy(400, seed=1)
    probs = m.predict_proba(xt)
    assert probs.shape == (400, 4) and np.allclose(probs.sum(1), 1, atol=1e-5)
    assert (probs.argmax(1) == yt).mean() > 0.9
    d = m.error_distribution(probs)
    assert isinstance(d, Piecewise) and d.p_failure(1.0).shape == (400,)
    assert m.embed(xt[:5]).shape == (5, 32)


def test_same_seed_same_weights(tmp_path: Path) -> None:
    x, y = _toy(300)
    a, b, c = _model(1), _model(1), _model(1)
    a.fit(x, y, tmp_path / "a", seed=3)
    b.fit(x, y, tmp_path / "b", seed=3)
    c.fit(x, y, tmp_path / "c", seed=4)
    assert torch.equal(_weights(a), _weights(b))
    assert not torch.equal(_weights(a), _weights(c))
    assert np.array_equal(a.predict_proba(x[:50]), b.predict_proba(x[:50]))


def test_resume_after_checkpoint_matches_uninterrupted(tmp_path: Path) -> None:
    x, y = _toy(300)
    full = _model(2)
    full.fit(x, y, tmp_path / "full", seed=0)
    part = _model(1)
    part.fit(x, y, tmp_path / "resumed", seed=0)
    assert (tmp_path / "resumed" / "last.ckpt").exists()
    resumed = _model(2)
    resumed.fit(x, y, tmp_path / "resumed", seed=0)  # picks up last.ckpt at epoch 1
    assert resumed.module.current_epoch == 2
    assert torch.allclose(_weights(full), _weights(resumed))
    loaded = _model(2)
    loaded.load(tmp_path / "resumed" / "last.ckpt")
    assert torch.equal(_weights(loaded), _weights(resumed))


def test_no_patches_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no labelled patches"):
        _model().fit(np.zeros((0, 9, 9, 3), np.uint8), np.zeros(0), tmp_path)
    with pytest.raises(RuntimeError, match="fit"):
        _model().predict_proba(np.zeros((1, 9, 9, 3), np.uint8))


def test_learns_what_only_the_patch_position_tells(tmp_path: Path) -> None:
    """Identical-looking patches whose class depends on where they are (SGBM's blind band
    at the left border): learnable with the position planes, not without."""
    rng = np.random.default_rng(3)
    n = 1200
    centres = rng.random((n, 2)).astype(np.float32)
    y = np.where(centres[:, 0] < 0.3, 3, 1)  # FN left of 30 % of the width, TN elsewhere
    x = rng.integers(90, 110, (n, 9, 9, 3)).astype(np.uint8)
    accs = {}
    for coords in (True, False):
        m = PatchClassifier(input_size=16, width_mult=0.25, hidden=[64, 32], epochs=4,
                            samples_per_epoch=1200, batch_size=32, coords=coords, hflip=False)
        m.fit(x[:900], y[:900], tmp_path / f"c{coords}", seed=0, centres=centres[:900])
        pred = m.predict_proba(x[900:], centres[900:]).argmax(1)
        accs[coords] = float((pred == y[900:]).mean())
    assert accs[True] >= 0.9
    assert accs[False] <= 0.75


def test_position_planes_need_centres(tmp_path: Path) -> None:
    x, y = _toy(64)
    m = PatchClassifier(input_size=16, width_mult=0.25, hidden=[16, 8], epochs=1,
                        samples_per_epoch=64, coords=True)
    m.fit(x, y, tmp_path, centres=np.full((64, 2), 0.5, np.float32))
    with pytest.raises(ValueError, match=r"centres must be \(3, 2\)"):
        m.predict_proba(x[:3], np.zeros((2, 2), np.float32))


def test_calibration_gives_back_the_class_prior_when_it_lowers_held_out_nll() -> None:
    """Balanced sampling makes raw probabilities uniform-ish; on held-out labels that are
    97 % TN the Bayes correction (power 1) is the best, and restores the prior exactly."""
    m = PatchClassifier()
    counts = np.array([10, 970, 10, 10])
    labels = np.array([1] * 97 + [0, 2, 3])
    raw = np.full((100, 4), 0.25, np.float32)
    rule = m.calibrate(raw, labels, counts)
    assert rule["prior_power"] == 1.0
    np.testing.assert_allclose(m._restore_prior(raw), np.tile(counts / counts.sum(), (100, 1)),
                               rtol=1e-5)
    restored = PatchClassifier()
    restored.set_calibration(rule)
    np.testing.assert_allclose(restored._restore_prior(raw), m._restore_prior(raw))


def test_calibration_keeps_sharp_correct_probabilities() -> None:
    """Where the raw probabilities already pick the rare classes right, giving the prior
    back only hurts, so the calibration leaves them alone (power 0)."""
    m = PatchClassifier()
    labels = np.array([2] * 50 + [1] * 50)
    raw = np.where(np.arange(4)[None, :] == labels[:, None], 0.97, 0.01).astype(np.float32)
    assert m.calibrate(raw, labels, np.array([10, 970, 10, 10]))["prior_power"] == 0.0
    np.testing.assert_array_equal(m._restore_prior(raw), raw)


def _rare_class_probs(seed: int, n: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Calibrated-looking probabilities where TN always has the largest one, but FP rows
    carry ~3x TN rows' p(FP) and FN rows ~2.5x their p(FN): plain argmax never says FP or
    FN, a weight of ~10 on FP and ~20 on FN separates them."""
    rng = np.random.default_rng(seed)
    y = rng.choice(4, n, p=[0.05, 0.85, 0.07, 0.03])
    mean = np.array([[0.60, 0.35, 0.03, 0.02],   # TP
                     [0.02, 0.90, 0.05, 0.03],   # TN
                     [0.02, 0.80, 0.15, 0.03],   # FP
                     [0.02, 0.90, 0.01, 0.07]])  # FN
    p = mean[y] * rng.uniform(0.9, 1.1, (n, 4))
    return (p / p.sum(axis=1, keepdims=True)).astype(np.float32), y


def test_decision_rule_weights_recover_a_class_plain_argmax_never_picks() -> None:
    """Weights chosen on one held-out sample lift FP and FN out of TN's shadow, and raise
    macro F1 on another sample of the same kind (what the test sessions are to training)."""
    probs, y = _rare_class_probs(seed=0)
    test_probs, test_y = _rare_class_probs(seed=1)
    assert not np.isin(probs.argmax(1), (FP, FN)).any()
    m = PatchClassifier()
    np.testing.assert_array_equal(m.decide(test_probs), test_probs.argmax(1))  # before: argmax
    w = m.choose_decision_rule(probs, y)
    assert w[TN] == 1.0 and w[FP] > 1.0 and w[FN] > 1.0
    pred = m.decide(test_probs)
    assert (pred == FP).any() and (pred == FN).any()
    before, after = macro_f1(test_y, test_probs.argmax(1)), macro_f1(test_y, pred)
    assert after > before + 0.3 and after > 0.9
    # deterministic, and restored from the calibration dict as chosen
    np.testing.assert_array_equal(PatchClassifier().choose_decision_rule(probs, y), w)
    restored = PatchClassifier()
    restored.set_calibration(m.calibration())
    np.testing.assert_array_equal(restored.decide(test_probs), pred)


def test_decision_rule_keeps_weight_1_for_a_class_absent_from_held_out_labels() -> None:
    """No FN label to score: its weight stays 1 even where calling the mislabelled-as-TN
    FP rows 'FN' would raise macro F1 (by cleaning TN's precision)."""
    rng = np.random.default_rng(0)
    y = rng.choice([TP, TN, FP], 1000, p=[0.1, 0.8, 0.1])
    probs = np.where(y[:, None] == TP, [0.7, 0.2, 0.05, 0.05], [0.05, 0.8, 0.05, 0.1])
    probs[y == FP] = [0.05, 0.6, 0.05, 0.3]  # p(FP) uninformative, p(FN) high
    trap = weighted_argmax(probs, np.array([1.0, 1.0, 1.0, 4.0]))
    assert macro_f1(y, trap) > macro_f1(y, probs.argmax(1))  # what a blind search would take
    w = PatchClassifier().choose_decision_rule(probs, y)
    assert w[FN] == 1.0 and w[TN] == 1.0
    np.testing.assert_array_equal(PatchClassifier().choose_decision_rule(probs[:0], y[:0]),
                                  np.ones(4))


def test_old_calibration_without_class_weights_loads_as_plain_argmax() -> None:
    """decision_rule.json files written before the weights decide by argmax."""
    m = PatchClassifier()
    m.class_weights = np.array([1.0, 1.0, 8.0, 8.0])
    m.set_calibration({"class_prior": [0.03, 0.95, 0.01, 0.01], "prior_power": 1.0})
    assert m.prior_power == 1.0
    np.testing.assert_array_equal(m.class_weights, np.ones(4))
    probs, _ = _rare_class_probs(seed=0, n=200)
    np.testing.assert_array_equal(m.decide(probs), probs.argmax(1))
    assert m.calibration()["class_weights"] == [1.0, 1.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="class_weights"):
        m.set_calibration({"class_weights": [1.0, 0.0, 2.0, 2.0]})


def test_frame_inputs_are_the_patches_and_their_context() -> None:
    """Cut from the resized image, the windows equal the patches at context 1 and input
    size = patch size, and the area-resized context crops at context 3."""
    from ipr_exp.perception.obstacles import PatchGrid

    img = np.random.default_rng(0).integers(0, 255, (72, 96, 3)).astype(np.uint8)
    grid = PatchGrid(96, 72, 12, 9)  # corners on multiples of 3: exact 1/3 scaling
    same = PatchClassifier(input_size=12, context=1.0)
    x, c = same.frame_inputs(img, grid)
    np.testing.assert_array_equal(x, grid.crops(img))
    np.testing.assert_allclose(c[0], [6 / 96, 6 / 72])
    wide = PatchClassifier(input_size=12, context=3.0)
    xw, _ = wide.frame_inputs(img, grid)
    # The 36 px windows around the patches, cut from the reflect-padded image.
    padded = np.pad(img, ((12, 12), (12, 12), (0, 0)), mode="reflect")
    windows = PatchGrid(96 + 24, 72 + 24, 36, 9).crops(padded)
    ref = torch.nn.functional.interpolate(
        torch.as_tensor(windows).permute(0, 3, 1, 2).float(), size=(12, 12),
        mode="area").permute(0, 2, 3, 1).numpy()
    assert xw.shape == (len(grid), 12, 12, 3)
    b = grid.boxes
    inside = (b[:, 0] >= 12) & (b[:, 1] >= 12) & (b[:, 2] <= 96 - 12) & (b[:, 3] <= 72 - 12)
    assert inside.sum() > 10
    assert np.abs(xw[inside].astype(float) - ref[inside]).max() <= 1.0  # uint8 rounding


def test_fit_trains_through_the_trainer_config_it_is_given(tmp_path: Path) -> None:
    """Issue 14: the patch classifier trains through the one Trainer factory of the
    `trainer` config group (so trainer=ddp or a GPU reaches it), not its own Trainer."""
    from ipr_exp.training.trainer import TrainerSettings

    built: list[int] = []

    class Spy(TrainerSettings):
        def build(self, max_epochs, ckpt_dir, **kwargs):  # type: ignore[no-untyped-def]
            built.append(int(max_epochs))
            return super().build(max_epochs, ckpt_dir, **kwargs)

    x, y = _toy(200)
    m = _model()
    m.fit(x, y, tmp_path / "ckpt", seed=0, settings=Spy())
    assert built == [m.epochs]
    assert (tmp_path / "ckpt" / "last.ckpt").exists()


# -- perception_input: F's output as input planes ----------------------------------------


def _blob_scene() -> tuple[np.ndarray, np.ndarray, np.ndarray, object, object]:
    """A 96x72 image, F's depth 20 m everywhere (beyond obstacle range) except one 2 m blob
    over exactly the patch at row 2, column 3 (pixels u 27..38, v 18..29), with no depth in
    the left 9 columns; camera 1.6 m above the road."""
    from ipr_exp.perception.obstacles import ObstacleDetector, PatchGrid

    img = np.random.default_rng(0).integers(0, 255, (72, 96, 3)).astype(np.uint8)
    depth = np.full((72, 96), 20.0, np.float32)
    depth[18:30, 27:39] = 2.0
    depth[:, :9] = np.nan
    K = np.array([[50.0, 0, 48], [0, 50.0, 36], [0, 0, 1]])
    return img, depth, K, ObstacleDetector(camera_height_m=1.6), PatchGrid(96, 72, 12, 9)


def test_frame_inputs_stack_fs_output_on_the_same_window() -> None:
    """F's planes (inverse depth, valid, obstacle) follow RGB in each window, cut with the
    same indices: the near blob fills the centre of its own patch's window and sits at
    the matching offset in its neighbour's, and the RGB channels are the image-only ones."""
    img, depth, K, det, grid = _blob_scene()
    blob = 2 * grid.shape[1] + 3  # row-major patch index of the blob's patch
    # context 1, input = patch size: every window is the patch itself
    m = PatchClassifier(input_size=12, context=1.0, perception_input=True,
                        perception_min_depth_m=1.0)
    x, c = m.frame_inputs(img, grid, depth, K, det)
    assert x.shape == (len(grid), 12, 12, 6) and x.dtype == np.uint8 and m.channels == 6
    np.testing.assert_array_equal(x[..., :3], grid.crops(img))
    np.testing.assert_array_equal(c, grid.centres())
    assert (x[blob, ..., 3] == 128).all()   # 1.0 m / 2 m -> 0.5 -> 128
    assert (x[blob, ..., 4] == 255).all()   # F has a depth
    assert (x[blob, ..., 5] == 255).all()   # 1.84-2.32 m above the road: obstacle
    others = [k for k, b in enumerate(grid.boxes)
              if b[0] >= 39 or b[2] <= 27 or b[1] >= 30 or b[3] <= 18]
    assert len(others) > 50 and (x[others, ..., 5] == 0).all()
    far = [k for k in others if grid.boxes[k][0] >= 9]
    assert (x[far, ..., 3] == 13).all() and (x[far, ..., 4] == 255).all()  # 1/20 -> 13
    assert (x[0, :, :9, 3:] == 0).all() and (x[0, :, 9:, 4] == 255).all()  # no depth: 0
    # context 3: the windows are resized by 1/3, the 12 px blob becomes 4 px
    wide = PatchClassifier(input_size=12, context=3.0, perception_input=True,
                           perception_min_depth_m=1.0)
    xw, _ = wide.frame_inputs(img, grid, depth, K, det)
    image_only, _ = PatchClassifier(input_size=12, context=3.0).frame_inputs(img, grid)
    np.testing.assert_array_equal(xw[..., :3], image_only)
    centre = np.zeros((12, 12), bool)
    centre[4:8, 4:8] = True
    np.testing.assert_array_equal(xw[blob, ..., 5], np.where(centre, 255, 0))
    # the right neighbour's window (9 px = 3 small px further right) holds it at cols 1-4
    right = np.zeros((12, 12), bool)
    right[4:8, 1:5] = True
    np.testing.assert_array_equal(xw[blob + 1, ..., 5], np.where(right, 255, 0))
    assert (xw[blob, 4:8, 4:8, 3] == 128).all()


def test_image_only_inputs_are_unchanged() -> None:
    """perception_input false (the original's input): F's depth is ignored, the windows
    are byte for byte what they were, RGB only, and the first convolution reads RGB +
    position as before (old checkpoints load)."""
    img, depth, K, det, grid = _blob_scene()
    for context in (1.0, 3.0):
        m = PatchClassifier(input_size=12, context=context)
        x, c = m.frame_inputs(img, grid)
        xd, cd = m.frame_inputs(img, grid, depth, K, det)
        assert x.shape == (len(grid), 12, 12, 3) and m.channels == 3
        assert x.tobytes() == xd.tobytes() and c.tobytes() == cd.tobytes()
        assert m.prepare(x).shape == (len(grid), 3, 12, 12)
    stem = PatchClassifier(coords=True).new_module(0).net.features[0]
    assert stem.in_channels == 5
    stem = PatchClassifier(coords=True, perception_input=True).new_module(0).net.features[0]
    assert stem.in_channels == 8
    with pytest.raises(ValueError, match="needs F's depth"):
        PatchClassifier(perception_input=True).frame_inputs(img, grid)


def test_checkpoint_without_perception_input_loads_as_image_only(tmp_path: Path) -> None:
    """A checkpoint written before the option (no such hyperparameter) is image-only; a
    config that disagrees with its checkpoint is a clear error."""
    x, y = _toy(64)
    m = PatchClassifier(input_size=16, width_mult=0.25, hidden=[16, 8], epochs=1,
                        samples_per_epoch=64)
    m.fit(x, y, tmp_path / "ckpt", seed=0)
    ckpt = torch.load(tmp_path / "ckpt" / "last.ckpt", map_location="cpu", weights_only=False)
    del ckpt["hyper_parameters"]["perception_input"]
    torch.save(ckpt, tmp_path / "old.ckpt")
    old = PatchClassifier(input_size=16)
    old.load(tmp_path / "old.ckpt")
    assert torch.equal(_weights(old), _weights(m))
    np.testing.assert_array_equal(old.predict_proba(x[:8]), m.predict_proba(x[:8]))
    with pytest.raises(ValueError, match="perception_input=False"):
        PatchClassifier(input_size=16, perception_input=True).load(tmp_path / "old.ckpt")


def test_learns_what_only_fs_output_tells(tmp_path: Path) -> None:
    """Windows whose RGB says nothing (noise of one distribution), labelled FP where F
    claims an obstacle in the window's centre and TN where F sees road: learnable with F's
    planes, chance without (what a ghost obstacle on a dark road is to the image)."""
    rng = np.random.default_rng(5)
    n, s = 1200, 16
    y = np.where(rng.random(n) < 0.5, FP, TN)
    x = np.zeros((n, s, s, 6), np.uint8)
    x[..., :3] = rng.integers(60, 90, (n, s, s, 3))
    x[..., 3] = 40                  # road at ~7 m
    x[..., 4] = 255
    ghost = y == FP
    x[ghost, 6:10, 6:10, 3] = 110     # F's ghost: nearer ...
    x[ghost, 6:10, 6:10, 5] = 255     # ... and an obstacle pixel
    accs = {}
    for perception in (True, False):
        m = PatchClassifier(input_size=s, width_mult=0.25, hidden=[64, 32], epochs=3,
                            samples_per_epoch=900, batch_size=32, perception_input=perception)
        xs = x if perception else np.ascontiguousarray(x[..., :3])
        m.fit(xs[:900], y[:900], tmp_path / f"p{perception}", seed=0)
        pred = m.predict_proba(xs[900:]).argmax(1)
        accs[perception] = float((pred == y[900:]).mean())
    assert accs[True] >= 0.95
    assert accs[False] <= 0.7

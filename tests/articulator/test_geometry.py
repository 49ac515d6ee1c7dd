"""artic_sim.articulator.geometry: a scaled model is similar to the original, and a speaker made
by a scaled model has its scales recovered from its EMA."""

import numpy as np
import pytest

from artic_sim.articulator.calibrate import Calibration
from artic_sim.articulator.geometry import (
    GeometryScales,
    calibrate_geometry,
    contact_free_limit,
    scaled_model,
    scaled_rest_coils_m,
)
from artic_sim.articulator.model import ArticulatorModel
from artic_sim.errors import DataError
from artic_sim.physics.simulate import simulate

RIGID = dict(scale_m_per_cm=0.01, rotation_rad=np.radians(-7.0), translation_m=[0.0031, -0.0122])


@pytest.fixture(scope="module")
def model():
    return ArticulatorModel.load()


def _activations(n_muscles, seed=42):
    """1 s at rest, 0.4 s of smooth random activation, 0.3 s at rest (200 Hz frames; the rest
    is the densest half of the frames, as the rest estimate's default fraction assumes)."""
    rng = np.random.default_rng(seed)
    knots = rng.uniform(0, 0.6, size=(9, n_muscles))
    motion = np.stack([np.interp(np.linspace(0, 8, 80), np.arange(9), knots[:, i]) for i in range(n_muscles)], 1)
    return np.concatenate([np.zeros((200, n_muscles)), motion, np.zeros((60, n_muscles))])


def test_uniform_scale_is_dynamically_similar(model):
    """Same activations on a model scaled by 0.8: the coils move exactly 0.8 x as far."""
    small = scaled_model(GeometryScales(vocal_tract=0.8))
    assert np.allclose(small.rest_coil_positions_m, 0.8 * model.rest_coil_positions_m, atol=1e-15)
    acts = _activations(model.n_muscles)
    a, b = simulate(model, acts), simulate(small, acts)
    assert np.ptp(a.coil_positions_m, axis=0).max() > 5e-3  # it really moves (m)
    assert np.allclose(b.coil_positions_m, 0.8 * a.coil_positions_m, atol=1e-10)
    assert b.max_contact_penetration_m == pytest.approx(0.8 * a.max_contact_penetration_m, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("scales", [GeometryScales(tongue=0.8), GeometryScales(lips=1.3, jaw=1.1),
                                    GeometryScales(vocal_tract=1.1, tongue=0.9, lips=0.8)])
def test_region_scales_move_the_rest_coils_as_mapped(model, scales):
    """The built model's rest coils are the region map of the original's; zero activation
    holds the rest posture (no contact, no passive muscle force)."""
    m = scaled_model(scales)
    assert np.allclose(m.rest_coil_positions_m, scaled_rest_coils_m(model, scales), atol=1e-12)
    data = m.new_data()
    assert data.ncon == 0
    assert np.abs(data.qacc).max() < 1e-9
    assert not np.allclose(m.rest_coil_positions_m, model.rest_coil_positions_m, atol=1e-4)


def test_known_scales_are_recovered(model, tmp_path):
    """EMA made by a speaker 0.85 x the model's size with a 1.1 x tongue and 1.25 x lips,
    mapped rigidly (metric) into an EMA frame: the scales and the transform come back."""
    true = GeometryScales(vocal_tract=0.85, tongue=1.1, lips=1.25)
    speaker = scaled_model(true)
    coils = simulate(speaker, _activations(model.n_muscles)).coil_positions_m
    ema = Calibration(**RIGID).model_to_ema_cm(coils)
    fitted_model, cal, scales = calibrate_geometry(ema, model)
    for name in ("vocal_tract", "tongue", "lips"):
        assert getattr(scales, name) == pytest.approx(getattr(true, name), rel=1e-6)
    assert cal.rotation_rad == pytest.approx(RIGID["rotation_rad"], abs=1e-8)
    assert np.allclose(cal.translation_m, RIGID["translation_m"], atol=1e-9)
    assert np.allclose(cal.coil_scales_m_per_cm, 0.01, rtol=1e-6)  # the speaker is the scaled model: metric
    assert np.allclose(cal.ema_to_model_m(ema), coils * [1, 0, 1], atol=1e-9)
    assert np.allclose(fitted_model.rest_coil_positions_m, speaker.rest_coil_positions_m, atol=1e-9)
    cal.save(tmp_path / "c.json")
    assert Calibration.load(tmp_path / "c.json").geometry_scales == pytest.approx(scales.to_dict())


def test_recovery_with_coil_noise(model):
    """0.2 mm coil noise: the scales within 2 %."""
    true = GeometryScales(vocal_tract=1.1, tongue=0.9, lips=0.8)
    coils = simulate(scaled_model(true), _activations(model.n_muscles, seed=5)).coil_positions_m
    ema = Calibration(**RIGID).model_to_ema_cm(coils)
    ema = ema + np.random.default_rng(3).normal(0, 0.02, ema.shape)
    _, _, scales = calibrate_geometry(ema, model)
    for name in ("vocal_tract", "tongue", "lips"):
        assert getattr(scales, name) == pytest.approx(getattr(true, name), rel=0.02)


def test_a_long_tongue_is_capped_where_the_tract_holds_it(model):
    """A speaker whose coils ask for a 1.5 x tongue: the fitted tongue stops at the contact-free
    limit, and the scaled model is contact-free at rest."""
    limit = contact_free_limit("tongue")
    assert 1.0 < limit < 1.5
    assert scaled_model(GeometryScales(tongue=min(1.6, limit + 0.02))).new_data().ncon > 0
    rest = np.asarray(model.rest_coil_positions_m)
    big = np.repeat(rest[None], 50, axis=0)
    tip = scaled_rest_coils_m(model, GeometryScales(tongue=1.5))
    big[:, 3:] = tip[3:]
    ema = Calibration(**RIGID).model_to_ema_cm(big)
    fitted_model, _, scales = calibrate_geometry(ema, model)
    assert scales.tongue <= limit + 1e-12
    assert fitted_model.new_data().ncon == 0


def test_bad_scales_are_refused():
    with pytest.raises(DataError, match="tongue"):
        GeometryScales(tongue=0.0)
    with pytest.raises(DataError, match="vocal_tract"):
        GeometryScales(vocal_tract=float("nan"))


@pytest.mark.slow
def test_geometry_option_fits_a_scaled_speaker(model, tmp_path):
    """The fit path's geometry option (model_for_calibration) on EMA made by a speaker 0.8 x
    the model's size with 0.9 x tongue and 0.8 x lips: it returns the scaled model and the
    metric calibration onto it, and the fit on that model puts the coils where the speaker's
    were, in metres (the similarity calibration onto the unscaled model fits as closely in
    its own frame, but that frame is not the speaker's size); a saved calibration gives the
    same model back."""
    from artic_sim.articulator.geometry import model_for_calibration
    from artic_sim.fit import fit_ema

    true = GeometryScales(vocal_tract=0.8, tongue=0.9, lips=0.8)
    coils = simulate(scaled_model(true), _activations(model.n_muscles, seed=7)).coil_positions_m
    ema = Calibration(**RIGID).model_to_ema_cm(coils)
    fit_model, cal = model_for_calibration(ema, model, geometry=True)
    for name in ("vocal_tract", "tongue", "lips"):
        assert cal.geometry_scales[name] == pytest.approx(getattr(true, name), rel=1e-6)
    _, targets, fit = fit_ema(fit_model, ema, cal, jit=False)
    assert np.allclose(targets[..., [0, 2]], coils[..., [0, 2]], atol=1e-9)  # metric: the speaker's own coils
    fitted = np.asarray(fit_model.coil_positions_at_m(fit.qpos))
    assert np.abs(fitted - coils)[..., [0, 2]].max() < 0.1e-3 and not fit.unreachable.any()
    plain_model, plain_cal = model_for_calibration(ema, model)
    assert plain_model is model and plain_cal.geometry_scales is None
    plain_targets = plain_cal.ema_to_model_m(ema)
    assert np.abs(plain_targets - coils)[..., [0, 2]].max() > 1e-3  # the unscaled model's frame
    cal.save(tmp_path / "c.json")
    again, _ = model_for_calibration(ema, model, Calibration.load(tmp_path / "c.json"))
    assert np.allclose(again.rest_coil_positions_m, fit_model.rest_coil_positions_m, atol=1e-12)

"""The forward simulation of fitted activations follows the fitted postures (issue 4's drift).

The fit (artic_sim.fit) keeps each frame's activations within one frame's reach of MuJoCo's
muscle activation dynamics and balances the muscles' force-velocity curve, damping and
inertia; ``FitResult.controls`` are the controls that reproduce its activations. Simulating
those controls must put the coils where the fit put them.
"""

from __future__ import annotations

import numpy as np
import pytest

from artic_sim.evaluation.compare import coil_rmse_mm, model_made_ema
from artic_sim.fit import fit_ema
from artic_sim.articulator.model import ArticulatorModel
from artic_sim.physics.simulate import simulate

FOLLOW_RMSE_MM = 0.1  # per coil, simulated vs fitted coil positions (midsagittal)
FOLLOW_MAX_MM = 0.3  # any coil, any frame after the start-up
# the first frames: the fit's first frame is quasi-static and the simulation starts at rest,
# so the first 25 ms carry a start-up transient (measured 0.18 mm with model 0.2.0, 0.42 mm
# with 0.3.0, whose stronger blade muscles move the tip faster; 0.06-0.27 mm afterwards)
START_FRAMES = 5
START_MAX_MM = 0.5
ACTIVATION_TOL = 1e-6  # MuJoCo's activation state vs the fitted activations


@pytest.fixture(scope="module")
def fitted():
    model = ArticulatorModel.load()
    ema, cal = model_made_ema(model, n_frames=120, seed=3)
    _, _, fit = fit_ema(model, ema, cal)
    return model, fit


@pytest.mark.slow
def test_simulated_coils_follow_the_fit(fitted):
    model, fit = fitted
    assert fit.controls.shape == fit.activations.shape
    assert fit.controls.min() >= 0.0 and fit.controls.max() <= 1.0
    sim = simulate(model, fit.controls, qpos_init=fit.qpos[0], act_init=fit.activations[0])
    assert np.abs(sim.muscle_activation - fit.activations).max() < ACTIVATION_TOL
    fit_coils = model.coil_positions_at_m(fit.qpos)
    rmse = coil_rmse_mm(sim.coil_positions_m, fit_coils)
    err = np.linalg.norm((sim.coil_positions_m - fit_coils)[..., [0, 2]], axis=-1) * 1e3
    assert rmse.max() < FOLLOW_RMSE_MM, rmse
    assert err[START_FRAMES:].max() < FOLLOW_MAX_MM, err[START_FRAMES:].max()
    assert err[:START_FRAMES].max() < START_MAX_MM, err[:START_FRAMES].max()
    # the same fit simulated with its activations as raw controls lags behind (what the
    # compensation removes): the test can tell the two apart
    raw = simulate(model, fit.activations, qpos_init=fit.qpos[0], act_init=fit.activations[0])
    assert coil_rmse_mm(raw.coil_positions_m, fit_coils).max() > 2 * FOLLOW_RMSE_MM


@pytest.mark.slow
def test_fitted_activations_stay_within_one_frames_reach(fitted):
    model, fit = fitted
    from artic_sim.physics.muscle_activation import MuscleActivation

    lo, hi = MuscleActivation(model.mj_model).reachable_range(fit.activations[:-1].copy())
    ok = fit.success[1:] & fit.success[:-1]
    a = fit.activations[1:]
    assert np.all((a >= lo - 1e-12) & (a <= hi + 1e-12) | ~ok[:, None])


@pytest.mark.slow
def test_artic_simulate_on_a_fit_folder_uses_its_controls(fitted, tmp_path):
    """``artic simulate FIT_DIR`` runs the fit's controls.npy from its first posture and
    activation state: the simulated activations are the fitted ones."""
    from artic_sim.cli import main as cli
    from artic_sim.fit import save_fit

    model, fit = fitted
    save_fit(tmp_path / "fit", fit)
    assert (tmp_path / "fit" / "controls.npy").is_file()
    assert cli.main(["simulate", str(tmp_path / "fit"), "--out", str(tmp_path / "sim"), "--no-vertices"]) == 0
    with np.load(tmp_path / "sim" / "simulation.npz") as z:
        act, qpos = z["muscle_activation"], z["qpos"]
    assert np.abs(act - fit.activations).max() < ACTIVATION_TOL
    rmse = coil_rmse_mm(model.coil_positions_at_m(qpos), model.coil_positions_at_m(fit.qpos))
    assert rmse.max() < FOLLOW_RMSE_MM, rmse

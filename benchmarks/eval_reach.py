"""Where the physics path's coil residual comes from: kinematic reach against muscle reach.

For every (sub-sampled) frame of the clips, three postures are compared on the calibrated
targets (as ``artic compare`` calibrates, per clip):

- **kinematic**: inverse kinematics within the joint ranges, contacts as a penalty, no
  muscles (bounded least squares on the compiled coil and contact-gap functions of
  artic_sim.fit): what the model's joints can reach at all;
- **physics fit**: the activation fit (artic_sim.fit), what the muscles reach in balance
  with the springs and dynamics;

and at the kinematic posture the generalised force the springs need that the bounded
muscles cannot supply (the best box-bounded muscle forces by least squares, per joint,
relative to each joint's stiffness: a displacement in mm or rad that no activation holds).
A residual that the kinematic posture removes but the fit does not is a muscle problem; one
that neither removes is a missing degree of freedom or range.

    python3 benchmarks/eval_reach.py --corpus corpora/multi2 --speakers m30,m08,f35 --raw \\
        --fileset corpora/multi2/filesets/testfiles.txt --every 4
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from artic_sim.conventions import COILS  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from eval_coils import corpus_clips  # noqa: E402


def inverse_kinematics(problem, targets_mm, q_start, w_contact: float = 100.0, w_reg: float = 1e-4):
    """Postures (T, nq) that minimise the coil error (mm^2) within the joint ranges, contact
    penetration (mm) penalised, a small pull to the rest posture (scaled units); warm-started
    frame to frame from ``q_start`` (nq,)."""
    from scipy.optimize import least_squares

    s = problem.q_scale
    lo, hi = problem.q_lo / s, problem.q_hi / s
    z = np.clip(q_start / s, lo + 1e-9, hi - 1e-9)
    out = []
    for target in targets_mm:
        def fun(z):
            coil, _, gap, _ = problem.geometry(z * s)
            r = np.concatenate([coil - target, np.sqrt(w_contact) * np.minimum(gap, 0.0), np.sqrt(w_reg) * z])
            return r

        def jac(z):
            _, d_coil, gap, d_gap = problem.geometry(z * s)
            jg = np.where((gap < 0.0)[:, None], np.asarray(d_gap), 0.0) * np.sqrt(w_contact)
            return np.vstack([np.asarray(d_coil), jg, np.sqrt(w_reg) * np.eye(len(z)) / s]) * s

        sol = least_squares(fun, z, jac=jac, bounds=(lo, hi), method="trf", max_nfev=50, xtol=1e-8)
        z = sol.x
        out.append(z * s)
    return np.asarray(out)


def muscle_deficit(problem, qpos, n_muscles):
    """Per joint (nq,): the static spring force at ``qpos`` the best activations in [0, 1]
    leave unbalanced, divided by the joint stiffness (mm for slides, rad for hinges)."""
    from scipy.optimize import lsq_linear

    f0, _, f_a = problem.static_balance(qpos, np.zeros(n_muscles))
    f0, f_a = np.asarray(f0).ravel(), np.asarray(f_a)
    sol = lsq_linear(f_a, -f0, bounds=(0.0, 1.0))
    return f0 + f_a @ sol.x, sol.x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--corpus", required=True)
    ap.add_argument("--speakers", required=True)
    ap.add_argument("--raw", action="store_true")
    ap.add_argument("--fileset")
    ap.add_argument("--articulator")
    ap.add_argument("--every", type=int, default=4, help="every n-th frame")
    ap.add_argument("--clips", type=int, default=0, help="at most this many clips (0: all)")
    args = ap.parse_args(argv)

    from artic_sim.articulator.calibrate import estimate_calibration
    from artic_sim.articulator.model import ArticulatorModel
    from artic_sim.fit import fit_ema
    from artic_sim.fit.api import cached_fitter
    from artic_sim.io.ema import read_ema_cm

    only = None
    if args.fileset:
        only = {x.strip() for x in Path(args.fileset).read_text().splitlines() if x.strip()}
    clips = corpus_clips(args.corpus, args.speakers.split(","), args.raw, only)
    if args.clips:
        clips = clips[: args.clips]
    model = ArticulatorModel.load(args.articulator)
    problem = cached_fitter(model).problem
    names = model.joint_names
    fit_res, ik_res, deficits, acts = [], [], [], []
    for speaker, path in clips:
        ema = read_ema_cm(path)
        cal = estimate_calibration(ema, model)
        _, targets, fit = fit_ema(model, ema, cal)
        sel = np.arange(0, len(ema), args.every)
        t_mm = targets[sel][:, :, [0, 2]].reshape(len(sel), -1) * 1000.0
        q_ik = inverse_kinematics(problem, t_mm, fit.qpos[sel[0]])
        coil_ik = np.array([problem.coil_xz_mm(q) for q in q_ik])
        ik_res.append(np.linalg.norm(coil_ik - t_mm.reshape(len(sel), -1, 2), axis=-1))
        fit_res.append(fit.residual_mm[sel])
        d = [muscle_deficit(problem, q, model.n_muscles) for q in q_ik]
        deficits.append(np.array([x[0] for x in d]))
        acts.append(np.array([x[1] for x in d]))
        print(f"{path.name} {speaker}: fit {fit.residual_mm.mean(0).round(2)} ik {ik_res[-1].mean(0).round(2)}", file=sys.stderr)
    fit_res, ik_res = np.concatenate(fit_res), np.concatenate(ik_res)
    deficits, acts = np.concatenate(deficits), np.concatenate(acts)
    print(f"{len(clips)} clips, {len(fit_res)} frames (every {args.every})")
    print("mean residual mm   " + " ".join(f"{c:>5s}" for c in COILS) + "  far>5mm")
    for name, r in (("physics fit", fit_res), ("kinematic IK", ik_res)):
        print(f"{name:18s} " + " ".join(f"{v:5.2f}" for v in r.mean(0)) + f"  {np.mean(r.max(1) > 5) * 100:5.1f} %")
    print("unbalanced spring force at the IK posture / stiffness (RMS over frames; mm or rad):")
    rms = np.sqrt(np.mean(deficits**2, axis=0))
    for i in np.argsort(-rms):
        print(f"  {names[i]:18s} {rms[i]:.4f}")
    sat = np.mean(acts > 0.99, axis=0)
    print("muscles at full activation in the best static forces (fraction of frames):")
    for i in np.argsort(-sat):
        if sat[i] > 0.02:
            print(f"  {model.muscle_names[i]:32s} {sat[i]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

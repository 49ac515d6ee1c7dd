"""A ``sim-animate`` run over its input a block at a time: :class:`BlockRun`.

The passes are ``artic_sim.run.blocks``'s; the stages (``analytic_stage``, ``fit_stage``,
...) are ``artic_sim.run.pipeline``'s, called through that module so they are its
functions (one place for each). ``artic_sim.run.pipeline.animate`` makes the temporary
folder, runs this and moves the folder into place.
"""

from __future__ import annotations

import numpy as np

from artic_sim.conventions import FRAME_RATE_HZ
from artic_sim.run import pipeline as P


class BlockRun:
    """One run's passes (``artic_sim.run.blocks``) into its temporary folder ``tmp``:
    ``execute()`` returns the report (without the stage timings); ``cancel()`` stops the
    workers after a failure (the caller then removes ``tmp``)."""

    def __init__(self, in_path, tmp, opt, inversion_model, articulator, audio, reference, timer):
        self.in_path, self.tmp, self.opt = in_path, tmp, opt
        self.inversion_model, self.articulator = inversion_model, articulator
        self.audio, self.reference, self.timer = audio, reference, timer
        self.physics = opt.controls in ("physics", "both")
        self.labels = [k for k in ("physics", "analytic") if opt.controls in (k, "both")]
        self.job = self.beside = self.outputs = None
        self.background: dict = {}  # seconds of work done by background workers

    def cancel(self) -> None:
        for worker in (self.beside, self.job):
            if worker is not None:
                try:
                    worker.cancel()
                except BaseException:
                    pass
        if self.outputs is not None:
            self.outputs.abort()

    def execute(self) -> dict:
        from artic_sim.run import blocks

        opt, timer, tmp = self.opt, self.timer, self.tmp
        if opt.video or opt.png_frames:
            self.job = self._start_video_job()
        with timer.stage("features"):
            source = blocks.features_pass(self.in_path, self.inversion_model, tmp,
                                          opt.block_frames or None)
        self.n = n = source.n_frames
        self.block = min(opt.block_frames or n, n)
        with timer.stage("inversion"):  # the blocks' features (of a recording) and EMA
            self.ema_path, busy_s = blocks.inversion_pass(self.inversion_model, source, tmp,
                                                          self.block, opt.workers)
        if busy_s is not None:
            self.background["features and inversion of the blocks"] = busy_s
        source.remove(tmp)
        with timer.stage("calibration"):
            self.calibration = blocks.calibration_of(self.ema_path, self.articulator)
            if hasattr(self.calibration, "save"):
                self.calibration.save(tmp / "calibration.json")
        ema_labels = self.labels
        self.outputs = blocks.BlockOutputs(tmp, n, self.articulator, self.physics, ema_labels)
        self.video_rows = None if self.job is None else blocks.VideoRows(
            self.articulator.mj_model, n, opt.fps, self.labels)
        self._block_loop()
        return self._finish()

    def _start_video_job(self):
        """The video's worker, started now: pyrender's import, the scene, the GL context,
        the shaders and the encoder are made ready while this thread does the rest."""
        from artic_sim.run.video_job import VideoJob

        opt, tmp = self.opt, self.tmp
        return VideoJob(self.articulator, P.video_spec(
            self.labels, tmp / "animation.mp4" if opt.video else None, size=opt.size,
            fps=opt.fps, audio_path=self.audio,
            png_dir=tmp / "frames" if opt.png_frames else None, views=opt.views,
            msaa_samples=opt.msaa_samples, processes=opt.render_processes,
            helper_kind=opt.workers), kind=opt.workers)

    def _block_loop(self) -> None:
        """Every block through the analytic pose, the fit and the simulation (their state
        carried from block to block) into the outputs."""
        from artic_sim.io.incremental import read_rows

        fit = None
        if self.physics:
            from artic_sim.run.chunked_fit import BlockFit
            from artic_sim.run.simulation_beside_fit import SimulationBesideFit

            fit = BlockFit(self.articulator)
            self.beside = SimulationBesideFit(self.articulator, self.n,
                                              kind=self._simulation_kind(),
                                              capacity=self.block)
        with self.timer.progress("blocks", total=self.n, unit="frame") as bar:
            for a in range(0, self.n, self.block):
                ema = read_rows(self.ema_path, a, a + self.block)
                self._one_block(a, ema, fit)
                bar.update(len(ema))
        if self.beside is not None:
            busy_s = self.beside.close()
            if self.beside.kind != "serial":
                self.background["simulation beside the fit"] = busy_s
        self.outputs.close()

    def _simulation_kind(self) -> str:
        from artic_sim.run.workers import kind_for

        return kind_for("simulation", self.opt.workers) if self.articulator.mj_model.nu else "serial"

    def _one_block(self, start: int, ema: np.ndarray, fit) -> None:
        timer, art, cal = self.timer, self.articulator, self.calibration
        with timer.stage("analytic", show=False):
            targets = np.asarray(cal.ema_to_model_m(ema), dtype=np.float64)
            controls_an, qpos_an = P.analytic_stage(ema, art, cal)
            coils_an = P._coil_positions_of_qpos(art, qpos_an)
        arrays = {"targets_m": targets, "analytic_controls": controls_an,
                  "qpos_analytic": qpos_an, "coil_positions_analytic_m": coils_an}
        ema_sim, rows = {}, {}
        if self.physics:
            with timer.stage("fit", show=False):
                fitted = P.fit_stage(art, targets, initial_qpos=qpos_an,
                                   on_frame=self.beside.on_frame, carry=fit)
            with timer.stage("simulation", show=False):
                sim = self.beside.take()
            arrays.update({"activations": fitted.activations, "qpos_physics": sim["qpos"],
                           "coil_positions_physics_m": sim["coil_positions_m"],
                           "qpos_fit": fitted.qpos, "fit_residual_mm": fitted.residual_mm,
                           "fit_unreachable": fitted.unreachable,
                           "muscle_activation": sim["muscle_activation"],
                           "fit_time_s": fitted.time_per_frame_s})
            self.outputs.deepest_m = sim["max_contact_penetration_m"]
            ema_sim["physics"] = P._coils_to_ema(cal, sim["coil_positions_m"])
            rows["physics"] = sim["qpos"]
        if "analytic" in self.labels:
            ema_sim["analytic"] = P._coils_to_ema(cal, coils_an)
            rows["analytic"] = qpos_an
        with timer.stage("report", show=False):
            self.outputs.add(start, arrays, ema_sim)
            if self.video_rows is not None:
                self.video_rows.add(rows, targets)

    def _finish(self) -> dict:
        """The report, the plots, the glTF, trajectories.npz and the video."""
        opt, timer, tmp = self.opt, self.timer, self.tmp
        with timer.stage("report", show=False):
            report = self._report()
            if opt.plots:
                self._plots()
        if opt.gltf:
            from artic_sim.render.viewer_page import export_animation

            with timer.stage("export", show=False):
                rows, targets = self._whole_rows()
                report["gltf"] = export_animation(tmp, self.articulator, rows, opt.fps,
                                                  self.audio, self.in_path.stem, targets)
                del rows, targets
        with timer.stage("report", show=False):
            self.outputs.finish()
        if self.job is not None:
            rows, targets = self.video_rows.result()
            with timer.stage("rendering", total=1, unit="frame") as bar:
                report["video"]["frames"] = self.job.render(rows, targets, bar)
            if self.job.setup_s is not None:
                self.background["video setup"] = self.job.setup_s
        with timer.stage("report"):
            if self.background:
                report["background_s"] = self.background
            report["outputs"] = P._output_names(tmp)
        return report

    def _whole_rows(self) -> tuple[dict, np.ndarray]:
        """The 200 Hz trajectories {label: qpos (T, nq)} and targets (T, 6, 3), read back."""
        m = self.outputs.members
        return ({k: np.load(m[f"qpos_{k}"]) for k in self.labels}, np.load(m["targets_m"]))

    def _plots(self) -> None:
        """The plots of every ``step``-th frame (all of an input up to ``PLOT_FRAMES``)."""
        from artic_sim.run.blocks import PLOT_FRAMES, read_every

        step = -(-self.n // PLOT_FRAMES)
        acts = read_every(self.tmp / "activations.npy", step) if self.physics else None
        ref = None if self.reference is None else self.reference[::step]
        P.save_plots(self.tmp, np.arange(0, self.n, step) / FRAME_RATE_HZ,
                   read_every(self.ema_path, step), self.outputs.ema_sim(step=step), acts,
                   self.articulator.muscle_names, ref)

    def _report(self) -> dict:
        """The report (without stage timings; the video frame count is filled in later)."""
        opt, out, n = self.opt, self.outputs, self.n
        report = {
            "input": str(self.in_path),
            "audio": None if self.audio is None else str(self.audio),
            "frames": n,
            "frame_rate_hz": FRAME_RATE_HZ,
            "duration_s": n / FRAME_RATE_HZ,
            "block_frames": self.block,
            "controls": opt.controls,
            "video": {"path": "animation.mp4" if opt.video else None, "frames": 0,
                      "fps": opt.fps, "audio": self.audio is not None and opt.video},
            "analytic": {"coil_error_mm": out.analytic_error.report()},
        }
        if self.physics:
            report["fit"] = {"residual_mm": out.fit_error.report(),
                             "unreachable_frames": out.unreachable,
                             "mean_time_per_frame_s": out.fit_time_s / n}
            report["simulation"] = {"coil_error_mm": out.sim_error.report(),
                                    "max_contact_penetration_m": float(out.deepest_m)}
        if self.reference is not None:
            report["reference"] = self._reference_scores()
        return report

    def _reference_scores(self) -> dict:
        from artic_sim.evaluation.metrics import rmse_cm
        from artic_sim.io.incremental import read_rows

        reference = self.reference
        m = min(len(reference), self.n)
        ema_pred = read_rows(self.ema_path, 0, m)
        ema_sim = self.outputs.ema_sim(stop=m)
        return {"path": str(self.opt.reference_path), "frames_compared": m,
                "inversion_rmse_cm": rmse_cm(ema_pred, reference[:m]),
                "obj": {k: P.lip_score(reference[:m], e) for k, e in ema_sim.items()},
                "rmse_cm": {k: rmse_cm(e, reference[:m]) for k, e in ema_sim.items()}}

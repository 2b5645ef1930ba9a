"""Time ``drive next`` on a 10 g record (issue 25: at most 2 s): the project read and checked, the response read,
aligned and scored, the next drive corrected and written, in-process (the command's own work, not its imports).

Run: ``python benchmarks/bench_drive.py``; prints the wall time of ``DriveProject(...).next(response)``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from shaketable.controllers import design_controller
from shaketable.drive.identification import identify_for_reference, measured_channels
from shaketable.drive.project import DriveProject, Recipe
from shaketable.labdata import LabRun, read_lab_file, write_lab_file
from shaketable.params import default_parameters, default_parameters_toml
from shaketable.plants import build_plant
from shaketable.sensors import Sensors
from shaketable.simulate import simulate

G = 10.0


def main() -> None:
    params = default_parameters().at_g(G)
    ctrl = design_controller("three-variable", params)
    plant = build_plant(params, "rigid", friction=False)
    sensors = Sensors(displacement_m=2e-6, acceleration_m_s2=0.05)
    recipe = Recipe("synthetic", G, ctrl.Ts_s)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "p"
        project = DriveProject.create(
            folder, recipe, default_parameters_toml(),
            lambda ref: identify_for_reference(plant, ctrl, ref, sensors=sensors, duration_s=20.0),
            controller="three-variable", sensors=sensors)
        drive = read_lab_file(folder / project.last.drive).channel("drive_displacement_m")
        result = simulate(plant, ctrl, drive, sample_time_s=ctrl.Ts_s, sensors=sensors)
        response = write_lab_file(Path(tmp) / "r.csv", LabRun("r", ctrl.Ts_s, {
            "reference_m": drive, **measured_channels(result, sensors)}), digits=17)
        start = time.perf_counter()
        DriveProject(folder).next(response)
        wall = time.perf_counter() - start
        print(f"drive next, {drive.size} samples ({(drive.size - 1) * ctrl.Ts_s:.1f} s at {1 / ctrl.Ts_s:g} Hz, "
              f"{G:g} g): {wall:.2f} s wall")


if __name__ == "__main__":
    main()

"""Build an exported controller with the system C compiler and load it with ctypes.

The compiler is ``CC`` if set, else the first of gcc, cc, clang on the path
(:func:`find_compiler`); every build is C99 with every warning an error
(:data:`WARNING_FLAGS`) and without floating-point contraction, so that no
fused multiply-add changes a sum the simulator does in two roundings.

:class:`NativeController` is the loaded controller: the header's API called
from Python, one sample at a time (:meth:`~NativeController.step`) or over a
whole record (:meth:`~NativeController.replay`), and the address of
``st_command``, which the compiled closed loop calls
(:func:`shaketable.simulate.simulate`'s ``native``).
"""

from __future__ import annotations

import ctypes
import json
import os
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..errors import DesignError

#: Flags of every build: the issue's warning-free C99, no contraction (module docstring).
WARNING_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
OPTIMISATION_FLAGS = ("-O2", "-ffp-contract=off")
#: The manifest an export writes next to its sources.
MANIFEST = "export.json"

def find_compiler() -> list[str] | None:
    """The C compiler's command: ``CC`` (split as a shell would), else gcc, cc or clang from the path; None if none."""
    if os.environ.get("CC"):
        return shlex.split(os.environ["CC"])
    for name in ("gcc", "cc", "clang"):
        path = shutil.which(name)
        if path:
            return [path]
    return None


def compile_c(sources: list[Path], output: Path, *, shared: bool, compiler: list[str] | None = None,
              flags: tuple[str, ...] = ()) -> Path:
    """Compile ``sources`` into ``output`` (a shared library, or a program), with :data:`WARNING_FLAGS`.

    Raises
    ------
    DesignError
        No compiler, or the compiler's own message (a warning included) when the build fails.
    """
    cc = compiler or find_compiler()
    if cc is None:
        raise DesignError("no C compiler: set CC or install gcc, cc or clang")
    cmd = [*cc, *WARNING_FLAGS, *OPTIMISATION_FLAGS, *flags, *(["-fPIC", "-shared"] if shared else []),
           "-o", str(output), *map(str, sources), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or proc.stderr.strip():
        raise DesignError(f"C build failed ({' '.join(cmd)}):\n{(proc.stderr or proc.stdout).strip()[:2000]}")
    return output


def read_manifest(folder: Path) -> dict:
    """The manifest of an export folder (:data:`MANIFEST`), checked to name its files."""
    path = Path(folder) / MANIFEST
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
        stem = manifest["stem"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DesignError(f"{folder}: not a C export of shaketable (no readable {MANIFEST}: {exc})") from None
    for name in (f"{stem}.h", f"{stem}.c"):
        if not (Path(folder) / name).is_file():
            raise DesignError(f"{folder}: the export's {name} is missing")
    return manifest


class NativeController:
    """An exported controller built and loaded (module docstring).

    Parameters
    ----------
    folder : Path
        The export's folder (:func:`shaketable.codegen.export_c`).
    compiler : list of str, optional
        The compiler command (default :func:`find_compiler`).
    """

    def __init__(self, folder: Path, compiler: list[str] | None = None) -> None:
        self.folder = Path(folder)
        self.manifest = read_manifest(self.folder)
        stem = self.manifest["stem"]
        build = Path(tempfile.mkdtemp(prefix="shaketable-c-"))
        library = compile_c([self.folder / f"{stem}.c"], build / f"lib{stem}.so", shared=True, compiler=compiler)
        self._lib = ctypes.CDLL(str(library))
        shutil.rmtree(build, ignore_errors=True)  # loaded: the file is no longer needed
        self.n_measurements = len(self.manifest["measurements"])
        self.n_references = len(self.manifest["references"])
        self.state = np.zeros(ctypes.c_size_t.in_dll(self._lib, "st_state_bytes").value, dtype=np.uint8)
        self.sample_time_s = ctypes.c_double.in_dll(self._lib, "st_sample_time_s").value
        ptr, real = ctypes.c_void_p, ctypes.c_double
        for name, res, args in (("st_reset", None, [ptr]), ("st_set_record_power", None, [ptr, real]),
                                ("st_command", real, [ptr, ptr, ptr]), ("st_valve_current", real, [ptr, real]),
                                ("st_step", real, [ptr, ptr, ptr]), ("st_feedforward_gain", real, [ptr])):
            fn = getattr(self._lib, name)
            fn.restype, fn.argtypes = res, args
        self._s = self.state.ctypes.data
        self.command_address = ctypes.cast(self._lib.st_command, ctypes.c_void_p).value
        self.reset()

    def reset(self, mean_square_m2: float | None = None) -> None:
        """``st_reset``, then ``st_set_record_power`` of the record's mean square displacement (m²) if given."""
        self._lib.st_reset(self._s)
        if mean_square_m2 is not None:
            self._lib.st_set_record_power(self._s, mean_square_m2)

    def check(self, controller) -> None:
        """Raise :class:`DesignError` unless ``controller`` (a DiscreteController) reads what this code reads."""
        mine = (tuple(self.manifest["references"]), tuple(self.manifest["measurements"]), self.sample_time_s)
        if mine != (controller.references, controller.measurements, controller.Ts_s):
            raise DesignError(f"{self.folder}: the C controller reads {len(mine[0])} references and "
                              f"{list(mine[1])} every {mine[2]:g} s; the design run reads {len(controller.references)}"
                              f" and {list(controller.measurements)} every {controller.Ts_s:g} s")

    def describe(self) -> str:
        """One line: which export, which precision."""
        return f"{self.folder} ({self.manifest['name']}, {self.manifest['precision']})"

    def step(self, y, r, *, split: bool = False):
        """One sample: the valve current (A), or ``(command, current)`` with ``split``."""
        y = np.ascontiguousarray(y, dtype=float)
        r = np.ascontiguousarray(r, dtype=float)
        if not split:
            return float(self._lib.st_step(self._s, y.ctypes.data, r.ctypes.data))
        command = self._lib.st_command(self._s, y.ctypes.data, r.ctypes.data)
        return float(command), float(self._lib.st_valve_current(self._s, command))

    def replay(self, inputs: np.ndarray, mean_square_m2: float | None = None) -> dict[str, np.ndarray]:
        """The code's outputs over a record of inputs ``[r, y]`` per sample (N × (p + q)), from :meth:`reset`.

        Returns ``command_a``, ``valve_current_a`` and ``feedforward_gain`` per sample.
        """
        inputs = np.asarray(inputs, dtype=float)
        p = self.n_references
        if inputs.ndim != 2 or inputs.shape[1] != p + self.n_measurements:
            raise DesignError(f"replay: inputs must be N x {p + self.n_measurements}, got {inputs.shape}")
        self.reset(mean_square_m2)
        r = np.ascontiguousarray(inputs[:, :p], dtype=float)
        y = np.ascontiguousarray(inputs[:, p:], dtype=float)
        out = {key: np.empty(inputs.shape[0]) for key in ("command_a", "valve_current_a", "feedforward_gain")}
        lib, s = self._lib, self._s
        yp, rp = y.ctypes.data, r.ctypes.data
        yb, rb = y.strides[0], r.strides[0]
        for k in range(inputs.shape[0]):
            command = lib.st_command(s, yp + k * yb, rp + k * rb)
            out["command_a"][k] = command
            out["valve_current_a"][k] = lib.st_valve_current(s, command)
            out["feedforward_gain"][k] = lib.st_feedforward_gain(s)
        return out

"""The numba configurations: the cache (an unwritable package folder and home fall back to a temporary folder, or to
no cache), the first run's compiling (said, and kept short) and the commands that load no numba."""

from __future__ import annotations

import ast
import importlib
import inspect
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import shaketable
from shaketable import _jit
from shaketable.motion import spectra

PROBE = ("import numba, shaketable._jit as j\n"
         "from shaketable.hydraulics import signed_sqrt\n"
         "print(signed_sqrt(4.0, 0.0), j._CACHE, numba.config.CACHE_DIR)\n")


def _unwritable_install(tmp_path: Path) -> dict[str, str]:
    """A copy of the package whose __pycache__ folders and home cache are files (unwritable, even for root)."""
    pkg = tmp_path / "site"
    shutil.copytree(Path(shaketable.__file__).parent, pkg / "shaketable",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for folder in [pkg / "shaketable", *(p for p in (pkg / "shaketable").rglob("*") if p.is_dir())]:
        (folder / "__pycache__").write_text("")
    home = tmp_path / "home"
    home.mkdir()
    (home / ".cache").write_text("")
    (tmp_path / "tmp").mkdir()
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(HOME=str(home), TMPDIR=str(tmp_path / "tmp"), PYTHONPATH=str(pkg), MPLCONFIGDIR=str(tmp_path),
               PYTHONDONTWRITEBYTECODE="1")
    return env


def _notices(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("shaketable: notice:")]


def test_unwritable_cache_falls_back_to_a_temporary_folder(tmp_path):
    env = _unwritable_install(tmp_path)
    run = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    value, cached, folder = run.stdout.split()
    assert float(value) == 2.0 and cached == "True"
    assert Path(folder).parent == tmp_path / "tmp" and any(Path(folder).iterdir())
    assert len(_notices(run.stderr)) == 1 and folder in _notices(run.stderr)[0]


def test_no_writable_cache_at_all_compiles_without_one(tmp_path):
    env = _unwritable_install(tmp_path)
    (tmp_path / "tmp" / f"shaketable-numba-{os.getuid()}").write_text("")  # the fallback is not a folder
    run = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split()[:2] == ["2.0", "False"]
    notices = _notices(run.stderr)
    assert len(notices) == 1 and "not cached" in notices[0]


def test_an_edited_compiled_module_clears_the_package_s_caches(tmp_path):
    """numba keys a cache on its function's own file: an edit of a file the closed loops inline (here
    plants/kernel.py) must still clear the cached code of the others (here hydraulics.signed_sqrt)."""
    pkg = tmp_path / "site"
    shutil.copytree(Path(shaketable.__file__).parent, pkg / "shaketable", ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"} | {"PYTHONPATH": str(pkg),
                                                                          "PYTHONDONTWRITEBYTECODE": "1"}

    def cached() -> dict[str, int]:
        run = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=tmp_path, capture_output=True, text=True)
        assert run.returncode == 0 and run.stdout.split()[:2] == ["2.0", "True"], run.stderr
        return {p.name: p.stat().st_mtime_ns for p in (pkg / "shaketable" / "__pycache__").glob("hydraulics.*.nb?")}

    first = cached()
    assert first and cached() == first  # loaded, not written again
    with open(pkg / "shaketable" / "plants" / "kernel.py", "a", encoding="utf-8") as f:
        f.write("# edited\n")
    again = cached()
    assert again.keys() == first.keys() and all(again[k] != first[k] for k in first)  # compiled afresh
    assert cached() == again


# A command run in a fresh process, then (on stderr) whether numba was loaded, the setting left in the
# environment, and whether a child process runs interpreted.
CLI = ("import os, subprocess, sys\nfrom shaketable.cli import main\nmain(sys.argv[1:], standalone_mode=False)\n"
       "child = subprocess.run([sys.executable, '-c', 'import shaketable._jit as j; print(j.INTERPRETED)'],\n"
       "                       capture_output=True, text=True, check=True).stdout.strip()\n"
       "print('numba' in sys.modules, os.environ.get('SHAKETABLE_INTERPRETED', '-'), child, file=sys.stderr)\n")


def _cli(args: list[str], **env: str) -> tuple[str, list[str]]:
    environ = {k: v for k, v in os.environ.items() if k != "SHAKETABLE_INTERPRETED"} | env
    run = subprocess.run([sys.executable, "-c", CLI, *args], env=environ, capture_output=True, text=True, check=True)
    return run.stdout, run.stderr.split()[-3:]


def test_params_and_linearize_load_no_numba_and_give_the_interpreted_output():
    """Their rest state and Jacobian run as plain Python (``_jit.plain``): compiled or interpreted, numba is not
    loaded and the output is the same; nothing is set for the children."""
    for args in (["params", "--json", "--g", "20"], ["linearize", "--json", "--model", "laminar", "--g", "10"]):
        compiled, state = _cli(args)
        assert state == ["False", "-", "False"]
        interpreted, state = _cli(args, SHAKETABLE_INTERPRETED="1")
        assert state == ["False", "1", "True"]
        assert interpreted == compiled


HELP = ("import contextlib, io, sys\nfrom shaketable.cli import COMMANDS, main\n"
        "for name in COMMANDS:\n"
        "    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "        main([name, '--help'], standalone_mode=False)\n"
        "print(len(COMMANDS), 'numba' in sys.modules)\n")


def test_no_command_s_help_loads_numba():
    """Issue 27: every ``--help`` within 0.5 s: the kernels are compiled on first use, so no command's module (all
    loaded in one process here) imports numba."""
    environ = {k: v for k, v in os.environ.items() if k != "SHAKETABLE_INTERPRETED"}
    run = subprocess.run([sys.executable, "-c", HELP], env=environ, capture_output=True, text=True, check=True)
    count, loaded = run.stdout.split()
    assert int(count) > 10 and loaded == "False"


@pytest.mark.skipif(_jit.INTERPRETED, reason="the kernels run interpreted: nothing is compiled")
def test_a_kernel_numba_has_not_cached_is_compiled_when_ready_and_said_so(capsys):
    """Issue 27: a first run says what it compiles (stderr) and compiles it before the caller's clock starts; a
    loaded kernel, or a plain Python one, says nothing."""
    if not hasattr(_sum_first._cache, "_cache_file"):
        pytest.skip("numba caches nothing here (no writable cache folder)")
    Path(_sum_first._cache._cache_file._index_path).unlink(missing_ok=True)  # as on a first run
    args = ((1.0, 2.0),)
    _jit.ready(_sum_first, args, "the test sum")
    assert "compiling the test sum once" in capsys.readouterr().err
    assert (_sum_first.typeof_pyval(args[0]),) in _sum_first.overloads  # compiled: a clock started now will not count it
    _jit.ready(_sum_first, args, "the test sum")
    _jit.ready(_sum_first.py_func, args, "the test sum")
    assert capsys.readouterr().err == ""


@_jit.jit
def _sum_first(args):
    return args[0] + args[1]


FIRST_RUN = ("import numpy as np\nfrom shaketable.motion import response_spectrum\n"
             "from shaketable.textformat import COMPILED_NUMBERS, format_rows\n"
             "format_rows(np.ones((COMPILED_NUMBERS, 1)), 9)\nresponse_spectrum(np.zeros(4), 1e-3, np.array([0.1]))\n")


@pytest.mark.skipif(_jit.INTERPRETED, reason="the kernels run interpreted: nothing is compiled")
def test_a_first_run_says_it_compiles_the_text_writer_and_the_response_spectrum(tmp_path):
    """Issue 27: every kernel a command compiles on a first run is said, not only the closed loop (the CSV writer of
    a simulate's histories and the scores' response spectrum compiled silently for seconds)."""
    env = os.environ | {"NUMBA_CACHE_DIR": str(tmp_path), "SHAKETABLE_INTERPRETED": "0"}
    run = subprocess.run([sys.executable, "-c", FIRST_RUN], env=env, capture_output=True, text=True, check=True)
    said = [line for line in run.stderr.splitlines() if "compiling" in line]
    assert len(said) == 2 and "the text writer" in said[0] and "the response spectrum" in said[1], run.stderr


def _kernels() -> list:
    """Every function of the package numba compiles (its plain Python version)."""
    modules = [importlib.import_module(f"shaketable.{name}") for name in (
        "hydraulics", "textformat", "capacity", "plants.base", "plants.kernel", "plants.rigid", "plants.laminar",
        "plants.linear", "plants.exponential")]
    found = [value for module in modules for value in vars(module).values()
             if isinstance(value, _jit._Lazy) and value.py_func.__module__ == module.__name__]
    return [*found, spectra._compiled_peak_responses()]


#: The functions numba inlines itself (:mod:`shaketable._jit`): those given a compiled function, and those whose
#: inlining by LLVM measured slower.
IR_INLINED = {"closed_loop_template", "rk4_friction_step", "rk4_subcycled_spool_step", "etd_friction_step",
              "etd_subcycled_spool_step", "valve_flow", "spool_rows", "valve_and_oil", "valve_and_oil_jacobian",
              "table_outputs", "freeze_spool", "spool_subcycle", "signed_sqrt", "load_flow", "_put"}


@pytest.mark.skipif(_jit.INTERPRETED, reason="the kernels run interpreted: nothing is compiled")
def test_numba_inlines_only_what_llvm_cannot_inline_as_fast():
    """Issue 27: numba's inlining types and lowers a function again at each call site: the friction laws at theirs
    in the spool's sub-cycling and the ETDRK4 stages made half of the closed loops' 13-16 s of compiling. They are
    compiled once and inlined by LLVM (``forceinline``), numba's own inlining left to :data:`IR_INLINED`."""
    kernels = _kernels()
    assert {k.__name__ for k in kernels if k._options.get("inline") == "always"} == IR_INLINED
    llvm = {k.__name__ for k in kernels if k._options.get("forceinline")}
    assert {"friction_velocity_step", "friction_level", "_stage", "_combine"} <= llvm


def _copies_by_slice(fn) -> list[str]:
    """The assignments of ``fn`` that copy arrays by slice (``a[i:j] = b``, ``a[k, :] = b``): not a constant."""
    def sliced(node) -> bool:
        parts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        return any(isinstance(p, ast.Slice) for p in parts)

    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    return [ast.unparse(n) for n in ast.walk(tree) if isinstance(n, ast.Assign) and not isinstance(n.value, ast.Constant)
            and any(isinstance(t, ast.Subscript) and sliced(t) for t in n.targets)]


@pytest.mark.skipif(_jit.INTERPRETED, reason="the kernels run interpreted: nothing is compiled")
def test_no_kernel_copies_an_array_by_slice():
    """Issue 27: numba compiles the shape check of an array copied into a slice with its error message (the shapes
    formatted as text: 2.2 s of a first run's compiling, whatever the kernel); the kernels copy element by element."""
    assert {k.__name__: _copies_by_slice(k.py_func) for k in _kernels() if _copies_by_slice(k.py_func)} == {}



@pytest.mark.skipif(_jit.INTERPRETED, reason="the kernels run interpreted: nothing is compiled")
def test_a_compiled_function_has_a_python_wrapper_and_no_c_wrapper():
    """Issue 27: numba's C-callable wrapper of a function, which nothing of the package calls, is not compiled (its
    lowering and optimizing were 0.2-0.3 s of a closed loop's first compiling); the Python wrapper is, and runs."""
    if hasattr(_twice._cache, "_cache_file"):  # compiled here, not loaded from numba's cache (which keeps no LLVM IR)
        Path(_twice._cache._cache_file._index_path).unlink(missing_ok=True)
    assert _twice(1.5) == 3.0
    for compiled in _twice.overloads.values():
        code = compiled.library.get_llvm_str()
        assert compiled.fndesc.llvm_cpython_wrapper_name in code
        assert compiled.fndesc.llvm_cfunc_wrapper_name not in code


@_jit.jit
def _twice(x):
    return 2.0 * x


#: In a fresh process: numba set up by load_numba, and whether a forked child finds it so.
LOADED = ("import os, sys\nfrom shaketable import _jit\n_jit.load_numba()\n"
          "def ready():\n    if 'numba' not in sys.modules:\n        return False\n"
          "    from numba.core.registry import cpu_target\n"
          "    return '_toplevel_target_context' in vars(cpu_target)\n"
          "pid = os.fork()\nif pid == 0:\n    os._exit(0 if ready() else 1)\n"
          "print(ready(), os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) == 0)\n")


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork here")
@pytest.mark.parametrize("interpreted", ["0", "1"])
def test_load_numba_sets_up_numba_once_for_the_workers_a_process_forks(interpreted):
    """Issue 27: the study sets numba up before forking its workers (each was 0.3-0.5 s of doing it again); nothing
    when the kernels run interpreted."""
    run = subprocess.run([sys.executable, "-c", LOADED], capture_output=True, text=True, check=True,
                         env=os.environ | {"SHAKETABLE_INTERPRETED": interpreted})
    assert run.stdout.split() == ([str(interpreted == "0")] * 2), run.stderr

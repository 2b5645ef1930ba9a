"""The numba cache: an unwritable package folder and home fall back to a temporary folder, or to no cache."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import shaketable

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


def test_params_and_linearize_run_interpreted_with_the_compiled_output():
    for args in (["params", "--json", "--g", "20"], ["linearize", "--json", "--model", "laminar", "--g", "10"]):
        interpreted, state = _cli(args)
        assert state == ["False", "-", "False"]  # no numba here; nothing left for the children
        compiled, state = _cli(args, SHAKETABLE_INTERPRETED="0")
        assert state == ["True", "0", "False"]
        assert interpreted == compiled


HELP = ("import contextlib, io, sys\nfrom shaketable.cli import COMMANDS, main\n"
        "for name in COMMANDS:\n"
        "    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "        main([name, '--help'], standalone_mode=False)\n"
        "print(len(COMMANDS), 'numba' in sys.modules)\n")


def test_no_command_s_help_loads_numba():
    """Issue 27: every ``--help`` within 0.5 s: the kernels are compiled on first use, so no command's module (all
    loaded in one process here, compiled: ``params`` and ``linearize`` would otherwise load the kernels
    interpreted) imports numba."""
    environ = os.environ | {"SHAKETABLE_INTERPRETED": "0"}
    run = subprocess.run([sys.executable, "-c", HELP], env=environ, capture_output=True, text=True, check=True)
    count, loaded = run.stdout.split()
    assert int(count) > 10 and loaded == "False"

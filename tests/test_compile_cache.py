"""The compiled-kernel cache (stewart_uq._compile_cache): valid after a reinstall, invalid after any kernel edit.

The slow test copies the package twice to new folders (what a reinstall or a new environment does: new paths,
new time stamps) and counts numba's cache hits and misses of one small driver in fresh processes: the second copy
loads what the first compiled (also from the build-time folder ``_precompiled`` alone, with an empty user cache),
and a copy whose ``_lanes.py`` differs by one comment line compiles again.
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from stewart_uq import _compile_cache as CC
from stewart_uq import _drivers as D
from stewart_uq import _linalg as LA

PKG = Path(CC.__file__).resolve().parent


def _module_level_package_imports(path: Path) -> set[str]:
    """Package modules a file imports at module level (``from .x import y``, ``from . import x``)."""
    found: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            found |= {node.module.split(".")[0]} if node.module else {a.name for a in node.names}
    return found


def test_kernel_sources_cover_the_compiled_modules_and_their_imports() -> None:
    compiled = {p.stem for p in PKG.glob("*.py") if "njit" in p.read_text() or "Driver(" in p.read_text()}
    assert {"_linalg", "_kernels", "_drivers", "_closedloop", "warmup"} <= compiled  # modules with compiled functions
    needed = set(compiled)
    for name in compiled:
        needed |= _module_level_package_imports(PKG / f"{name}.py")
    listed = {Path(n).stem for n in CC.KERNEL_SOURCES}
    assert needed - listed == set(), f"compiled code is built from {needed - listed}, not in KERNEL_SOURCES"
    assert all((PKG / n).is_file() for n in CC.KERNEL_SOURCES)


def test_stamp_is_the_content_of_the_kernel_sources(tmp_path) -> None:  # type: ignore[no-untyped-def]
    for name in CC.KERNEL_SOURCES:
        shutil.copy(PKG / name, tmp_path / name)  # new path and time stamps, same contents
    assert CC.stamp_of(tmp_path) == CC.stamp()
    with open(tmp_path / "_lanes.py", "a") as f:
        f.write("# an edit\n")
    assert CC.stamp_of(tmp_path) != CC.stamp()
    (tmp_path / "geometry.py").unlink()
    assert CC.stamp_of(tmp_path) is None  # unreadable source: numba's own locators


def test_stamp_names_the_simd_width() -> None:
    # kernels compiled for blocks of one width, loaded by a process of another, read and write their buffers
    # with the wrong stride (a crash seen in CI after a STEWART_UQ_LANES=2 run shared the user's cache folder):
    # the width is part of the stamp, the default's spelt out or not
    import os
    import subprocess
    import sys

    code = "from stewart_uq import _compile_cache as CC; print(CC.stamp())"
    stamps = {}
    for env in ("", "8", "4"):
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "STEWART_UQ_LANES": env})
        stamps[env] = r.stdout.split()[-1]
    assert stamps[""] == stamps["8"] == CC.stamp()
    assert stamps["4"] != stamps["8"]


def test_the_package_kernels_use_the_content_stamped_folder() -> None:
    folder = CC.cache_dir()
    assert folder is not None and CC.stamp() is not None
    assert folder.name.endswith(CC.stamp()[:16])  # type: ignore[index]
    for disp in (D.leg_lengths.jit, LA._lu_factor6):
        assert Path(disp._cache.cache_path) == folder
        assert disp._cache._cache_file._source_stamp == CC.stamp()


def test_fill_copies_only_a_build_cache_of_the_same_stamp(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    built = tmp_path / "_precompiled"
    built.mkdir()
    (built / "f-1.py311.nbi").write_bytes(b"index")
    (built / "f-1.py311.1.nbc").write_bytes(b"data")
    monkeypatch.setattr(CC, "PRECOMPILED", built)
    (built / "STAMP").write_text("0" * 64 + "\n")  # built from other sources
    other = tmp_path / "other"
    other.mkdir()
    CC._fill_from_build(other, CC.stamp())  # type: ignore[arg-type]
    assert sorted(p.name for p in other.iterdir()) == [".filled"]
    (built / "STAMP").write_text(f"{CC.stamp()}\n")
    same = tmp_path / "same"
    same.mkdir()
    CC._fill_from_build(same, CC.stamp())  # type: ignore[arg-type]
    assert sorted(p.name for p in same.iterdir()) == [".filled", "f-1.py311.1.nbc", "f-1.py311.nbi"]
    assert (same / "f-1.py311.1.nbc").read_bytes() == b"data"


_RUN = r"""
import json, sys
import numpy as np
from stewart_uq import _compile_cache, _drivers
from stewart_uq.kinematics import home_pose, leg_lengths
from stewart_uq.params import RobotParameters
robot = RobotParameters.paper()
p, R = home_pose(robot)
leg_lengths(robot, p, R)
d = _drivers.leg_lengths.jit
if len(sys.argv) > 1:
    _compile_cache.export(sys.argv[1])
print(json.dumps({"hits": len(d.stats.cache_hits), "misses": len(d.stats.cache_misses),
                  "folder": str(_compile_cache.cache_dir())}))
"""


def _copy_package(dest: Path) -> Path:
    shutil.copytree(PKG, dest / "stewart_uq", ignore=shutil.ignore_patterns("__pycache__", "_precompiled"))
    return dest


def _run(site: Path, env: dict[str, str], *args: str) -> dict[str, object]:
    out = subprocess.run([sys.executable, "-c", _RUN, *args], env={**env, "PYTHONPATH": str(site)},
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    res: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    assert str(res["folder"]).startswith(str(env.get("NUMBA_CACHE_DIR") or env["XDG_CACHE_HOME"]))
    return res


@pytest.mark.slow
def test_cache_survives_a_reinstall_and_is_invalidated_by_a_kernel_edit(tmp_path) -> None:  # type: ignore[no-untyped-def]
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env_dir = {**env, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    first = _copy_package(tmp_path / "site1")
    r = _run(first, env_dir)
    assert (r["hits"], r["misses"]) == (0, 1)  # an empty cache: compiled
    second = _copy_package(tmp_path / "site2")  # "reinstalled": another path, new time stamps
    r = _run(second, env_dir)
    assert (r["hits"], r["misses"]) == (1, 0)  # loaded what the first copy compiled

    # the user's cache folder (no NUMBA_CACHE_DIR), and the build-time folder of an install
    env_user = {**env, "XDG_CACHE_HOME": str(tmp_path / "xdg1")}
    built = _copy_package(tmp_path / "site3")
    r = _run(first, env_user, str(built / "stewart_uq" / "_precompiled"))
    assert r["misses"] == 1  # an empty user cache
    env_new_user = {**env, "XDG_CACHE_HOME": str(tmp_path / "xdg2")}
    r = _run(built, env_new_user)
    assert (r["hits"], r["misses"]) == (1, 0)  # filled from _precompiled: nothing compiled

    edited = _copy_package(tmp_path / "site4")
    with open(edited / "stewart_uq" / "_lanes.py", "a") as f:
        f.write("# an edit of the lane primitives only\n")
    r = _run(edited, env_dir)
    assert (r["hits"], r["misses"]) == (0, 1)  # compiled again: its callers' code was built from _lanes.py

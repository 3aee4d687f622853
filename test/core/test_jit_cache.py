"""Stale numba caches are dropped when a source of the package is newer than them."""
import os
import time

from msfi_core.jit import drop_stale_caches


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    for name in ("a.py", "b.py"):
        (pkg / name).write_text("x = 1\n")
    old = time.time() - 100
    for name in ("a.py", "b.py"):
        os.utime(pkg / name, (old, old))
    for name in ("a.f-1.py311.nbi", "a.f-1.py311.1.nbc", "b.g-3.py311.nbi", "b.g-3.py311.1.nbc"):
        (pkg / "__pycache__" / name).write_bytes(b"0")
    (pkg / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"0")
    return pkg


def test_fresh_caches_are_kept(tmp_path):
    pkg = _package(tmp_path)
    assert drop_stale_caches(pkg) is False
    assert len(list((pkg / "__pycache__").iterdir())) == 5


def test_an_edited_dependency_drops_every_numba_cache_of_the_package(tmp_path):
    pkg = _package(tmp_path)
    (pkg / "b.py").write_text("x = 2\n")             # newer than a's caches: a may have inlined b
    assert drop_stale_caches(pkg) is True
    left = sorted(p.name for p in (pkg / "__pycache__").iterdir())
    assert left == ["a.cpython-311.pyc"]


def test_no_cache_directory_is_not_an_error(tmp_path):
    (tmp_path / "m.py").write_text("")
    assert drop_stale_caches(tmp_path) is False


def test_an_edit_in_one_subpackage_drops_the_caches_of_the_others(tmp_path):
    pkg = _package(tmp_path)
    sub = pkg / "astro"
    (sub / "__pycache__").mkdir(parents=True)
    (sub / "__pycache__" / "k.f-2.py311.nbi").write_bytes(b"0")
    (sub / "k.py").write_text("y = 1\n")                # newer than pkg's and astro's caches
    assert drop_stale_caches(pkg) is True
    assert not list(pkg.rglob("*.nbi")) and not list(pkg.rglob("*.nbc"))

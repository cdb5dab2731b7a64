"""The numba cache guard: a change to any kernel source drops every cached kernel, once."""

from pathlib import Path

from pantilt_mj.kernel_cache import STAMP, ensure_fresh, kernel_modules

KERNELS = ("sim/loop.py", "sim/engine.py", "control/hybrid.py")


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    for rel in KERNELS:
        f = pkg / rel
        (f.parent / "__pycache__").mkdir(parents=True, exist_ok=True)
        f.write_text(f"# {rel}\n@numba.njit(cache=True)\ndef k(): pass\n")
    (pkg / "sim" / "metrics.py").write_text("# no kernel here\n")
    return pkg


def _cached(pkg):
    for rel in KERNELS:
        d = (pkg / rel).parent / "__pycache__"
        stem = Path(rel).stem
        (d / f"{stem}._tick-67.py311.nbi").write_bytes(b"index")
        (d / f"{stem}._tick-67.py311.1.nbc").write_bytes(b"code")
    (pkg / "sim" / "__pycache__" / "metrics.cpython-311.pyc").write_bytes(b"pyc")


def _nb(pkg):
    return sorted(p.name for p in pkg.rglob("*.nb*"))


def test_the_kernel_list_is_derived_from_the_sources(tmp_path):
    pkg = _package(tmp_path)
    assert [p.as_posix() for p in kernel_modules(pkg)] == sorted(KERNELS)
    real = {p.as_posix() for p in kernel_modules(Path(__import__("pantilt_mj").__file__).parent)}
    assert {"sim/tick.py", "sim/engine.py", "control/hybrid.py", "sensing/observer.py"} <= real
    assert "sim/loop.py" not in real and "kernel_cache.py" not in real  # no kernel there


def test_a_changed_kernel_source_drops_the_cached_kernels_and_only_those(tmp_path):
    pkg = _package(tmp_path)
    assert ensure_fresh(pkg) is True  # no stamp yet
    _cached(pkg)
    assert ensure_fresh(pkg) is False  # nothing changed: the cache stays
    assert len(_nb(pkg)) == 6
    (pkg / "control" / "hybrid.py").write_text("# hybrid, edited\n@numba.njit(cache=True)\ndef k(): pass\n")
    assert ensure_fresh(pkg) is True
    assert _nb(pkg) == []
    assert (pkg / "sim" / "__pycache__" / "metrics.cpython-311.pyc").exists()
    assert (pkg / "__pycache__" / STAMP).exists()
    assert ensure_fresh(pkg) is False

"""The numba cache is dropped when a compiled source changes, including one whose functions are only inlined."""

from __future__ import annotations

from damadics_bench._jit import DIGEST_NAME, drop_stale_cache


def _tree(root):
    (root / "_jit.py").write_text("# options\n")
    for sub, name in (("physics", "valve.py"), ("simulate", "kernel.py"), ("effects", "physics.py"),
                      ("faults", "profile.py")):
        (root / sub).mkdir()
        (root / sub / name).write_text(f"# {name}\n")
    (root / "cli.py").write_text("# not compiled\n")


def _cache(root):
    files = [root / "simulate" / "__pycache__" / "kernel.advance-1.py311.nbi",
             root / "simulate" / "__pycache__" / "kernel.advance-1.py311.1.nbc",
             root / "physics" / "__pycache__" / "valve.plug_force-9.py311.nbi"]
    for f in files:
        f.parent.mkdir(exist_ok=True)
        f.write_bytes(b"cached")
    return files


def test_cache_is_dropped_only_when_a_compiled_source_changes(tmp_path):
    _tree(tmp_path)
    files = _cache(tmp_path)
    assert drop_stale_cache(tmp_path)  # no digest yet: the cache may predate any source
    assert not any(f.exists() for f in files) and (tmp_path / "__pycache__" / DIGEST_NAME).exists()

    files = _cache(tmp_path)
    assert not drop_stale_cache(tmp_path)
    assert all(f.exists() for f in files)

    (tmp_path / "cli.py").write_text("# edited, but nothing in it is compiled\n")
    assert not drop_stale_cache(tmp_path)
    assert all(f.exists() for f in files)

    # an edit of a file whose functions the kernel only inlines: numba itself would keep the old kernel
    (tmp_path / "physics" / "valve.py").write_text("# valve.py, edited\n")
    assert drop_stale_cache(tmp_path)
    assert not any(f.exists() for f in files)
    assert (tmp_path / "physics" / "valve.py").exists() and (tmp_path / "simulate" / "kernel.py").exists()

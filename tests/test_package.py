"""The package itself: its Numba cache folders."""

import os
import time

from shadelab import prune_stale_caches


def test_stale_numba_cache_folders_of_other_versions_are_pruned(tmp_path):
    old, recent, current, other = (tmp_path / n for n in ("numba-old", "numba-recent", "numba-now", "notes"))
    for folder in (old, recent, current, other):
        folder.mkdir()
        (folder / "index.nbi").write_bytes(b"x")
    long_ago = time.time() - 40 * 86400
    for folder in (old, current, other):
        os.utime(folder, (long_ago, long_ago))
    removed = prune_stale_caches(tmp_path, current, max_age_days=30)
    assert removed == [old] and not old.exists()
    assert recent.exists() and other.exists()
    assert current.exists() and current.stat().st_mtime > time.time() - 60  # marked as used now

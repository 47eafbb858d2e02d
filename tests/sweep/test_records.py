"""What a record writer killed mid-write leaves behind is removed by the next write of that record only."""

from __future__ import annotations

import tempfile
from pathlib import Path

from safeil.sweep.records import STAGING_SUFFIX, remove_stale_staging


def test_stale_staging_of_a_record_is_removed_and_its_neighbours_kept(tmp_path: Path) -> None:
    target = tmp_path / "d1"
    (target / "x").mkdir(parents=True)  # an older, complete record: replaced whole by the write, not here
    stale = [Path(tempfile.mkdtemp(prefix=".d1.", suffix=STAGING_SUFFIX, dir=tmp_path)) for _ in range(2)]
    (stale[0] / ".job.json.abc.tmp").write_bytes(b"")
    retired = tmp_path / ".d1.retired"
    retired.mkdir()
    neighbours = [
        Path(tempfile.mkdtemp(prefix=".d1-s1.", suffix=STAGING_SUFFIX, dir=tmp_path)),  # another job's
        Path(tempfile.mkdtemp(prefix=".d1.5.", suffix=STAGING_SUFFIX, dir=tmp_path)),  # job "d1.5"'s
        tmp_path / "d1-s1",
    ]
    neighbours[-1].mkdir()

    removed = remove_stale_staging(target)

    assert sorted(removed) == sorted([*stale, retired])
    assert not any(path.exists() for path in [*stale, retired])
    assert all(path.is_dir() for path in [target, *neighbours])
    assert remove_stale_staging(tmp_path / "absent" / "d1") == []

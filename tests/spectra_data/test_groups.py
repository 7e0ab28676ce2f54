"""Groups: set operations match Python set semantics on file identities; group files round-trip exactly
and refuse missing files; groups from subfolders; the group_file dataset."""

import itertools
import os

import numpy as np
import pytest

from sensorbot.registry import DATASET, build
from sensorbot.spectra.groups import (
    Group,
    GroupFileError,
    difference,
    groups_from_labels,
    intersection,
    load_groups,
    save_groups,
    union,
)


@pytest.fixture
def spectra_dir(tmp_path):
    root = tmp_path / "spectra"
    for sub, n in {"healthy": 4, "tumour": 3, "tumour/grade2": 2}.items():
        (root / sub).mkdir(parents=True, exist_ok=True)
        for i in range(n):
            offset = len(sub) + i
            (root / sub / f"{sub.replace('/', '_')}_{i}.txt").write_text(
                "\n".join(f"{w}\t{w * 0.01 + offset}" for w in range(400, 1801, 100)) + "\n"
            )
    return root


def all_files(root):
    return sorted(str(p) for p in root.rglob("*.txt"))


def test_set_operations_match_python_sets(spectra_dir):
    files = all_files(spectra_dir)
    rng = np.random.default_rng(0)
    for _ in range(20):
        a_files = list(rng.choice(files, rng.integers(0, len(files)), replace=False))
        b_files = list(rng.choice(files, rng.integers(0, len(files)), replace=False))
        a, b = Group("a", a_files), Group("b", b_files)
        for op, expected in (
            (union, set(a_files) | set(b_files)),
            (intersection, set(a_files) & set(b_files)),
            (difference, set(a_files) - set(b_files)),
        ):
            pending = op(a, b)
            assert set(pending.files) == {os.path.abspath(f) for f in expected}
            assert pending.preview()["count"] == len(expected)
            assert sorted(pending.preview()["names"]) == sorted(os.path.basename(f) for f in expected)
            committed = pending.commit()
            assert committed.identities == set(pending.files)
    a = Group("a", files[:3])
    assert union(a, Group("b", files[2:5])).files == [os.path.abspath(f) for f in files[:5]]  # order kept


def test_preview_does_not_change_operands(spectra_dir):
    files = all_files(spectra_dir)
    a, b = Group("a", files[:4], notes="first"), Group("b", files[2:6])
    pending = difference(a, b, name="a_only", notes="a without b")
    assert pending.preview() == {
        "operation": "difference",
        "operands": ["a", "b"],
        "name": "a_only",
        "count": 2,
        "names": [os.path.basename(f) for f in files[:2]],
    }
    assert len(a) == 4 and len(b) == 4
    assert pending.commit().notes == "a without b"


def test_group_file_round_trip_restores_exactly(spectra_dir, tmp_path):
    files = all_files(spectra_dir)
    groups = [
        Group("healthy", files[:4], notes="controls, 785 nm", range=(400, 1800)),
        Group("mixed", files[3:7], notes="", range=None),
        Group("outside", [files[-1]], notes="ünïcode ✓"),
    ]
    path = save_groups(groups, tmp_path / "groups" / "study.yaml")
    text = path.read_text()
    assert "../spectra/" in text and str(tmp_path) not in text  # stored relative to the group file
    restored = load_groups(path)
    assert restored == groups
    save_groups(restored, tmp_path / "groups" / "again.yaml")
    assert (tmp_path / "groups" / "again.yaml").read_text() == text


def test_a_save_that_fails_midway_leaves_the_previous_group_file_whole(spectra_dir, tmp_path, monkeypatch):
    """``save_to`` is often the file the run read: a killed or failing write must not truncate it."""
    files = all_files(spectra_dir)
    path = save_groups([Group("healthy", files[:4])], tmp_path / "study.yaml")
    before = path.read_bytes()

    def full_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(OSError, match="No space left"):
        save_groups([Group("healthy", files[:4]), Group("more", files[4:])], path)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["spectra", "study.yaml"]


def test_group_file_pointing_at_missing_files_is_an_error(spectra_dir, tmp_path):
    files = all_files(spectra_dir)
    path = save_groups([Group("ok", files[:2]), Group("broken", files[2:4])], tmp_path / "g.yaml")
    os.remove(files[3])
    with pytest.raises(
        GroupFileError,
        match=r"g\.yaml, groups\[1\] \('broken'\): 1 file\(s\) do not exist: .*" + os.path.basename(files[3]),
    ):
        load_groups(path)
    assert len(load_groups(path, check_files=False)) == 2
    (tmp_path / "bad.yaml").write_text("groups: [{notes: x}]\n")
    with pytest.raises(GroupFileError, match="bad.yaml"):
        load_groups(tmp_path / "bad.yaml")


def test_groups_from_subfolders_and_group_loading(spectra_dir):
    data = build(DATASET, {"name": "files", "paths": [str(spectra_dir)], "pattern": "*.txt"}).load()
    groups = {g.name: g for g in groups_from_labels(data)}
    assert {k: len(g) for k, g in groups.items()} == {"healthy": 4, "tumour": 3, "tumour/grade2": 2}
    loaded = Group("h", groups["healthy"].files, range=(500, 1500)).load()
    assert loaded.wavenumbers[0] == 500 and loaded.wavenumbers[-1] == 1500 and len(loaded) == 4
    binned = Group("h", groups["healthy"].files, range=(500, 1500)).load(resample={"step": 200, "mode": "bin"})
    np.testing.assert_array_equal(binned.wavenumbers, [500, 700, 900, 1100, 1300, 1500])


def test_group_file_dataset(spectra_dir, tmp_path):
    files = all_files(spectra_dir)
    path = save_groups([Group("first", files[:3]), Group("second", files[5:8])], tmp_path / "g.yaml")
    data = build(DATASET, {"name": "group_file", "path": str(path)}).load()
    assert data.labels.tolist() == ["first"] * 3 + ["second"] * 3
    only = build(DATASET, {"name": "group_file", "path": str(path), "groups": ["second"]}).load()
    assert len(only) == 3


def test_all_pairs_of_ops_are_consistent(spectra_dir):
    files = all_files(spectra_dir)
    a, b = Group("a", files[:5]), Group("b", files[3:])
    for x, y in itertools.permutations([a, b]):
        u, i, d = union(x, y).commit(), intersection(x, y).commit(), difference(x, y).commit()
        assert len(u) == len(i) + len(d) + len(difference(y, x).commit())


def test_missing_group_file_is_reported_at_load(tmp_path):
    dataset = build(DATASET, {"name": "group_file", "path": str(tmp_path / "none.yaml")})
    with pytest.raises(GroupFileError, match=r"dataset.path: group file .*none\.yaml.* does not exist"):
        dataset.load()

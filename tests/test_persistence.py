"""Saved maps: real round trips (bit for bit), atomic saves, and every broken-file case."""

from __future__ import annotations

import io
import json
import os
import pickle
import zipfile

import numpy as np
import pytest

from vmc import Config, Learner, Schedules, positioning_error, robot_path
from vmc.io.maps import (FORMAT_VERSION, MapFileError, list_maps, live_state, load_learner, map_bytes, map_networks,
                             safe_map_path, save_learner, set_live_state)
from vmc.beyond.relearn import RelearnConfig
from vmc.world.sensors import SensorModel

SMALL = Config(lattice_shape=(4, 5, 3), seeds=(3,))


@pytest.fixture(scope="module")
def trained():
    learner = Learner(SMALL)
    learner.step(400)
    return learner


@pytest.fixture(scope="module")
def saved(trained, tmp_path_factory):
    return save_learner(trained, tmp_path_factory.mktemp("maps") / "trained")


def _members(path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as z:
        return {name: z.read(name) for name in z.namelist()}


def _write(path, members: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)


def _npy(array) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def _header(members) -> dict:
    return json.loads(str(np.load(io.BytesIO(members["header.npy"]))))


def _assert_same_state(a: Learner, b: Learner) -> None:
    for name in ("w", "theta", "A", "metric", "guard_count", "unseen_count", "diverged_at"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.t == b.t and a.extended == b.extended and a.config == b.config


# --- round trips ---------------------------------------------------------------------------------


def test_round_trip_is_bit_for_bit_and_keeps_learning_identically(tmp_path):
    original = Learner(SMALL.with_seeds((3, 4)))
    original.step(300)
    path = save_learner(original, tmp_path / "m")
    assert path.name == "m.npz" and path.is_file()
    loaded = load_learner(path)
    _assert_same_state(original, loaded)
    target = [0.3, 0.1, 0.1]
    for a, b in zip(original.reach(target).values(), loaded.reach(target).values()):
        assert np.array_equal(a, b)
    # The random streams came along: the same evaluation targets, the same next 200 steps.
    assert np.array_equal(positioning_error(original, 200), positioning_error(loaded, 200))
    original.step(200)
    loaded.step(200)
    _assert_same_state(original, loaded)


def test_the_arm_extension_is_saved(tmp_path, trained):
    learner = load_learner(save_learner(trained, tmp_path / "a"))
    learner.extend_last_segment()
    learner.step(20)
    again = load_learner(save_learner(learner, tmp_path / "b"))
    assert again.extended and again.world.arm.extension == pytest.approx(SMALL.extension)
    assert np.array_equal(again.world.arm.tip, learner.world.arm.tip)
    _assert_same_state(learner, again)
    again.restore_segment()  # restoring gives back the file's arm
    assert np.array_equal(again.world.arm.tip, trained.world.base_arm.tip)


def test_a_map_loads_without_its_urdf_file(tmp_path):
    urdf = tmp_path / "mine.urdf"
    urdf.write_text(robot_path("arm3").read_text())
    learner = Learner(SMALL.replace(arm=str(urdf)))
    learner.step(50)
    path = save_learner(learner, tmp_path / "mine")
    urdf.unlink()
    loaded = load_learner(path)
    _assert_same_state(learner, loaded)
    assert loaded.world.arm.joint_names == learner.world.arm.joint_names


# --- atomic saving -------------------------------------------------------------------------------


def test_a_crash_mid_save_leaves_the_old_file_and_no_litter(tmp_path, trained, monkeypatch):
    path = save_learner(trained, tmp_path / "keep")
    before = path.read_bytes()
    other = Learner(SMALL.with_seeds((9,)))

    def crash(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(MapFileError, match="cannot save map .*No space left on device"):
        save_learner(other, path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.npz"]
    _assert_same_state(trained, load_learner(path))


def test_an_interrupted_write_leaves_the_old_file(tmp_path, trained, monkeypatch):
    path = save_learner(trained, tmp_path / "keep")
    before = path.read_bytes()
    real_fsync = os.fsync

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_learner(trained, path)
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.npz"]


def test_a_diverged_learner_is_not_saved_over_a_good_map(tmp_path, trained):
    path = save_learner(trained, tmp_path / "good")
    before = path.read_bytes()
    broken = Learner(SMALL)
    broken.A[0, :] = np.nan  # the next step's A* is NaN: divergence
    broken.step(3)
    assert broken.diverged_at.tolist() == [0]
    with pytest.raises(MapFileError, match=r"not saving: learning diverged \(seed 3 at step 0\)"):
        save_learner(broken, path)
    assert path.read_bytes() == before


def test_saving_into_a_missing_folder_says_so(tmp_path, trained):
    with pytest.raises(MapFileError, match="does not exist"):
        save_learner(trained, tmp_path / "nope" / "m.npz")


# --- broken files --------------------------------------------------------------------------------


def _load_error(path) -> str:
    with pytest.raises(MapFileError) as info:
        load_learner(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


def test_missing_file(tmp_path):
    assert "not found" in _load_error(tmp_path / "nothing.npz")


@pytest.mark.parametrize("keep", [0, 10, 100, 0.5, -22])
def test_truncated_files_are_refused(tmp_path, saved, keep):
    data = saved.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[:int(len(data) * keep)] if isinstance(keep, float) else data[:keep])
    message = _load_error(cut)
    assert ("is empty" if keep == 0 else "is truncated or corrupted (File is not a zip file)") in message


def test_flipped_bytes_in_the_arrays_are_caught(tmp_path, saved):
    data = bytearray(saved.read_bytes())
    with zipfile.ZipFile(saved) as z:
        info = z.getinfo("state/A.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 200  # inside A's numbers
    for i, offset in enumerate((start, start + 1000, start + 5000)):
        broken = bytearray(data)
        broken[offset] ^= 0x5A
        path = tmp_path / f"flip{i}.npz"
        path.write_bytes(bytes(broken))
        assert "truncated or corrupted" in _load_error(path)


def test_flipped_bytes_anywhere_never_give_a_different_learner(tmp_path, saved, trained):
    data = saved.read_bytes()
    for offset in np.linspace(0, len(data) - 1, 23).astype(int):
        broken = bytearray(data)
        broken[offset] ^= 0xFF
        path = tmp_path / "flip.npz"
        path.write_bytes(bytes(broken))
        try:
            learner = load_learner(path)
        except MapFileError as exc:
            assert "\n" not in str(exc)
        else:  # a byte the format does not use (e.g. a zip timestamp): the map must be intact
            _assert_same_state(trained, learner)


def test_foreign_files_are_refused(tmp_path):
    text = tmp_path / "notes.npz"
    text.write_text("hello")
    assert "not a vmc map (not an .npz archive)" in _load_error(text)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.arange(3))
    assert "not a vmc map (an .npz file without a vmc header)" in _load_error(other)
    plain_zip = tmp_path / "plain.npz"
    _write(plain_zip, {"readme.txt": b"hi"})
    assert "without a vmc header" in _load_error(plain_zip)
    fake = tmp_path / "fake.npz"
    np.savez(fake, header=np.array(json.dumps({"format": "something-else", "version": 1})))
    assert "not a vmc map (header format 'something-else')" in _load_error(fake)


def test_a_map_written_before_the_modules_moved_into_subpackages_loads(tmp_path):
    """Maps name their configuration's types by module; those of the flat layout (vmc.config,
    vmc.sensors, vmc.relearn, ...) are found where the types are now."""
    sensor = SensorModel(pixels=512, mode="centroid", noise_std=0.3)
    learner = Learner(Config(lattice_shape=(4, 5, 3), seeds=(1,), sensors=(sensor, sensor), relearn=RelearnConfig()))
    learner.step(60)
    members = _members(save_learner(learner, tmp_path / "new"))
    text = str(np.load(io.BytesIO(members["header.npy"])))
    old = text
    for new_name, old_name in [("vmc.model.config:", "vmc.config:"), ("vmc.world.workspace:", "vmc.config:"),
                               ("vmc.world.sensors:", "vmc.sensors:"), ("vmc.beyond.relearn:", "vmc.relearn:"),
                               ("vmc.world.cameras:", "vmc.cameras:"), ("vmc.core.schedules:", "vmc.schedules:")]:
        old = old.replace(f'"{new_name}', f'"{old_name}')
    assert '"vmc.sensors:SensorModel"' in old and '"vmc.config:WorkSpace"' in old and "vmc.model." not in old
    members["header.npy"] = _npy(np.array(old))
    flat = tmp_path / "flat.npz"
    _write(flat, members)
    _assert_same_state(load_learner(flat), learner)


def test_a_newer_format_version_is_refused(tmp_path, saved):
    members = _members(saved)
    header = _header(members)
    header["version"] = FORMAT_VERSION + 1
    members["header.npy"] = _npy(np.array(json.dumps(header)))
    newer = tmp_path / "newer.npz"
    _write(newer, members)
    assert f"written by a newer vmc (map format {FORMAT_VERSION + 1}" in _load_error(newer)


@pytest.mark.parametrize("change, expected", [
    (lambda m, h: m.pop("state/A.npy"), "incomplete (missing state/A)"),
    (lambda m, h: m.pop("urdf.npy"), "incomplete (missing urdf)"),
    (lambda m, h: m.update({"state/w.npy": _npy(np.zeros((1, 5, 4)))}), "w is float64[1, 5, 4], expected [1, 60, 4]"),
    (lambda m, h: m.update({"state/theta.npy": _npy(np.full((1, 60, 3), np.nan))}), "theta holds NaN or inf"),
    (lambda m, h: m.update({"header.npy": _npy(np.array("{not json"))}), "header is not valid JSON"),
    (lambda m, h: m.update({"urdf.npy": _npy(np.array("<robot"))}), "the saved URDF is malformed"),
    (lambda m, h: h.update(t=-5), "step count -5"),
    (lambda m, h: h.update(train_rngs=[]), "generator states"),
    (lambda m, h: h["config"]["fields"].update(lattice_shape={"__tuple__": [0, 5, 3]}), "saved configuration is refused"),
    (lambda m, h: h.update(config={"__dataclass__": "os:system", "fields": {}}), "is not a vmc type"),
    (lambda m, h: h["values"].update(bogus=1), "holds state this vmc does not know (bogus)"),
])
def test_inconsistent_files_are_refused(tmp_path, saved, change, expected):
    members = _members(saved)
    header = _header(members)
    change(members, header)
    if "header.npy" in members and members["header.npy"] == _members(saved)["header.npy"]:
        members["header.npy"] = _npy(np.array(json.dumps(header)))
    path = tmp_path / "bad.npz"
    _write(path, members)
    assert expected in _load_error(path)


# --- names from the browser ---------------------------------------------------------------------


@pytest.mark.parametrize("name, file", [("run1", "run1.npz"), ("arm3 seed 0.npz", "arm3 seed 0.npz"),
                                        ("A-b_c.v2", "A-b_c.v2.npz")])
def test_plain_names_stay_in_the_folder(tmp_path, name, file):
    path = safe_map_path(tmp_path, name)
    assert path == (tmp_path / file).resolve()


@pytest.mark.parametrize("name", ["", "  ", "../x", "..", "a/b", "/etc/passwd", "a\\b", ".hidden", "x\x00y",
                                  "~/maps", "c:map", "x" * 200, " padded", "a..b", 5, None])
def test_anything_else_is_refused(tmp_path, name):
    with pytest.raises(MapFileError) as info:
        safe_map_path(tmp_path, name)
    assert "\n" not in str(info.value)


def test_symlinks_cannot_lead_out(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "link.npz").symlink_to(tmp_path / "outside.npz")
    with pytest.raises(MapFileError, match="outside the maps folder"):
        safe_map_path(tmp_path / "maps", "link")


def test_list_maps(tmp_path, trained):
    save_learner(trained, tmp_path / "b")
    save_learner(trained, tmp_path / "a.npz")
    (tmp_path / "notes.txt").write_text("x")
    assert list_maps(tmp_path) == ["a.npz", "b.npz"]
    assert list_maps(tmp_path / "missing") == []


def test_helper_state_and_moved_cameras_round_trip(tmp_path):
    """A redundant arm's learned helpers (if this vmc has them), noisy sensors and moved cameras."""
    import dataclasses

    fields = {f.name for f in dataclasses.fields(Config)}
    changes = {}
    if "sensors" in fields:
        from vmc.world.sensors import SensorModel

        changes["sensors"] = (SensorModel(pixels=512, noise_std=0.5), None)
    learner = Learner(Config(arm="arm5", lattice_shape=(3, 4, 2), seeds=(0, 1), **changes))
    learner.step(100)
    if hasattr(learner.world, "shift_camera"):
        learner.world.shift_camera(0, dx=0.01, yaw_deg=1.0)
    loaded = load_learner(save_learner(learner, tmp_path / "arm5"))
    assert loaded.world.cameras == learner.world.cameras
    learner.step(50)
    loaded.step(50)
    _assert_same_state(learner, loaded)
    for name, value in vars(learner).items():  # helper objects' arrays too (e.g. redundancy.B)
        if hasattr(value, "__dict__") and not dataclasses.is_dataclass(value) and name not in ("world", "last"):
            for sub, array in vars(value).items():
                if isinstance(array, np.ndarray):
                    assert np.array_equal(array, getattr(getattr(loaded, name), sub), equal_nan=True), f"{name}.{sub}"


@pytest.mark.parametrize("config", [
    Config(arm="arm3", seeds=(0, 1)),
    Config(arm="arm5", seeds=(2,)),  # the learned null space's helper state travels too
    Config(arm="arm3", seeds=(3,), relearn=RelearnConfig(), sensors=(SensorModel(512, "centroid", 0.3),) * 2),
], ids=["arm3-two-networks", "arm5", "relearn-and-noisy-sensors"])
def test_live_state_carries_a_learner_to_a_copy_and_back(config):
    """What the app's learner process does: a copy from map bytes, then live states both ways
    (pickled), with the world changed in between; both continue bit for bit alike."""
    a = Learner(config)
    a.step(300)
    b = load_learner("copy", map_bytes(a))
    a.extend_last_segment()
    a.world.shift_camera(1, 0.01, 0.0, 0.0, 1.0, 0.0)
    a.set_schedules(Schedules.from_values(5000, sigma_out_final=0.3))
    set_live_state(b, pickle.loads(pickle.dumps(live_state(a))))
    a.step(150)
    b.step(150)
    for name in ("w", "theta", "A"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert b.extended and b.world.cameras_moved and b.config.schedules.eps.t_max == 5000
    assert b.last.winner.tolist() == a.last.winner.tolist()
    # ... and back, with the world restored: the copy's cameras are the original pair itself again.
    a.restore_segment()
    a.world.restore_cameras()
    set_live_state(b, pickle.loads(pickle.dumps(live_state(a))))
    assert not b.extended and not b.world.cameras_moved and b.world.cameras is b.world.base_cameras
    a.step(50)
    b.step(50)
    np.testing.assert_array_equal(a.A, b.A)


def test_a_map_from_before_the_catch_up_ring_still_loads(tmp_path):
    """Fast re-learning's catch-up ring came after map format 1: a map without it resumes with it empty."""
    learner = Learner(Config(lattice_shape=(4, 5, 3), seeds=(3,), relearn=RelearnConfig()))
    learner.step(100)
    members = _members(save_learner(learner, tmp_path / "new"))
    old = {name: data for name, data in members.items() if not name.startswith("state/relearn.past_")}
    assert len(old) < len(members)
    _write(tmp_path / "old.npz", old)
    loaded = load_learner(tmp_path / "old.npz")
    _assert_same_state(learner, loaded)
    assert not loaded.relearn.past_winner.any() and loaded.relearn.past_theta.shape == learner.relearn.past_theta.shape


@pytest.mark.parametrize("config", [
    Config(arm="arm3", seeds=(4, 5, 6), relearn=RelearnConfig()),
    Config(arm="arm5", seeds=(2, 3), lattice_shape=(3, 4, 2)),  # the learned null space's helper state
    Config(arm="arm3", seeds=(0, 1), input_map="gas", lattice_shape=(30, 1, 1)),
    Config(arm="arm3", seeds=(7, 8), lattice_shape=(3, 4, 2), sensors=(SensorModel(512, "centroid", 0.3),) * 2),
], ids=["arm3-relearn", "arm5", "neural-gas", "noisy-sensors"])
def test_one_network_of_a_map_goes_on_as_it_would_have_in_the_whole(tmp_path, config):
    whole = Learner(config)
    whole.step(1200 if config.relearn is not None else 200)
    if whole.relearn is not None:
        whole.extend_last_segment(0.3)  # an alarm in every network, and a response under way
        whole.step(40)
        assert len(whole.relearn.alarms) == whole.K
    path = save_learner(whole, tmp_path / "whole")
    assert map_networks(path) == whole.K
    k = whole.K - 1
    one = load_learner(path, network=k)
    assert one.K == 1 and one.config.seeds == (config.seeds[k],) and one.t == whole.t
    if one.relearn is not None:
        assert [t for _, t in one.relearn.alarms] == [t for j, t in whole.relearn.alarms if j == k]
    whole.step(150)
    one.step(150)
    for name in ("w", "theta", "A", "metric", "guard_count"):
        np.testing.assert_array_equal(getattr(one, name)[0], getattr(whole, name)[k], err_msg=name)
    np.testing.assert_array_equal(positioning_error(one, 200), positioning_error(whole, 200)[k:k + 1])
    with pytest.raises(MapFileError, match=f"holds {whole.K} networks .*there is no network {whole.K}"):
        load_learner(path, network=whole.K)


def test_a_map_in_memory_with_nan_loads_only_when_allowed():
    learner = Learner(Config(arm="arm3", seeds=(0,)))
    learner.A[0, 0] = np.nan  # not yet found diverged: a copy for the learner process to find out
    with pytest.raises(MapFileError, match=r"^not saving: learning diverged \(seed 0 at step 0: its A holds NaN or inf\)"):
        map_bytes(learner)  # never saved as a map ...
    data = map_bytes(learner, allow_diverged=True)  # ... but copied to the learner process (app/learner_link.py)
    with pytest.raises(MapFileError, match=r"^in memory is corrupted \(A holds NaN or inf\)$"):
        load_learner("in memory", data)
    copy = load_learner("in memory", data, allow_nonfinite=True)
    assert np.isnan(copy.A[0, 0]).all()

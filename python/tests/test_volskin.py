"""The Python module against the command-line tool, on the Khronos Fox (shared data, tests/support).

Run by ctest (python_test) with PYTHONPATH=build/python and VOLSKIN_APP=the volskin executable.
VOLSKIN_TEST_QUICK=1: clips sampled at 2 fps, the first two clips only."""
import json
import os
import pathlib
import struct
import subprocess
import threading
import time

import numpy as np
import pytest

import volskin

QUICK = os.environ.get("VOLSKIN_TEST_QUICK") == "1"
FPS = 2.0 if QUICK else 30.0
APP = os.environ.get("VOLSKIN_APP", "volskin")


def data_dir():
    return pathlib.Path(os.environ.get("VOLSKIN_DATA") or os.environ.get("VOLSKIN_DATA_DEFAULT", "../shared/data"))


def asset(relative):
    path = data_dir() / relative
    if not path.exists():
        message = f"{relative} not found under {data_dir()}"
        if os.environ.get("VOLSKIN_REQUIRE_DATA") == "1":
            pytest.fail(message + " (VOLSKIN_REQUIRE_DATA=1)")
        log = os.environ.get("VOLSKIN_SKIP_LOG")
        if log:
            with open(log, "a") as f:
                f.write(f"python_test: {message}\n")
        pytest.skip(message)
    return path


@pytest.fixture(scope="module")
def fox():
    return asset("khronos/Fox.glb")


def clips_of(character):
    return character.clips[:2] if QUICK else character.clips


def read_pc2(path):
    data = pathlib.Path(path).read_bytes()
    magic, version, points, start, rate, samples = struct.unpack_from("<12siiffi", data)
    assert magic == b"POINTCACHE2\0" and version == 1
    return np.frombuffer(data, dtype="<f4", offset=32).reshape(samples, points, 3)


def cli(*args):
    return subprocess.run([APP, *map(str, args)], capture_output=True, text=True)


def bake_cli(fox, out, *options):
    clips = volskin.Character(fox).clips
    selected = clips[:2] if QUICK else clips
    args = ["bake", fox, "-o", out, "--format", "pc2", "--fps", FPS, "-q", *options]
    for c in selected:
        args += ["--clip", c]
    done = cli(*args)
    assert done.returncode == 0, done.stderr
    report = json.loads((pathlib.Path(out) / "report.json").read_text())
    report["output"] = str(out)
    return report


def pc2_of(report, clip):
    files = [w for w in report["written"] if w.endswith(".pc2") and pathlib.Path(w).parent.name == clip]
    assert len(files) == 1, report["written"]
    return read_pc2(pathlib.Path(report["output"]) / files[0])


def welded_volume(positions, topology):
    """Volume of the welded surface of render positions (each weld group's first vertex), about the centroid."""
    welded_count = int(topology["render_to_welded"].max()) + 1
    welded = np.empty((welded_count, 3))
    welded[topology["render_to_welded"]] = positions
    welded -= welded.mean(axis=0)
    a, b, c = (welded[topology["triangles"][:, k]] for k in range(3))
    return float(np.sum(np.einsum("ij,ij->i", a, np.cross(b, c)))) / 6.0


@pytest.mark.parametrize("options", [{}, {"method": "normal", "segment": "joints"}])
def test_frames_equal_the_cli_bake_bit_for_bit(fox, tmp_path, options):
    cli_options = []
    for key, value in options.items():
        cli_options += ["--" + key.replace("_", "-"), value]
    report = bake_cli(fox, tmp_path, "--contact-scope", "frame", *cli_options)
    character = volskin.Character(fox, contact_scope="frame", **options)
    topology = character.topology()
    frames = 0
    worst = 0.0
    for clip in clips_of(character):
        cache = pc2_of(report, clip)
        times = character.frame_times(clip, FPS)
        assert len(times) == cache.shape[0]
        for f, t in enumerate(times):
            corrected = character.correct(clip, t)
            assert corrected.dtype == np.float64 and corrected.shape == (character.vertex_count(), 3)
            np.testing.assert_array_equal(corrected.astype(np.float32), cache[f])
            volumes = character.volumes()
            rest = volumes["rest"]
            # Each region at its frame's target (articulation zones aim at their pieces), the whole at rest.
            assert all(abs(a / t - 1) <= 1e-12 for a, t in zip(volumes["after"], volumes["target"]))
            assert abs(sum(volumes["after"]) / sum(rest) - 1) <= 1e-12
            whole = welded_volume(corrected, topology)
            worst = max(worst, abs(whole / sum(rest) - 1))
            frames += 1
    assert frames > 0
    assert worst <= 1e-12, worst


def test_joint_matrices_and_posed_positions_give_the_same_frame(fox):
    character = volskin.Character(fox, contact_scope="frame")
    clip = character.clips[-1]
    for t in character.frame_times(clip, FPS)[:4]:
        corrected = character.correct(clip, t)
        base = character.base()
        joints = character.joints()
        np.testing.assert_array_equal(character.correct_joints([joints]), corrected)
        np.testing.assert_array_equal(character.correct_positions(base, joints=[joints]), corrected)
        # float32 in: converted to float64 (what the correction computes in)
        as_float = character.correct_positions(base.astype(np.float32), joints=[joints])
        np.testing.assert_array_equal(character.base(), base.astype(np.float32).astype(np.float64))
        volumes = character.volumes()
        assert all(abs(a / r - 1) <= 1e-12 for a, r in zip(volumes["after"], volumes["rest"]))
        assert as_float.shape == corrected.shape


def test_module_bake_writes_what_the_cli_writes(fox, tmp_path):
    report = bake_cli(fox, tmp_path / "cli")
    clips = clips_of(volskin.Character(fox))
    mine = volskin.bake(fox, tmp_path / "py", format="pc2", fps=FPS, quiet=True, clip=clips)
    assert mine["exit_code"] == 0
    mine["output"] = str(tmp_path / "py")
    for clip in clips:
        np.testing.assert_array_equal(pc2_of(mine, clip), pc2_of(report, clip))


def test_info_check_segment_return_the_cli_reports(fox, tmp_path):
    info = volskin.info(fox, fps=FPS)
    assert info == json.loads(cli("info", fox, "--fps", FPS, "--json").stdout) | {"exit_code": 0}
    check = volskin.check(fox)
    assert check["ok"] is True and check["exit_code"] == 0
    seg = volskin.segment(fox, tmp_path / "fox.om", method="joints")
    assert len(seg["regions"]) > 1 and (tmp_path / "fox.om").exists()


def message_of(done):
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0].startswith("volskin: error: ")
    return lines[0][len("volskin: error: "):]


def test_bad_input_raises_the_cli_message(tmp_path):
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    expected = message_of(cli("bake", bad, "-o", tmp_path / "out"))
    with pytest.raises(volskin.InputError) as raised:
        volskin.bake(bad, tmp_path / "out")
    assert str(raised.value) == expected
    with pytest.raises(volskin.InputError) as raised:
        volskin.Character(bad)
    assert str(raised.value) == expected
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_bad_option_raises_the_cli_message(fox, tmp_path):
    expected = message_of(cli("bake", fox, "-o", tmp_path / "out", "--method", "bogus"))
    with pytest.raises(volskin.OptionError) as raised:
        volskin.bake(fox, tmp_path / "out", method="bogus")
    assert str(raised.value) == expected
    expected = message_of(cli("bake", fox, "-o", tmp_path / "out", "--strength", "-3"))
    with pytest.raises(volskin.Error) as raised:
        volskin.Character(fox, strength=-3)
    assert str(raised.value) == expected


def test_wrong_array_shapes_raise(fox):
    character = volskin.Character(fox)
    with pytest.raises(volskin.OptionError):
        character.correct_positions(np.zeros((5, 3)))
    with pytest.raises(volskin.OptionError):
        character.correct_joints([np.zeros((1, 3, 4))])
    with pytest.raises(volskin.InputError):
        character.correct("no such clip", 0.0)


def test_the_gil_is_released_during_a_bake(fox, tmp_path):
    count = 0
    running = True

    def spin():
        nonlocal count
        while running:
            count += 1

    thread = threading.Thread(target=spin)
    thread.start()
    try:
        time.sleep(0.05)
        before = count
        start = time.perf_counter()
        volskin.bake(fox, tmp_path / "out", format="pc2", quiet=True, fps=30, threads=1)
        seconds = time.perf_counter() - start
        during = count - before
    finally:
        running = False
        thread.join()
    # A thread holding the GIL for the whole call would leave the counter where it was (the
    # interpreter would switch back only at the call's end); released, it spins all along.
    assert during > 1000, (during, seconds)


def test_docstrings_carry_the_cli_help():
    assert "--gamma-exponent" in volskin.bake.__doc__
    assert "--method" in volskin.Character.__doc__


def glb_morph_targets(path):
    """The POSITION morph targets of a .glb's first mesh (its primitives concatenated): (K, n, 3) float32."""
    data = pathlib.Path(path).read_bytes()
    json_length = struct.unpack_from("<I", data, 12)[0]
    gltf = json.loads(data[20:20 + json_length])
    binary = data[20 + json_length + 8:]

    def accessor(index):
        a = gltf["accessors"][index]
        view = gltf["bufferViews"][a["bufferView"]]
        assert a["componentType"] == 5126 and a["type"] == "VEC3"
        offset = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        stride = view.get("byteStride", 12)
        raw = np.frombuffer(binary, dtype=np.uint8, count=stride * (a["count"] - 1) + 12, offset=offset)
        return np.lib.stride_tricks.as_strided(raw.view(np.float32), (a["count"], 3), (stride, 4)).copy()

    primitives = gltf["meshes"][0]["primitives"]
    count = len(primitives[0].get("targets", []))
    return np.stack([np.concatenate([accessor(p["targets"][k]["POSITION"]) for p in primitives])
                     for k in range(count)]) if count else np.zeros((0, 0, 3), np.float32)


def test_corrective_targets_equal_the_bake_glb_targets(fox, tmp_path):
    character = volskin.Character(fox, contact_scope="frame")
    clips = clips_of(character)
    args = ["bake", fox, "-o", tmp_path, "--format", "glb", "--fps", FPS, "--contact-scope", "frame", "-q"]
    for c in clips:
        args += ["--clip", c]
    done = cli(*args)
    assert done.returncode == 0, done.stderr
    report = json.loads((tmp_path / "report.json").read_text())["morph_targets"]["meshes"][0]
    times = [character.frame_times(c, FPS) for c in clips]
    recorder = volskin.CorrectiveTargets(character, sum(len(t) for t in times))
    with pytest.raises(volskin.OptionError):
        recorder.compress([1])  # not every frame recorded
    for clip, clip_times in zip(clips, times):
        for t in clip_times:
            character.correct(clip, t)
            assert recorder.add() == 0
    with pytest.raises(volskin.OptionError):
        recorder.add()  # one frame too many
    out = recorder.compress([len(t) for t in times])
    assert out["count"] == report["targets"] > 0
    assert out["max_error"] == report["max_error"] and out["met_tolerance"] is report["met_tolerance"]
    targets = glb_morph_targets(tmp_path / (pathlib.Path(fox).stem + ".volskin.glb"))
    assert out["targets"].dtype == np.float32 and out["targets"].shape == (out["count"], character.vertex_count(), 3)
    np.testing.assert_array_equal(out["targets"], targets)
    assert [w.shape for w in out["weights"]] == [(len(t), out["count"]) for t in times]
    assert max(float(np.abs(w).max()) for w in out["weights"]) <= 1.0


def test_corrective_targets_refuse_dqs(fox):
    with pytest.raises(volskin.OptionError):
        volskin.CorrectiveTargets(volskin.Character(fox, skinning="dqs"), 3)

"""The held-out generator: files that tiptrack's reader and pydicom open at every bit depth, ground
truth that lies on the rendered target, determinism, pinned families, and tiptrack bench reading
the set."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pydicom
import pytest

from annotations.errors import BadInputError
from annotations.sequence import open_sequence
from benchmarks.heldout_xa import FAMILIES, Pins, generate_run, generate_set
from benchmarks.heldout_xa.dataset import write_run
from benchmarks.heldout_xa.families import draw_families
from benchmarks.heldout_xa.render import Renderer
from benchmarks.heldout_xa.scene import build_scene
from benchmarks.heldout_xa.summary import family_table, read_runs

REPO = Path(__file__).resolve().parents[2]


def families(seed: int = 0, **pinned: str) -> dict[str, str]:
    pins = Pins.parse([f"{name}={value}" for name, value in pinned.items()])
    return draw_families(np.random.default_rng(seed), pins)


def env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}


@pytest.mark.parametrize("bits,compression,photometric", [
    ("8", "none", "MONOCHROME2"), ("8", "jpeg", "MONOCHROME1"), ("10", "rle", "MONOCHROME2"),
    ("12", "none", "MONOCHROME1"), ("16", "j2k", "MONOCHROME2"), ("16", "none", "MONOCHROME1"),
])
def test_files_open_with_tiptrack_reader_and_pydicom(tmp_path, bits, compression, photometric):
    pinned = families(3, bits=bits, compression=compression, photometric=photometric, mode="cine", field="flat_panel")
    run = generate_run(11, pinned, frames=4)
    write_run(run, tmp_path / "run", "run")
    ds = pydicom.dcmread(tmp_path / "run" / "run.dcm")
    assert ds.BitsStored == int(bits) and ds.PhotometricInterpretation == photometric
    assert ds.Modality == "XA" and int(ds.NumberOfFrames) == 4
    stored = ds.pixel_array
    assert stored.shape == (4, 512, 512) and int(stored.max()) <= (1 << int(bits)) - 1
    if compression == "none" or compression == "rle":
        assert np.array_equal(stored, run.stored)  # lossless: the file holds what was rendered
    else:
        assert ds.LossyImageCompression == "01"
        assert np.abs(stored.astype(float) - run.stored).mean() < 0.02 * (1 << int(bits))
    with open_sequence(tmp_path / "run" / "run.dcm") as sequence:
        assert len(sequence) == 4 and sequence.bits_stored == int(bits)
        assert sequence.pixel_spacing_mm == pytest.approx(run.scene.spacing_mm, rel=1e-4)
        assert sequence.frame_time_ms == pytest.approx(run.scene.frame_time_ms, rel=1e-3)
        shown = sequence.frame(0)
    assert shown.dtype == np.uint8 and shown.shape == (512, 512)
    # Displayed through the header's window, the field is neither blank nor clipped flat.
    assert 20 < float(np.median(shown)) < 235 and shown.std() > 8


def test_a_1024_px_run_has_its_own_spacing_and_box_size(tmp_path):
    run = generate_run(2, families(4, target="coil_tip"), size=1024, frames=2)
    write_run(run, tmp_path / "run", "run")
    truth = json.loads((tmp_path / "run" / "ground_truth.json").read_text())
    assert truth["width"] == truth["height"] == 1024 and truth["family"]["size"] == "1024"
    assert 0.15 <= truth["pixel_spacing_mm"] <= 0.25
    assert all(20 <= x2 - x1 <= 28 for x1, _, x2, _ in truth["boxes"])
    with open_sequence(tmp_path / "run" / "run.dcm") as sequence:
        assert sequence.frame(1).shape == (1024, 1024)


@pytest.mark.parametrize("target", FAMILIES["target"])
def test_the_box_lies_on_the_rendered_target(target):
    pinned = families(5, target=target, mode="cine", contrast="none", dose="high", exit="stays", lag="none",
                      field="flat_panel", saturation="none", mapping="log", photometric="MONOCHROME2", bits="8",
                      compression="none", text="none")
    scene = build_scene(21, 512, 6, pinned)
    renderer = Renderer(scene)
    for frame in (0, 5):
        state = scene.state(frame)
        _, layers, content = renderer.attenuation(frame, state)
        assert np.allclose(scene.target_point(frame), content.target)  # what framing and motion used
        uv, _ = scene.camera.project(content.target, state.pan)
        col, row = int(uv[0]), int(uv[1])
        half = int(scene.box_px / 2)
        inside = layers["target"][row - half:row + half + 1, col - half:col + half + 1]
        ring = layers["target"][row - 3 * half:row + 3 * half + 1, col - 3 * half:col + 3 * half + 1]
        # The target's own attenuation is there, within the box, and the box holds its densest part
        # near the point the ground truth names.
        assert inside.max() > 0.05
        assert inside.max() >= 0.5 * ring.max()
        assert layers["target"][row - 2:row + 3, col - 2:col + 3].max() > 0.2 * inside.max()
    run = generate_run(21, pinned, frames=6)
    for box, point, seen, image in zip(run.boxes, run.target_points, run.visible, run.stored):
        assert box.center == pytest.approx(tuple(point), abs=1e-6)  # inside the image, centred on it
        assert box.width == pytest.approx(run.scene.box_px)
        if seen:  # where it is marked visible, the display is darker on the target than round the box
            col, row = int(point[0]), int(point[1])
            core = image[row - 1:row + 2, col - 1:col + 2].astype(float).min()
            around = np.median(image[row - 12:row + 13, col - 12:col + 13])
            assert core < around


def test_a_cut_end_clears_the_cap_beyond_it_and_nothing_behind():
    """A shaped tip that hooks back: the end is cut flat, the body beside it stays whole."""
    from benchmarks.heldout_xa.devices import Piece, solid, with_cut_end

    scene = build_scene(1, 512, 2, families(0, spacing="fine"))
    renderer, state, camera = Renderer(scene), scene.state(0), scene.camera
    turn = np.linspace(0, np.pi, 40)
    in_plane = np.vstack([np.stack([np.linspace(-10, 0, 200), np.zeros(200), np.zeros(200)], axis=1),
                          np.stack([0.4 * np.sin(turn), 0.4 - 0.4 * np.cos(turn), np.zeros(40)], axis=1),
                          np.stack([np.linspace(0, -0.6, 12), np.full(12, 0.8), np.zeros(12)], axis=1)])
    world = in_plane @ camera.rotation + np.array([*state.pan, 0.0])  # camera axes back to world
    part = solid("coil", 0.3, 3.0, "target")
    drawn = {}
    for name, piece in (("cut", with_cut_end(part, world, scene.step_mm)),
                        ("round", Piece(part, world, np.r_[np.linalg.norm(np.diff(world, axis=0), axis=1), 0.0]))):
        layers = {key: np.zeros((512, 512), np.float32) for key in ("target", "iodine", "other")}
        renderer.devices([piece], state, layers)
        drawn[name] = layers["target"]

    def at(point):
        (u, v), _ = camera.project(point @ camera.rotation + np.array([*state.pan, 0.0]), state.pan)
        return int(u), int(v)

    for x in (-4.0, -2.0, -0.5):  # the straight body, beside the hooked end
        u, v = at(np.array([x, 0.0, 0.0]))
        assert drawn["cut"][v, u] == pytest.approx(drawn["round"][v, u], rel=0.05) and drawn["cut"][v, u] > 0.1
    u, v = at(np.array([-0.4, 0.8, 0.0]))
    assert drawn["cut"][v, u] > 0.5 * drawn["round"].max()  # the end itself is there
    u, v = at(np.array([-0.6 - 1.5 * 0.3, 0.8, 0.0]))
    assert drawn["cut"][v, u] < 0.05 * drawn["round"][v, u]  # and its rounded cap is not


def test_runs_are_deterministic_per_seed():
    pinned = families(7)
    first, again = generate_run(3, pinned, frames=4), generate_run(3, pinned, frames=4)
    assert np.array_equal(first.stored, again.stored)
    assert first.boxes == again.boxes and first.visible == again.visible and first.reasons == again.reasons
    other = generate_run(4, pinned, frames=4)
    assert not np.array_equal(first.stored, other.stored)


def test_a_set_is_deterministic_and_its_families_can_be_pinned(tmp_path):
    pins = Pins.parse(["target=balloon_marker,stent_end", "mode=dsa", "bits=12"])
    index = generate_set(tmp_path / "a", runs=3, seed=5, frames=3, pins=pins)
    again = generate_set(tmp_path / "b", runs=3, seed=5, frames=3, pins=pins)
    assert [r["family"] for r in index["runs"]] == [r["family"] for r in again["runs"]]
    for entry in index["runs"]:
        family = entry["family"]
        assert family["target"] in ("balloon_marker", "stent_end") and family["mode"] == "dsa"
        assert family["bits"] == "12" and family["size"] == "512"
        truth = json.loads((tmp_path / "a" / entry["name"] / "ground_truth.json").read_text())
        assert truth["generator"] == "heldout_xa" and truth["seed"] == entry["seed"]
        assert truth["target"] == family["target"] and set(FAMILIES) <= set(truth["family"])
        assert len(truth["boxes"]) == len(truth["visible"]) == 3 and truth["pixel_spacing_mm"] > 0
        assert truth["visible"][0]  # trackers are initialised on frame 0
        assert any(truth["frame_time_ms"] == pytest.approx(1000 / fps, abs=1e-3) for fps in (7.5, 10, 15, 30))
        assert (tmp_path / "a" / entry["name"] / "run.dcm").read_bytes() == \
            (tmp_path / "b" / entry["name"] / "run.dcm").read_bytes()
    with pytest.raises(BadInputError, match="run_002 from another set"):
        generate_set(tmp_path / "a", runs=2, seed=5, frames=3, pins=pins)  # fewer runs would leave one behind
    listed = json.loads((tmp_path / "a" / "dataset.json").read_text())
    assert listed["pins"] == {"target": ["balloon_marker", "stent_end"], "mode": ["dsa"], "bits": ["12"]}
    # Both pinned targets appear: the target family is spread over the set, not drawn blindly.
    assert {r["target"] for r in listed["runs"]} == {"balloon_marker", "stent_end"}


def test_a_pinned_compression_holds_for_every_run_of_a_set():
    from benchmarks.heldout_xa.families import balanced_assignments

    for pinned, allowed_bits in (("jpeg", {"8"}), ("j2k", {"10", "12", "16"})):
        pins = Pins.parse([f"compression={pinned}"])
        for preset in balanced_assignments(pins, 12, np.random.default_rng(0)):
            drawn = draw_families(np.random.default_rng(1), pins, preset)
            assert drawn["compression"] == pinned and drawn["bits"] in allowed_bits


def test_the_target_out_of_the_field_is_never_marked_visible():
    pinned = families(2, exit="leaves", field="ii_circle", target="coil_tip", mode="cine")
    run = generate_run(17, pinned, frames=60)
    opening = run.scene.opening
    hidden = 0
    for point, seen, why in zip(run.target_points, run.visible, run.reasons):
        u, v = point
        outside = not (0 <= u < 512 and 0 <= v < 512) or opening[int(v), int(u)] < 0.5
        if outside:
            hidden += 1
            assert not seen and why in ("out_of_image", "outside_field")
        assert seen == (why is None)
    assert hidden > 0  # the table pan takes it out for a while


def test_look_alikes_are_recorded_one_track_each():
    run = generate_run(10, families(1, lookalikes="ecg", target="balloon_marker"), frames=3)
    names = set(run.distractors)
    assert {"catheter_end", "proximal_marker", "wire_tip"} <= names
    snaps = [name for name in names if name.startswith("ecg_snap")]
    electrodes = [piece for piece in run.scene.lookalikes[0].pieces_rest if piece.part.name == "ecg_snap"]
    assert len(snaps) == len(electrodes) == 2
    for track in run.distractors.values():
        assert len(track) == 3 and all(p is None or (0 <= p[0] < 512 and 0 <= p[1] < 512) for p in track)


def test_bad_pins_are_refused_with_one_line(tmp_path):
    for pin, message in (("colour=red", "unknown family"), ("target=guidewire", "unknown value"),
                         ("bits=10", "no pinned compression"), ("contrast", "expected NAME=VALUE")):
        extra = ["--family", "compression=jpeg"] if pin == "bits=10" else []
        result = subprocess.run([sys.executable, "-m", "benchmarks.heldout_xa", str(tmp_path / "x"), "--runs", "1",
                                 "--family", pin, *extra], capture_output=True, text=True, env=env(), cwd=REPO)
        assert result.returncode == 2, result.stderr
        assert result.stderr.startswith("heldout_xa: error: ") and message in result.stderr
        assert "Traceback" not in result.stderr


def test_tiptrack_bench_reads_the_set_and_the_summary_splits_it(tmp_path):
    data, out = tmp_path / "heldout", tmp_path / "bench"
    result = subprocess.run([sys.executable, "-m", "benchmarks.heldout_xa", str(data), "--runs", "2", "--seed", "4",
                             "--frames", "5", "--family", "mode=cine,fluoro"], capture_output=True, text=True,
                            env=env(), cwd=REPO)
    assert result.returncode == 0, result.stderr
    assert (data / "dataset.json").is_file()
    result = subprocess.run([sys.executable, "-m", "app", "bench", str(data), "--trackers", "ncc", "--out", str(out)],
                            capture_output=True, text=True, env=env(), cwd=REPO)
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "bench.json").read_text())
    assert [s["name"] for s in report["sequences"]] == ["run_000", "run_001"]
    assert all(s["frames"] == 5 for s in report["sequences"])
    runs = read_runs(data)
    table = family_table(runs, report, ["target", "mode"])
    assert "| mode |" in table and "ncc px" in table
    rows = [line for line in table.splitlines() if line.startswith("| target |")]
    assert sum(int(line.split("|")[3]) for line in rows) == 2  # every run counted once per family
    from benchmarks.heldout_xa.montage import main as montage

    assert montage([str(data), "--out", str(tmp_path / "sheets"), "--runs", "run_001", "--frames", "3"]) == 0
    assert [p.name for p in (tmp_path / "sheets").iterdir()] == ["run_001.png"]
    assert montage([str(data), "--out", str(tmp_path / "sheets"), "--runs", "run_9"]) == 2


def test_the_generator_does_not_use_the_training_generator():
    code = ("import sys, numpy as np; from benchmarks.heldout_xa import generate_run, Pins;"
            "from benchmarks.heldout_xa.families import draw_families;"
            "generate_run(1, draw_families(np.random.default_rng(0), Pins({})), frames=2);"
            "print(sorted(m for m in sys.modules if m.startswith('annotations')))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env(), cwd=REPO)
    assert result.returncode == 0, result.stderr
    assert "annotations.synthetic" not in result.stdout

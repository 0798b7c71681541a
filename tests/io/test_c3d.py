"""C3D reader: marker clips from small written files, damaged input, and all six real files."""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import c3d
import numpy as np
import pytest

import mocap_gpdm.io as mocap_io
from mocap_gpdm.core import POSITION_CHANNELS
from mocap_gpdm.io.c3d import C3DFormatWarning, read_c3d
from mocap_gpdm.io.errors import MocapFormatError


def write_c3d(
    path: Path,
    positions: np.ndarray,
    labels: list[str],
    *,
    invalid: np.ndarray | None = None,
    scale: float = -1.0,
    units: str = "mm",
    rate: float = 100.0,
) -> Path:
    """Write ``positions`` (F, M, 3) as a C3D file with py-c3d's writer (float when scale < 0)."""
    writer = c3d.Writer(point_rate=rate, point_scale=scale, point_units=units)
    frames = []
    for t, frame in enumerate(positions):
        points = np.zeros((frame.shape[0], 5), np.float32)
        points[:, :3] = frame
        if invalid is not None:
            points[invalid[t], 3] = -1.0
        frames.append((points, np.zeros((0, 0), np.float32)))
    writer.add_frames(frames)
    writer.set_point_labels(labels)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # py-c3d: "No analog data found in file."
        with open(path, "wb") as handle:
            writer.write(handle)
    return path


def read_quietly(path: Path):
    """Read, returning the clip and every warning raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        clip = read_c3d(path)
    return clip, caught


@pytest.fixture
def small(tmp_path, rng):
    positions = rng.uniform(-1000.0, 1000.0, (6, 4, 3)).astype(np.float32)
    invalid = np.zeros((6, 4), dtype=bool)
    invalid[2, 1] = invalid[5, 3] = True
    path = write_c3d(tmp_path / "small.c3d", positions, ["LASI", "LASI", "", " RKNE "], invalid=invalid)
    return path, positions.astype(np.float64), invalid


# ------------------------------------------------------------------ small files
def test_marker_clip_layout(small):
    path, positions, invalid = small
    clip, caught = read_quietly(path)
    assert caught == []  # py-c3d's own warnings are silenced; a sound file gives none
    sk = clip.skeleton
    assert sk.joint_names == ("LASI", "LASI_2", "marker_2", "RKNE")
    assert sk.is_marker_set and list(sk.parents) == [-1] * 4
    assert sk.channels == (POSITION_CHANNELS,) * 4 and sk.euler_sequences == ("",) * 4
    np.testing.assert_array_equal(sk.offsets, np.zeros((4, 3)))
    assert (sk.length_unit, sk.metres_per_unit, sk.up_axis, sk.name) == ("mm", 0.001, "z", "small")
    assert clip.n_frames == 6 and clip.frame_time == pytest.approx(0.01)
    values = clip.values.reshape(6, 4, 3)
    assert np.array_equal(np.isnan(values).any(axis=-1), invalid)
    assert np.isnan(values[invalid]).all()
    np.testing.assert_array_equal(values[~invalid], positions[~invalid])
    assert clip.source == str(path)


def test_integer_format_and_units(tmp_path, rng):
    positions = rng.uniform(-2.0, 2.0, (3, 2, 3))
    path = write_c3d(tmp_path / "int.c3d", positions, ["a", "b"], scale=0.001, units="m")
    clip, _ = read_quietly(path)
    assert (clip.skeleton.length_unit, clip.skeleton.metres_per_unit) == ("m", 1.0)
    # integer words hold the value / scale (truncated by the writer): one quantum at most
    np.testing.assert_allclose(clip.values.reshape(3, 2, 3), positions, atol=0.001 + 1e-9)


def test_unknown_units_warn_and_assume_millimetres(tmp_path, rng):
    path = write_c3d(tmp_path / "furlong.c3d", rng.normal(size=(2, 1, 3)), ["a"], units="fur")
    with pytest.warns(C3DFormatWarning, match=r"furlong\.c3d.*POINT:UNITS.*assuming millimetres"):
        clip = read_c3d(path)
    assert (clip.skeleton.length_unit, clip.skeleton.metres_per_unit) == ("mm", 0.001)


def test_up_axis_override(small):
    assert read_c3d(small[0], up_axis="y").skeleton.up_axis == "y"
    with pytest.raises(ValueError, match="up_axis"):
        read_c3d(small[0], up_axis="-z")


def test_decoder_matches_py_c3d(small):
    """The vectorised decoder agrees with py-c3d's per-frame reader, invalid samples included."""
    path = small[0]
    clip, _ = read_quietly(path)
    with warnings.catch_warnings(), open(path, "rb") as handle:
        warnings.simplefilter("ignore")
        frames = np.stack([p for _, p, _ in c3d.Reader(handle).read_frames(analog_transform=False)])
    expected = frames[..., :3].astype(np.float64)
    expected[frames[..., 3] < 0] = np.nan
    np.testing.assert_array_equal(clip.values.reshape(expected.shape), expected)


# ------------------------------------------------------------------ bad input
def _data_start(data: bytes) -> int:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(io.BytesIO(data))
    return (int(reader.header.data_block) - 1) * 512


FRAME_BYTES = 4 * 4 * 4  # the small file: 4 points x 4 float32 words per frame


@pytest.mark.parametrize("where", ["header", "parameters", "data", "last frame"])
def test_truncated_file_raises(tmp_path, small, where):
    data = small[0].read_bytes()
    start = _data_start(data)
    cut = {"header": 100, "parameters": 512 + 300, "data": start + 100, "last frame": start + 6 * FRAME_BYTES - 1}
    path = tmp_path / "cut.c3d"
    path.write_bytes(data[: cut[where]])
    with pytest.raises(MocapFormatError, match=r"cut\.c3d.*truncated") as info:
        read_c3d(path)
    assert info.value.path == str(path)


def test_frame_boundary_cut_loads_the_whole_frames_with_a_warning(tmp_path, small):
    """A data section that stops at a frame boundary is a shorter recording, not a torn one."""
    data = small[0].read_bytes()
    path = tmp_path / "short.c3d"
    path.write_bytes(data[: _data_start(data) + 4 * FRAME_BYTES])
    with pytest.warns(C3DFormatWarning, match=r"short\.c3d.*6 frames are declared.*4 whole frames"):
        clip = read_c3d(path)
    assert clip.n_frames == 4


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "not a C3D file"),
        (b"HIERARCHY\nROOT Hips\n{\n}\n" * 40, "not a C3D file: byte 2"),
        (bytes(range(256)) * 4, "not a C3D file: byte 2"),
        (bytes([2, 0x50]) + bytes(1100), "processor type"),
        (bytes([9, 0x50]) + bytes(1000), "parameter section"),
    ],
)
def test_garbage_raises_naming_the_file(tmp_path, content, message):
    path = tmp_path / "junk.c3d"
    path.write_bytes(content)
    with pytest.raises(MocapFormatError, match=message) as info:
        read_c3d(path)
    assert "junk.c3d" in str(info.value)


def test_corrupted_parameters_never_escape_as_other_errors(tmp_path, small, rng):
    """Random byte damage in the parameter section: a clip (maybe with a warning) or MocapFormatError."""
    data = bytearray(small[0].read_bytes())
    path = tmp_path / "damaged.c3d"
    outcomes = set()
    for _ in range(200):
        damaged = bytearray(data)
        for i in rng.integers(512, 2048, 6):
            damaged[i] = int(rng.integers(0, 256))
        path.write_bytes(bytes(damaged))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", C3DFormatWarning)
            try:
                read_c3d(path)
                outcomes.add("read")
            except MocapFormatError as exc:
                assert "damaged.c3d" in str(exc)
                outcomes.add("error")
    assert "error" in outcomes


def test_missing_file_is_an_os_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_c3d(tmp_path / "nowhere.c3d")


# ------------------------------------------------------------------ real files
#: file: (frames, rate, markers, malformed) as SOURCES.md lists them
REAL = {
    "Eb015pi.c3d": (450, 50.0, 26, False),
    "Eb015pr.c3d": (450, 50.0, 26, False),
    "golfswing.c3d": (514, 107.5, 29, True),
    "Dance.c3d": (499, 65.05, 40, True),
    "ezc3d_Optotrak.c3d": (29, 30.0, 54, False),
    "ezc3d_Qualisys.c3d": (340, 200.0, 55, False),
}


@pytest.fixture(scope="module")
def real(mocap_data):
    clips = {}
    for name in REAL:
        clips[name] = read_quietly(mocap_data / "c3d" / name)
    return clips


def test_every_real_c3d_is_listed(mocap_data):
    assert sorted(p.name for p in (mocap_data / "c3d").glob("*.c3d")) == sorted(REAL)


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_counts_rates_units(real, name):
    frames, rate, markers, _ = REAL[name]
    clip, _ = real[name]
    assert clip.n_frames == frames
    assert clip.frame_rate == pytest.approx(rate, rel=1e-3)
    assert clip.frame_time == pytest.approx(1.0 / clip.frame_rate, rel=1e-12)
    sk = clip.skeleton
    assert sk.n_joints == markers and sk.is_marker_set
    assert clip.values.shape == (frames, 3 * markers)
    assert (sk.length_unit, sk.metres_per_unit, sk.up_axis) == ("mm", 0.001, "z")
    assert all(n == n.strip() and n for n in sk.joint_names)


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_warnings(real, name):
    """Malformed files: exactly one C3DFormatWarning naming the file; sound files: none."""
    _, caught = real[name]
    malformed = REAL[name][3]
    if name == "ezc3d_Optotrak.c3d":  # header declares 1149 frames, the file holds 29 whole ones
        assert len(caught) == 1 and "1149 frames are declared" in str(caught[0].message)
    elif malformed:
        assert len(caught) == 1
        assert caught[0].category is C3DFormatWarning
        text = str(caught[0].message)
        assert text.startswith(name) and "POINT:DATA_START" in text
    else:
        assert caught == []


def test_integer_and_float_versions_agree(real):
    a, _ = real["Eb015pi.c3d"]
    b, _ = real["Eb015pr.c3d"]
    assert a.skeleton.joint_names == b.skeleton.joint_names
    assert a.skeleton.joint_names[:3] == ("RFT1", "RFT2", "RFT3") and a.skeleton.joint_names[-1] == "pv4"
    assert np.array_equal(np.isnan(a.values), np.isnan(b.values))
    valid = ~np.isnan(a.values)
    np.testing.assert_allclose(a.values[valid], b.values[valid], rtol=0, atol=1e-3)  # mm


def test_optotrak_has_invalid_markers(real):
    clip, _ = real["ezc3d_Optotrak.c3d"]
    missing = np.isnan(clip.values.reshape(clip.n_frames, -1, 3)).any(axis=-1)
    assert missing.any() and not missing.all()
    assert missing.all(axis=0).sum() == 2  # two markers never seen


def test_qualisys_labels(real):
    clip, _ = real["ezc3d_Qualisys.c3d"]
    assert clip.skeleton.joint_names[:5] == ("L_IAS", "L_IPS", "R_IPS", "R_IAS", "SNJ")
    head = np.nanmean(clip.joint_values("L_HDB")[:, 2])
    foot = np.nanmean(clip.joint_values("L_FM5")[:, 2])
    assert head > foot + 1000.0  # Z up, millimetres


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_decoder_matches_py_c3d(mocap_data, real, name):
    clip, _ = real[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with open(mocap_data / "c3d" / name, "rb") as handle:
            frames = np.stack([p for _, p, _ in c3d.Reader(handle).read_frames(analog_transform=False)])
    frames = frames[: clip.n_frames]
    expected = frames[..., :3].astype(np.float64)
    expected[frames[..., 3] < 0] = np.nan
    got = clip.values.reshape(expected.shape)
    assert np.array_equal(np.isnan(got), np.isnan(expected))
    # py-c3d scales integer data in float32; we scale in float64
    np.testing.assert_allclose(got[~np.isnan(got)], expected[~np.isnan(expected)], rtol=1e-6, atol=1e-3)


def test_load_clip_reads_c3d(mocap_data):
    clip = mocap_io.load_clip(mocap_data / "c3d" / "Eb015pr.c3d")
    assert clip.n_frames == 450 and clip.skeleton.n_joints == 26


# ------------------------------------------------------------------ hostile files
@pytest.mark.parametrize("rate", [0.001, 1e-30])
def test_absurd_frame_rate_is_refused(tmp_path, rng, rate):
    """A rate below one frame a minute (a frame time above 60 s) is refused, naming the rate."""
    path = write_c3d(tmp_path / "slow.c3d", rng.uniform(-1, 1, (2, 1, 3)), ["A"], rate=rate)
    with pytest.raises(MocapFormatError, match=r"slow.c3d: 1 / POINT:RATE .*expected a frame time in \(0, 60\]"):
        read_quietly(path)
    assert read_quietly(write_c3d(tmp_path / "ok.c3d", rng.uniform(-1, 1, (2, 1, 3)), ["A"], rate=0.05))[0]


def test_many_repeated_labels_are_made_unique_in_linear_time():
    """20,000 markers with one label: each repeat used to rescan every suffix before it."""
    import time

    from mocap_gpdm.io.c3d import _labels

    class Param:
        dimensions = (1, 20000)
        string_array = np.array(["A"] * 20000)

    class FakeReader:
        def get(self, key):
            return Param() if key == "POINT:LABELS" else None

    start = time.perf_counter()
    labels = _labels(FakeReader(), 20000)
    assert time.perf_counter() - start < 5.0
    assert labels[:3] == ["A", "A_2", "A_3"] and labels[-1] == "A_20000" and len(set(labels)) == 20000


def test_last_frame_before_first_is_refused_without_warnings(mocap_data, tmp_path):
    """py-c3d subtracts a uint16 POINT:FRAMES and the header's first frame, which wrapped with a RuntimeWarning."""
    data = bytearray((mocap_data / "c3d" / "Eb015pr.c3d").read_bytes())
    data[6:8] = (500).to_bytes(2, "little")  # first frame 500, after POINT:FRAMES = 450
    path = tmp_path / "late.c3d"
    path.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        warnings.simplefilter("ignore", C3DFormatWarning)
        with pytest.raises(MocapFormatError, match="late.c3d: the header declares -49 frames"):
            read_c3d(path)


def test_header_event_count_beyond_the_event_table(small):
    """py-c3d indexes past its 18-entry event table for a larger count (IndexError): a format error."""
    path = small[0]
    data = bytearray(path.read_bytes())
    data[300:302] = (0x3039).to_bytes(2, "little")  # events key: 12345 = 4-character labels
    data[302:304] = (25).to_bytes(2, "little")  # 25 events (the header has room for 18)
    path.write_bytes(bytes(data))
    with pytest.raises(MocapFormatError, match=r"small.c3d: damaged header or parameter section \(IndexError"):
        read_quietly(path)

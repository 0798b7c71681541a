"""ASF/AMC reader: units, axes, dofs, hierarchy, errors, and the real CMU files."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocap_gpdm.io import MocapFormatError, find_asf, read_amc, read_asf
from mocap_gpdm.kinematics import joint_positions, local_rotations

ASF = """# a tiny VICON-style skeleton
:version 1.10
:name tiny
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
  free text, ignored: begin end 1 2 3
:root
   order TX TY TZ RZ RY RX
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name hip
     direction 1 0 0
     length 2
     axis 0 0 0  XYZ
  end
  begin
     id 3
     name shin
     direction 0 -1 0
     length 3
     axis 0 0 90 XYZ
    dof rx rz
    limits (-160.0 20.0)
           (-70.0 70.0)
  end
  begin
     id 2
     name thigh
     direction 0 -1 0
     length 4
     axis 0 0 0 XYZ
    dof rz ry rx
    limits (-inf inf)
           (-inf inf)
           (-inf inf)
  end
:hierarchy
  begin
    root hip
    hip thigh
    thigh shin
  end
"""

AMC = """#!OML:ASF tiny.asf
:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
thigh 0 0 0
shin 90 0
2
root 1.5 2.5 3.5 10 20 30
shin 45 5
thigh 1 2 3
hip
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture
def tiny(tmp_path):
    return write(tmp_path, "tiny.asf", ASF), write(tmp_path, "tiny.amc", AMC)


# --------------------------------------------------------------------------- ASF
def test_skeleton_layout(tiny):
    sk = read_asf(tiny[0])
    # shin is listed before its parent thigh: moved after it, the rest in file order.
    assert sk.joint_names == ("root", "hip", "thigh", "shin")
    assert list(sk.parents) == [-1, 0, 1, 2]
    assert sk.offset_frame == "joint" and sk.up_axis == "y"
    assert sk.channels == (
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"),
        (),
        ("Zrotation", "Yrotation", "Xrotation"),
        ("Xrotation", "Zrotation"),
    )
    assert sk.euler_sequences == ("zyx", "", "zyx", "xz")
    np.testing.assert_allclose(sk.offsets, [[0, 0, 0], [2, 0, 0], [0, -4, 0], [0, -3, 0]])
    np.testing.assert_allclose(sk.axis_rotations[3], [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    assert sk.length_unit == "in/0.45"
    assert sk.metres_per_unit == pytest.approx(0.0254 / 0.45)
    assert sk.name == "tiny"


def test_units_in_radians_and_length_one(tmp_path):
    text = ASF.replace("length 0.45", "length 1").replace("angle deg", "angle rad")
    text = text.replace("axis 0 0 90 XYZ", f"axis 0 0 {np.pi / 2!r} XYZ")
    sk = read_asf(write(tmp_path, "rad.asf", text))
    assert (sk.length_unit, sk.metres_per_unit) == ("in", 0.0254)
    np.testing.assert_allclose(sk.axis_rotations[3], [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    amc = write(tmp_path, "rad.amc", AMC.replace(":DEGREES\n", "").replace("shin 90 0", f"shin {np.pi / 2!r} 0"))
    clip = read_amc(amc, tmp_path / "rad.asf")
    np.testing.assert_allclose(clip.joint_values("shin")[0], [90, 0])  # converted to degrees
    np.testing.assert_allclose(clip.joint_values("root")[0], [1, 2, 3, 0, 0, 0])  # translations untouched


def test_root_axis_and_orientation(tmp_path):
    text = ASF.replace("axis XYZ", "axis ZYX").replace("orientation 0 0 0", "orientation 90 0 0")
    sk = read_asf(write(tmp_path, "o.asf", text))
    # ZYX with angles (90, 0, 0): 90° about z first, extrinsic.
    np.testing.assert_allclose(sk.axis_rotations[0], [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-15)


# --------------------------------------------------------------------------- AMC
def test_amc_values_in_dof_order(tiny):
    clip = read_amc(tiny[1], tiny[0])
    assert clip.n_frames == 2 and clip.frame_time == pytest.approx(1 / 120)
    np.testing.assert_array_equal(clip.values[1], [1.5, 2.5, 3.5, 10, 20, 30, 1, 2, 3, 45, 5])
    np.testing.assert_array_equal(clip.joint_values("shin"), [[90, 0], [45, 5]])
    assert read_amc(tiny[1], read_asf(tiny[0]), frame_rate=60).frame_time == pytest.approx(1 / 60)


def test_fk_tips_by_hand(tiny):
    """Frame 0: root at (1, 2, 3); hip tip +2 x; thigh tip -4 y; shin has C = Rz(90) and rx = 90.

    shin: L = Rx(90), C L C⁻¹ = a 90° turn about C x = y; its bone (0, -3, 0) lies on
    that axis, so the tip is 3 below the thigh tip.
    """
    clip = read_amc(tiny[1], tiny[0])
    p = joint_positions(clip)
    np.testing.assert_allclose(p[0], [[1, 2, 3], [3, 2, 3], [3, -2, 3], [3, -5, 3]], atol=1e-12)
    q = local_rotations(clip)[0, 3]
    np.testing.assert_allclose(np.abs(q), [np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0], atol=1e-12)


ASF_ERRORS = [
    ("length 0.45", "length -1", 6, "expected a positive factor in [1e-06, 1e+06], got -1.0"),
    ("length 0.45", "length 1e-320", 6, "expected a positive factor"),
    ("length 0.45", "length 4_5", 6, "'4_5' is not a plain decimal number"),
    ("angle deg", "angle grad", 7, "expected 'deg' or 'rad'"),
    ("  mass 1.0", "  weight 1.0", 5, "unknown entry 'weight'"),
    ("order TX TY TZ RZ RY RX", "order TX TY TZ RZ RY RW", 11, "expected tokens from"),
    ("order TX TY TZ RZ RY RX", "order TX TX TZ RZ RY RX", 11, "twice"),
    ("axis XYZ", "axis XYQ", 12, "axis order"),
    ("position 0 0 0", "position 0 0", 13, "expected 3 values"),
    ("direction 1 0 0", "direction 1 x 0", 19, "'x' is not a plain decimal number"),
    ("direction 1 0 0", "direction 1 inf 0", 19, "'inf' is not a plain decimal number"),
    ("direction 1 0 0", "direction 1e308 0 0", 19, "direction times length overflows"),
    ("direction 1 0 0", "direction 1e999 0 0", 19, "'1e999' is too large"),
    ("length 2\n", "length\n", 20, "expected 1 value"),
    ("axis 0 0 0  XYZ", "axis 0 0 XYZ", 21, "3 angles and an axis order"),
    ("dof rx rz", "dof rx rw", 29, "unknown dof 'rw'"),
    ("dof rx rz", "dof rx l", 29, "length dofs on bones are not supported"),
    ("dof rx rz", "dof rx rx", 29, "twice"),
    ("name thigh", "name hip", 35, "used twice"),
    ("name thigh", "name root", 35, "two roots"),
    ("     direction 0 -1 0\n     length 4", "     length 4", 33, "has no direction"),
    ("     name hip\n", "     name hip\n     colour red\n", 19, "unknown entry 'colour'"),
    ("hip thigh\n", "hip thigh knee\n", 47, "unknown bone 'knee'"),
    ("thigh shin\n", "thigh shin\n    hip shin\n", 49, "two parents"),
    ("    thigh shin\n", "", 48, "not attached"),
    (":hierarchy", ":hierarchies", 44, "unknown section"),
    (":units", ":units length", 4, "following lines"),
    (":version 1.10", ":version 1.10\n:root", 11, "second :root"),
    ("  end\n:hierarchy", ":hierarchy", 43, "has no 'end'"),
    ("root hip\n", "root hip\n  begin\n", 47, "unknown bone 'begin'"),
    ("     length 2\n", "     length 2\n     length 3\n", 21, "second 'length' entry"),
    ("   axis XYZ\n", "   axis XYZ\n   axis XYZ\n", 13, ":root has a second 'axis'"),
    ("  length 0.45\n", "  length 0.45\n  length 1\n", 7, ":units has a second 'length'"),
    ("     axis 0 0 0  XYZ\n", "", 16, "bone 'hip' has no axis"),
    ("    thigh shin\n", "    thigh shin\n    thigh shin\n", 49, "listed twice under 'thigh'"),
]


@pytest.mark.parametrize(("old", "new", "line", "message"), ASF_ERRORS, ids=[e[3] for e in ASF_ERRORS])
def test_asf_errors(tmp_path, old, new, line, message):
    assert old in ASF
    path = write(tmp_path, "bad.asf", ASF.replace(old, new, 1))
    with pytest.raises(MocapFormatError) as info:
        read_asf(path)
    assert message in info.value.reason
    assert info.value.path == str(path)
    assert info.value.line == line


@pytest.mark.parametrize(
    ("cut", "message"),
    [(":hierarchy", "no :hierarchy"), ("  end\n:hierarchy", "has no 'end'"), ("    thigh shin\n  end", "no 'end'"),
     (":root", "no :root")],
)  # fmt: skip
def test_truncated_asf(tmp_path, cut, message):
    with pytest.raises(MocapFormatError, match=message):
        read_asf(write(tmp_path, "t.asf", ASF[: ASF.index(cut)]))


def test_hierarchy_cycle(tmp_path):
    text = ASF.replace("root hip\n    hip thigh\n", "root hip\n    shin thigh\n")
    with pytest.raises(MocapFormatError, match="cycle"):
        read_asf(write(tmp_path, "c.asf", text))


AMC_ERRORS = [
    ("thigh 0 0 0\n", "thigh 0 0\n", 6, "bone 'thigh': expected 3 values"),
    ("thigh 0 0 0\n", "thigh 0 0 0 0\n", 6, "expected 3 values"),
    ("thigh 0 0 0\n", "knee 0 0 0\n", 6, "bone 'knee' is not in the skeleton"),
    ("thigh 0 0 0\n", "thigh 0 zero 0\n", 6, "frame 1, bone 'thigh': 'zero' is not a plain decimal number"),
    ("thigh 0 0 0\n", "thigh 0 nan 0\n", 6, "'nan' is not a plain decimal number"),
    ("thigh 0 0 0\n", "thigh 0 1_0 0\n", 6, "'1_0' is not a plain decimal number"),
    ("thigh 0 0 0\n", "thigh 0 1e999 0\n", 6, "'1e999' is too large"),
    ("thigh 0 0 0\n", "thigh 0 \u00b2 0\n", 6, "'\u00b2' is not a plain decimal number"),
    ("1\nroot", "\u00b2\nroot", 4, "expected a frame number before '\u00b2'"),  # isdigit(), yet no number
    ("thigh 0 0 0\n", "thigh 0 0 0\nthigh 0 0 0\n", 7, "appears twice"),
    ("thigh 0 0 0\n", "", 7, "has no values for ['thigh']"),
    ("2\n", "3\n", 8, "follows 1"),
    ("hip\n", "hip 4\n", 12, "expected 0 values"),
    ("1\nroot", "root", 4, "expected a frame number"),
    ("2\nroot", ":RADIANS\n2\nroot", 8, "after the first frame"),
]


@pytest.mark.parametrize(("old", "new", "line", "message"), AMC_ERRORS, ids=[e[3] for e in AMC_ERRORS])
def test_amc_errors(tiny, old, new, line, message):
    assert old in AMC
    amc = tiny[1]
    amc.write_text(AMC.replace(old, new, 1))
    with pytest.raises(MocapFormatError) as info:
        read_amc(amc, tiny[0])
    assert message in info.value.reason
    assert info.value.path == str(amc) and info.value.line == line


def test_amc_without_frames_or_cut_short(tiny):
    amc = tiny[1]
    amc.write_text(AMC[: AMC.index("1\n")])
    with pytest.raises(MocapFormatError, match="no frames"):
        read_amc(amc, tiny[0])
    amc.write_text(AMC[: AMC.index("shin 45")])  # frame 2 stops after its root line
    with pytest.raises(MocapFormatError, match=r"frame 2 \(line 8\) has no values for \['thigh', 'shin'\]"):
        read_amc(amc, tiny[0])


def test_bad_arguments(tiny):
    with pytest.raises(ValueError, match="frame_rate"):
        read_amc(tiny[1], tiny[0], frame_rate=0)
    with pytest.raises(ValueError, match="angle_unit"):
        read_amc(tiny[1], tiny[0], angle_unit="grad")


# --------------------------------------------------------------------------- finding the ASF
@pytest.mark.parametrize(
    ("files", "amc", "expected"),
    [(["07_01.asf", "07.asf", "x.asf"], "07_01.amc", "07_01.asf"), (["07.asf", "x.asf"], "07_01.amc", "07.asf"),
     (["walker.ASF"], "07_01.amc", "walker.ASF"), (["07.asf", "x.asf"], "07.amc", "07.asf")],
)  # fmt: skip
def test_find_asf(tmp_path, files, amc, expected):
    for name in files:
        (tmp_path / name).write_text("")
    assert find_asf(tmp_path / amc) == tmp_path / expected


def test_find_asf_says_what_it_tried(tmp_path):
    (tmp_path / "a.asf").write_text("")
    (tmp_path / "b.asf").write_text("")
    with pytest.raises(MocapFormatError, match=r"tried 07_01\.asf, 07\.asf, the only \.asf .* \(found 2\)"):
        find_asf(tmp_path / "07_01.amc")


# --------------------------------------------------------------------------- real files
REAL = {"02_01.amc": ("02.asf", 343), "07_01.amc": ("07.asf", 316), "07_02.amc": ("07.asf", 329),
        "backflip.amc": ("backflip.asf", 247), "pirouette.amc": ("pirouette.asf", 591)}  # fmt: skip


@pytest.mark.parametrize("amc", sorted(REAL))
def test_real_files(mocap_data, amc):
    folder = mocap_data / "asfamc"
    asf, frames = REAL[amc]
    assert find_asf(folder / amc) == folder / asf
    clip = read_amc(folder / amc, folder / asf)
    sk = clip.skeleton
    assert (clip.n_frames, sk.n_joints, sk.n_channels) == (frames, 31, 62)
    assert sk.joint_names[0] == "root"
    assert [n for n, c in zip(sk.joint_names, sk.channels, strict=True) if not c] == ["lhipjoint", "rhipjoint"]
    assert sk.metres_per_unit == pytest.approx(0.0254 / 0.45)
    assert set(sk.euler_sequences[1:]) <= {"", "x", "y", "xz", "yz", "xyz"}


def test_real_values_are_the_file_values(mocap_data):
    folder = mocap_data / "asfamc"
    clip = read_amc(folder / "02_01.amc", folder / "02.asf")
    np.testing.assert_array_equal(
        clip.joint_values("root")[0], [10.4194, 16.7048, -30.1003, -2.48972, -9.82194, -3.00914]
    )
    np.testing.assert_array_equal(clip.joint_values("lfemur")[0], [-28.0191, -1.02078, -20.1783])
    np.testing.assert_array_equal(clip.joint_values("lfoot")[0], [-12.1104, 13.478])


def _reference_tips(asf_path: Path, amc_path: Path, names: tuple[str, ...], every: int = 1) -> np.ndarray:
    """CMU forward kinematics written from the formulas with scipy, independent of the package.

    ``M = M_parent C L C⁻¹`` with ``C`` and ``L`` extrinsic XYZ rotations (``R = Rz Ry Rx``),
    ``tip = parent_tip + length · M direction``; root: translation and ``L``.
    """
    bones: dict[str, dict] = {}
    parent: dict[str, str] = {}
    section, cur = "", {}
    for raw in asf_path.read_text().splitlines():
        t = raw.split("#")[0].replace("(", " ").replace(")", " ").split()
        if not t:
            continue
        if t[0].startswith(":"):
            section = t[0]
        elif section == ":bonedata":
            if t[0] == "begin":
                cur = {"dof": []}
            elif t[0] == "end":
                bones[cur["name"]] = cur
            elif t[0] in ("name", "length"):
                cur[t[0]] = t[1] if t[0] == "name" else float(t[1])
            elif t[0] in ("direction", "axis"):
                cur[t[0]] = np.array([float(x) for x in t[1:4]])
            elif t[0] == "dof":
                cur["dof"] = t[1:]
        elif section == ":hierarchy" and t[0] not in ("begin", "end"):
            parent.update({c: t[0] for c in t[1:]})
    frames: list[dict[str, list[float]]] = []
    for raw in amc_path.read_text().splitlines():
        t = raw.split()
        if not t or t[0][0] in "#:":
            continue
        if len(t) == 1 and t[0].isdigit():
            frames.append({})
        else:
            frames[-1][t[0]] = [float(x) for x in t[1:]]
    frames = frames[::every]
    out = np.empty((len(frames), len(names), 3))
    for f, frame in enumerate(frames):
        rot = {"root": Rotation.from_euler("xyz", frame["root"][3:], degrees=True)}
        tip = {"root": np.array(frame["root"][:3])}
        pending = list(bones)
        while pending:
            for name in [b for b in pending if parent[b] in rot]:
                bone = bones[name]
                c = Rotation.from_euler("xyz", bone["axis"], degrees=True)
                angles = dict(zip(bone["dof"], frame.get(name, []), strict=True))
                local = Rotation.from_euler("xyz", [angles.get(k, 0.0) for k in ("rx", "ry", "rz")], degrees=True)
                rot[name] = rot[parent[name]] * c * local * c.inv()
                tip[name] = tip[parent[name]] + bone["length"] * rot[name].apply(bone["direction"])
                pending.remove(name)
        out[f] = [tip[n] for n in names]
    return out


@pytest.mark.parametrize(("asf", "amc"), [("02.asf", "02_01.amc"), ("backflip.asf", "backflip.amc")])
def test_fk_matches_independent_cmu_formulas(mocap_data, asf, amc):
    folder = mocap_data / "asfamc"
    clip = read_amc(folder / amc, folder / asf).subsample(8)
    ours = joint_positions(clip)
    ref = _reference_tips(folder / asf, folder / amc, clip.skeleton.joint_names, every=8)
    assert np.abs(ours - ref).max() < 1e-9


def test_overflowing_positions_are_an_error(tmp_path):
    """A root translation and a bone that are each finite, but whose sum is not: frame 2 (line 8) is named."""
    asf = write(
        tmp_path, "big.asf", ASF.replace("direction 1 0 0\n     length 2", "direction 1e300 0 0\n     length 1.5e8")
    )
    amc = write(tmp_path, "big.amc", AMC.replace("root 1.5 2.5 3.5 10 20 30", "root 1e308 2.5 3.5 0 0 0"))
    with pytest.raises(MocapFormatError, match=r"frame 1: the position of 'hip' is not finite") as info:
        read_amc(amc, asf)
    assert info.value.line == 8 and info.value.path == str(amc)
    read_amc(write(tmp_path, "ok.amc", AMC), asf)  # frame 0 alone is far from overflowing


def test_non_ascii_frame_number_names_file_and_line(tmp_path, tiny):
    """A Latin-1 byte such as 0xB2 ('²', which str.isdigit accepts) where a frame number belongs."""
    amc = tmp_path / "flip.amc"
    amc.write_bytes(AMC.replace("\n2\n", "\n\xb2\n").encode("latin-1"))
    with pytest.raises(MocapFormatError, match="'\u00b2' is neither a frame number .ASCII digits. nor a bone") as info:
        read_amc(amc, tiny[0])
    assert info.value.path == str(amc) and info.value.line == 8


def test_deep_hierarchy_sorts_in_n_log_n(tmp_path):
    """5,000 bones listed children first: placing parents first used to rescan every bone per bone."""
    n = 5000
    bones = "".join(
        f"  begin\n     id {k}\n     name b{k}\n     direction 0 1 0\n     length 1\n     axis 0 0 0 XYZ\n"
        f"    dof rx\n  end\n"
        for k in reversed(range(n))
    )
    links = "".join(f"    b{k} b{k + 1}\n" for k in range(n - 1))
    text = ASF.split(":bonedata")[0] + ":bonedata\n" + bones + f":hierarchy\n  begin\n    root b0\n{links}  end\n"
    start = time.perf_counter()
    sk = read_asf(write(tmp_path, "deep.asf", text))
    assert time.perf_counter() - start < 10.0
    assert sk.joint_names[:3] == ("root", "b0", "b1") and sk.parents[-1] == n - 1

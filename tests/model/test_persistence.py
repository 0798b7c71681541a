"""Model files: round trips, and hostile archives that must fail with ModelFileError in bounded memory."""

from __future__ import annotations

import io
import json
import resource
import zipfile
from pathlib import Path

import numpy as np
import pytest

import mocap_gpdm.model.persistence as persistence
from mocap_gpdm.model.gpdm import GPDM
from mocap_gpdm.model.persistence import ModelFileError, load_gpdm, save_gpdm


@pytest.fixture(scope="module")
def model_file(tmp_path_factory) -> Path:
    t = np.linspace(0, 4 * np.pi, 24)
    Y = np.stack([np.sin(t), np.cos(t), 0.5 * np.sin(2 * t)], axis=1)
    model = GPDM("euclidean").fit(Y, max_iter=5)
    return save_gpdm(model, tmp_path_factory.mktemp("model") / "model.npz", extra={"note": "test"})


def members(path: Path) -> dict[str, bytes]:
    """The raw ``.npy`` bytes of every member of an ``.npz`` archive."""
    with zipfile.ZipFile(path) as z:
        return {info.filename: z.read(info) for info in z.infolist()}


def npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asanyarray(array), allow_pickle=True)
    return buf.getvalue()


def write_zip(path: Path, parts: dict[str, bytes], compression: int = zipfile.ZIP_STORED) -> Path:
    with zipfile.ZipFile(path, "w", compression=compression) as z:
        for name, data in parts.items():
            z.writestr(name, data)
    return path


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_round_trip(model_file):
    model, extra, arrays = load_gpdm(model_file)
    again, _, _ = load_gpdm(save_gpdm(model, model_file.with_name("again.npz"), extra=extra))
    assert extra == {"note": "test"} and arrays == {}
    np.testing.assert_array_equal(again.reconstruct(), model.reconstruct())
    assert model.params_.flags.writeable  # arrays are copies, not views of the read buffer


def test_fortran_ordered_arrays_read_back(model_file, tmp_path):
    parts = members(model_file)
    yn = np.load(io.BytesIO(parts["Yn.npy"]))
    parts["Yn.npy"] = npy(np.asfortranarray(yn))
    model, _, _ = load_gpdm(write_zip(tmp_path / "fortran.npz", parts))
    np.testing.assert_array_equal(model._Yn, yn)


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.5, 0.9, 0.999])
def test_truncated_file(model_file, tmp_path, fraction):
    """A truncated model file used to raise zipfile.BadZipFile."""
    data = model_file.read_bytes()
    bad = tmp_path / "cut.npz"
    bad.write_bytes(data[: int(fraction * len(data))])
    with pytest.raises(ModelFileError, match=r"cut.npz: (not a mocap_gpdm model file|damaged model file)"):
        load_gpdm(bad)


def test_every_damaged_byte_is_a_model_file_error_or_loads(model_file, tmp_path):
    """Seeded byte damage: a ModelFileError, or (damage where nothing is read) the model."""
    data = model_file.read_bytes()
    rng = np.random.default_rng(3)
    bad = tmp_path / "bad.npz"
    errors = 0
    for _ in range(60):
        damaged = bytearray(data)
        for i in rng.integers(0, len(data), 2):
            damaged[i] ^= int(rng.integers(1, 256))
        bad.write_bytes(bytes(damaged))
        try:
            load_gpdm(bad)
        except ModelFileError as exc:
            errors += 1
            assert "bad.npz" in str(exc)
    assert errors > 30


def test_a_folder(tmp_path):
    (tmp_path / "model.npz").mkdir()
    with pytest.raises(ModelFileError, match="is a folder, not a model file"):
        load_gpdm(tmp_path / "model.npz")


def test_zip_bomb_is_refused_before_decompressing(model_file, tmp_path, monkeypatch):
    """A 40 MB array of zeros deflates to about 40 kB; with a 1 MB limit it is refused unread."""
    parts = members(model_file)
    parts["extra/zeros.npy"] = npy(np.zeros(5_000_000))
    bomb = write_zip(tmp_path / "bomb.npz", parts, zipfile.ZIP_DEFLATED)
    assert bomb.stat().st_size < 200_000
    monkeypatch.setattr(persistence, "MAX_ARRAY_BYTES", 2**20)
    before = peak_rss_mb()
    with pytest.raises(ModelFileError, match=r"array 'extra/zeros.npy' declares 40000128 bytes \(at most 1048576\)"):
        load_gpdm(bomb)
    assert peak_rss_mb() - before < 30
    monkeypatch.setattr(persistence, "MAX_TOTAL_BYTES", 2**20)
    with pytest.raises(ModelFileError, match="the archive declares .* bytes of arrays"):
        load_gpdm(bomb)


def test_header_shape_must_match_the_declared_size(model_file, tmp_path):
    """An .npy header claiming 8 GB in a member that declares 80 bytes."""
    parts = members(model_file)
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": (10**9,)})
    parts["extra/huge.npy"] = buf.getvalue() + bytes(80)
    with pytest.raises(ModelFileError, match=r"array 'extra/huge.npy' of shape \(1000000000,\) .* needs 8000000000"):
        load_gpdm(write_zip(tmp_path / "huge.npz", parts))


def test_a_stream_longer_than_declared_is_not_read_past_its_size(model_file, tmp_path):
    """The central directory declares fewer bytes than the member's stream holds: refused, nothing more read."""
    parts = members(model_file)
    parts["extra/zeros.npy"] = npy(np.zeros(2_000_000))
    path = write_zip(tmp_path / "long.npz", parts, zipfile.ZIP_DEFLATED)
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("extra/zeros.npy")
    entry = data.index(b"extra/zeros.npy", data.index(b"PK\x01\x02")) - 46  # its central directory entry
    assert data[entry : entry + 4] == b"PK\x01\x02"
    assert int.from_bytes(data[entry + 24 : entry + 28], "little") == info.file_size
    data[entry + 24 : entry + 28] = (info.file_size // 2).to_bytes(4, "little")
    path.write_bytes(bytes(data))
    with pytest.raises(ModelFileError, match="long.npz: (damaged model file|array 'extra/zeros.npy')"):
        load_gpdm(path)


def test_deeply_nested_metadata(model_file, tmp_path):
    """100,000 nested brackets used to raise RecursionError from json.loads."""
    parts = members(model_file)
    parts["meta.npy"] = npy(np.array("[" * 100_000 + "]" * 100_000))
    with pytest.raises(ModelFileError, match="metadata nests 100000 levels deep, at most 64"):
        load_gpdm(write_zip(tmp_path / "deep.npz", parts))


def test_moderately_nested_extra_metadata_loads(model_file, tmp_path):
    model, _, _ = load_gpdm(model_file)
    nested: list = []
    for _ in range(40):
        nested = [nested]
    _, extra, _ = load_gpdm(save_gpdm(model, tmp_path / "nested.npz", extra={"deep": nested, "s": "[[[[{{{{"}))
    assert extra["deep"] == nested and extra["s"] == "[[[[{{{{"


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [("extra/objects.npy", np.array([{"a": 1}], dtype=object), "numbers or text only; no pickles"),
     ("meta.npy", np.array(["a", "b"]), "no model metadata"),
     ("meta.npy", np.array("[1, 2]"), "a JSON list, not an object"),
     ("meta.npy", np.array("{not json"), "no model metadata")],
)  # fmt: skip
def test_wrong_members(model_file, tmp_path, name, value, message):
    parts = members(model_file)
    parts[name] = npy(value)
    with pytest.raises(ModelFileError, match=message):
        load_gpdm(write_zip(tmp_path / "wrong.npz", parts))


def test_other_zip_members_and_compressions(model_file, tmp_path):
    parts = members(model_file)
    with pytest.raises(ModelFileError, match="member 'notes.txt' is not an array"):
        load_gpdm(write_zip(tmp_path / "txt.npz", {**parts, "notes.txt": b"hello"}))
    with pytest.raises(ModelFileError, match="uses zip compression 12 \\(stored or deflated only\\)"):
        load_gpdm(write_zip(tmp_path / "bz2.npz", parts, zipfile.ZIP_BZIP2))


def test_too_many_frames(model_file, monkeypatch):
    monkeypatch.setattr(persistence, "MAX_MODEL_FRAMES", 10)
    with pytest.raises(ModelFileError, match="a model of 24 latent frames; at most 10 are loaded"):
        load_gpdm(model_file)


def test_a_sparse_model_has_its_own_frame_limit(tmp_path, monkeypatch):
    rng = np.random.default_rng(3)
    Y = np.cumsum(rng.normal(size=(30, 4)), axis=0)
    path = save_gpdm(GPDM("euclidean", inducing=6).fit(Y, max_iter=5), tmp_path / "sparse.npz")
    monkeypatch.setattr(persistence, "MAX_MODEL_FRAMES", 10)  # an exact model of 30 frames would be refused
    assert load_gpdm(path)[0].solver == "inducing"
    monkeypatch.setattr(persistence, "MAX_SPARSE_MODEL_FRAMES", 10)
    with pytest.raises(ModelFileError, match="at most 10 are loaded .a sparse GPDM"):
        load_gpdm(path)


def test_meta_must_be_a_model(model_file, tmp_path):
    parts = members(model_file)
    meta = json.loads(str(np.load(io.BytesIO(parts["meta.npy"]))))
    meta["extra"] = [1, 2]
    parts["meta.npy"] = npy(np.array(json.dumps(meta)))
    with pytest.raises(ModelFileError, match="the extra metadata is a list, not a dict"):
        load_gpdm(write_zip(tmp_path / "extra.npz", parts))

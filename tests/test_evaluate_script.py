"""scripts/evaluate_gpdm.py: origin placement, model specs, aggregation and the tables (DESIGN.md §10)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ev():
    spec = importlib.util.spec_from_file_location("evaluate_gpdm", ROOT / "scripts" / "evaluate_gpdm.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["evaluate_gpdm"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("evaluate_gpdm", None)


def test_frames_for_horizons_at_60_and_30_hz(ev):
    assert [ev.frames_for(h, 2, 1 / 120) for h in ev.HORIZONS] == [6, 15, 30, 60]
    assert [ev.frames_for(h, 4, 0.008333) for h in ev.HORIZONS] == [3, 8, 15, 30]
    assert ev.frames_for(0.25, 2, 0.0083333) == 15


def test_origins_spread_evenly_where_context_and_horizon_fit(ev):
    # 100 frames, every 2: 50 thinned; context 5, horizon 10: thinned origins 5..40
    ks = ev.place_origins(100, 2, context=5, horizon=10)
    assert ks == [10, 28, 46, 62, 80]  # thinned 5, 14, 23, 31, 40 (rounded half up)
    assert all(k % 2 == 0 for k in ks)
    assert ks[0] // 2 == 5 and ks[-1] // 2 + 10 == 50  # the last forecast frame is the clip's last
    # odd frame count: ceil(101 / 2) = 51 thinned frames
    assert ev.place_origins(101, 2, 5, 10)[-1] == 2 * 41


def test_origins_of_a_held_out_tail_and_too_long_horizons(ev):
    # 130 thinned frames (260 at every 1... here every 2 of 260), 80 % training: first held-out frame 104
    first = int(round(130 * 0.8))
    ks = ev.place_origins(260, 2, context=15, horizon=15, first=first)
    assert ks[0] == 2 * 104 and ks[-1] == 2 * (130 - 15) and len(ks) == 5
    assert ev.place_origins(260, 2, context=15, horizon=30, first=first) == []  # 26 held-out frames < 30
    # fewer valid frames than origins: every valid frame once
    assert ev.place_origins(20, 1, context=4, horizon=14) == [4, 5, 6]
    assert ev.place_origins(20, 1, context=4, horizon=17) == []
    assert ev.place_origins(20, 1, context=4, horizon=16) == [4]
    with pytest.raises(ValueError):
        ev.place_origins(20, 1, context=4, horizon=0)


def test_origin_plan_per_horizon_and_shared(ev):
    plan = ev.origin_plan(260, 2, 1 / 120, first=104, share=False)
    assert set(plan) == set(ev.HORIZONS)
    assert len(plan[0.1]) == 5 and len(plan[0.25]) == 5 and plan[0.5] == [] and plan[1.0] == []
    assert plan[0.1][0] == plan[0.25][0] == 208 and plan[0.1][-1] == 2 * (130 - 6)
    # the context alone bounds a new-sequence clip's first origin: 15 frames at 60 Hz
    plan = ev.origin_plan(329, 2, 1 / 120, share=False)
    assert plan[1.0][0] == 30 and plan[1.0][-1] == 2 * (165 - 60) and plan[0.1][-1] == 2 * (165 - 6)
    # shared: the longest horizon with all five origins lends them to the shorter ones
    shared = ev.origin_plan(329, 2, 1 / 120)
    assert all(shared[h] == plan[1.0] for h in ev.HORIZONS)
    # demo clip (158 thinned frames, 126 training): 0.5 s has only 3 valid origins, 0.25 s has five
    shared = ev.origin_plan(316, 2, 1 / 120, first=126)
    per = ev.origin_plan(316, 2, 1 / 120, first=126, share=False)
    assert shared[1.0] == [] and shared[0.5] == per[0.5] == [252, 254, 256]
    assert shared[0.25] == shared[0.1] == per[0.25] and len(per[0.25]) == 5
    assert len(set().union(*shared.values())) == 7 < len(set().union(*per.values()))


def test_model_specs(ev):
    s = ev.parse_model_spec("se3")
    assert (s.latent, s.kernel, s.options, s.name) == ("se3", None, (), "se3")
    s = ev.parse_model_spec("se3:mag+order=2+balanced+features=quaternion+scale=0.5+fixed=false")
    assert s.kernel == "mag"
    assert dict(s.options) == {"order": 2, "balanced": True, "features": "quaternion", "scale": 0.5, "fixed": False}
    assert s.name == "se3:mag+balanced+features=quaternion+fixed=false+order=2+scale=0.5"
    assert ev.parse_model_spec(s.name) == s  # canonical names parse back to the same spec
    assert s.train_kwargs() == {"latent": "se3", "kernel": "mag", "balanced": True, "features": "quaternion",
                                "fixed": False, "order": 2, "scale": 0.5}  # fmt: skip
    assert isinstance(dict(ev.parse_model_spec("euclidean+order=2").options)["order"], int)
    for bad in ("", ":mag", "se3:", "se3+", "se3+order=", "se3+order=1+order=2"):
        with pytest.raises(ValueError):
            ev.parse_model_spec(bad)


def test_experiments(ev):
    names = [e.name for e in ev.all_experiments()]
    assert len(names) == len(set(names)) == 10 + 1 + 6
    folds = ev.select_experiments(["new/xia-loo"])
    assert len(folds) == 6 and all(len(e.train) == 5 and e.test not in e.train for e in folds)
    assert {e.test for e in folds} == {f"xia/{n}" for n in ev.XIA}
    assert all(e.every == 4 and e.holdout == 0 and e.group == ev.LOO_GROUP for e in folds)
    (e,) = ev.select_experiments(["new/07_02"])
    assert e.train == ("07_01",) and e.every == 2
    assert [e.name for e in ev.select_experiments(None, quick=True)] == list(ev.QUICK_EXPERIMENTS)
    with pytest.raises(ValueError):
        ev.select_experiments(["continue/nope"])


def _cell(task, test, group, model, seed, origin, h, value, root=1.0):
    return {"task": task, "test": test, "group": group, "model": model, "seed": seed, "origin": origin,
            "horizon_s": h, "frames": 6, "mpjpe_mm": value, "root_mm": root}  # fmt: skip


def test_summarise_mean_sd_and_seed_spread(ev):
    cells = [_cell("continue", "c", "c", "se3", s, k, 0.1, v)
             for s, vals in ((0, (10.0, 12.0)), (1, (14.0, 16.0)), (2, (18.0, 20.0)))
             for k, v in zip((100, 110), vals, strict=True)]  # fmt: skip
    r = ev.summarise(cells)
    assert r["mean"] == pytest.approx(15.0)
    assert r["sd"] == pytest.approx(3.7416573867739413)  # sample sd of 10, 12, ..., 20
    assert r["seed_means"] == pytest.approx([11.0, 15.0, 19.0])
    assert r["seed_sd"] == pytest.approx(4.0) and r["seed_ratio"] == pytest.approx(4.0 / 15.0)
    assert (r["n_origins"], r["n_seeds"], r["n_cells"], r["n_folds"]) == (2, 3, 6, 1)
    one = ev.summarise(cells[:1])
    assert one["mean"] == 10.0 and one["sd"] is None and one["seed_sd"] is None
    assert ev.summarise([])["mean"] is None


def test_summarise_weights_folds_equally(ev):
    # fold a: one origin of 10 mm, fold b: three origins of 30 mm → mean of fold means 20, not 25
    cells = [_cell("new", "a", "g", "se3", 0, 0, 0.5, 10.0)]
    cells += [_cell("new", "b", "g", "se3", 0, k, 0.5, 30.0) for k in (0, 4, 8)]
    cells += [_cell("new", "a", "g", "se3", 1, 0, 0.5, 14.0)]
    cells += [_cell("new", "b", "g", "se3", 1, k, 0.5, 34.0) for k in (0, 4, 8)]
    r = ev.summarise(cells)
    assert r["mean"] == pytest.approx(22.0)
    assert r["seed_means"] == pytest.approx([20.0, 24.0])
    assert (r["n_origins"], r["n_folds"], r["n_seeds"]) == (4, 2, 2)


def test_aggregate_rows_and_markdown(ev):
    cells = []
    for s in (0, 1):
        for k in (30, 60):
            cells.append(_cell("new", "07_02", "07_02", "se3", s, k, 0.25, 12.0 + s + k / 30))
            cells.append(_cell("new", "07_02", "07_02", "euclidean", s, k, 0.25, 20.0 + s))
            for fold in ("xia/a", "xia/b"):
                cells.append(_cell("new", fold, ev.LOO_GROUP, "se3", s, k, 0.25, 30.0 + s))
    for k in (30, 60):
        cells.append(_cell("new", "07_02", "07_02", "baseline:nearest_neighbour", None, k, 0.25, 12.0))
        cells.append(_cell("new", "07_02", "07_02", "baseline:freeze", None, k, 0.25, 50.0))
        for fold in ("xia/a", "xia/b"):
            cells.append(_cell("new", fold, ev.LOO_GROUP, "baseline:nearest_neighbour", None, k, 0.25, 25.0))
    rows = ev.aggregate(cells)
    idx = {(r["row"], r["fold_of"], r["model"], r["horizon_s"]): r for r in rows}
    se3 = idx[("07_02", None, "se3", 0.25)]
    assert se3["mpjpe_mean"] == pytest.approx(14.0) and se3["mpjpe_n_origins"] == 2 and se3["mpjpe_n_seeds"] == 2
    assert idx[("07_02", None, "se3", 0.5)]["mpjpe_mean"] is None  # a horizon without cells is n/a
    assert idx[(ev.LOO_GROUP, None, "se3", 0.25)]["mpjpe_n_folds"] == 2
    assert idx[("xia/a", ev.LOO_GROUP, "se3", 0.25)]["mpjpe_n_origins"] == 2
    assert idx[("07_02", None, "baseline:nearest_neighbour", 0.25)]["mpjpe_seed_sd"] is None
    meta = {"command": "python scripts/evaluate_gpdm.py --x", "machine": "m", "commit": "abc",
            "models": ["se3", "euclidean"], "settings": {"iters": 5, "context": 0.25, "horizons": list(ev.HORIZONS),
                                                         "max_origins": 5, "seeds": 2}}  # fmt: skip
    fits = [
        {"model": "se3", "task": "new", "converged": True, "iterations": 10, "seconds": 1.0, "forecast_seconds": 0.5}
    ]
    md = ev.markdown(rows, fits, meta)
    assert "`python scripts/evaluate_gpdm.py --x`" in md
    assert "Where replay still wins" in md and "07_02 at 0.25 s (12.0 vs 14.0 mm)" in md
    assert "xia (leave-one-out) at 0.25 s (25.0 vs 30.5 mm)" in md
    assert "**12.0 ± 0.0**" in md  # the best of its row group is bold
    assert "| 07_02 | se3 | n/a | 14.0 ± 0.8 | n/a | n/a | 0 · 2 · 0 · 0 |" in md
    assert "new sequence 07_02, 0.25 s: se3 14.0 mm vs replay 12.0 mm (≤ replay: **missed**)" in md
    json.dumps(rows)  # the rows are JSON-able as they are


def test_root_error_is_aligned_at_the_last_context_root(ev):
    import numpy as np

    from mocap_gpdm.io import demo_clip_path, load_clip
    from mocap_gpdm.kinematics import joint_positions

    clip = load_clip(demo_clip_path()).subsample(2, 0, 40)
    ref = joint_positions(clip)[0, 0]
    assert np.allclose(ev.root_error_per_frame(clip, clip, ref), 0.0)
    assert clip.skeleton.channels[0][0] == "Xposition"  # the first value column moves the root along x
    values = clip.values.copy()
    values[:, 0] += 0.001 / clip.skeleton.metres_per_unit  # 1 mm
    err = ev.root_error_per_frame(clip.with_values(values), clip, ref)
    assert np.allclose(err, 1.0)


def test_a_tiny_run_writes_both_files_and_resumes(ev, mocap_data, tmp_path, capsys):
    # the smallest clip of the benchmark (27 frames at 30 Hz), one model, a few iterations
    argv = ["--data", str(mocap_data), "--out", str(tmp_path), "--experiments", "continue/xia/depressed_18_000",
            "--models", "euclidean", "--seeds", "1", "--iters", "10", "--jobs", "1"]  # fmt: skip
    assert ev.main(argv) == 0
    doc = json.loads((tmp_path / "results.json").read_text(encoding="utf-8"))
    (fit,) = doc["fits"]
    assert (fit["task"], fit["test"], fit["model"], fit["seed"]) == ("continue", "xia/depressed_18_000", "euclidean", 0)
    assert fit["context_frames"] == 8 and fit["origins"]["0.1"] and fit["origins"]["1"] == []
    n_train = int(round(27 * 0.8))
    assert all(k >= 4 * n_train and k % 4 == 0 for k in fit["origins"]["0.1"])  # inside the held-out tail
    assert {c["model"] for c in doc["baseline_cells"]} == {f"baseline:{b}" for b in ev.BASELINES}
    for c in doc["cells"]:
        assert c["mpjpe_mm"] > 0 and c["root_mm"] >= 0 and {"seconds", "iterations", "converged", "objective"} <= set(c)
    md = (tmp_path / "results.md").read_text(encoding="utf-8")
    assert "## (a) Continue a clip: MPJPE (mm)" in md and "| xia/depressed_18_000 | euclidean |" in md
    capsys.readouterr()
    assert ev.main([*argv, "--resume"]) == 0
    assert "kept 1 fits" in capsys.readouterr().out
    again = json.loads((tmp_path / "results.json").read_text(encoding="utf-8"))
    assert again["rows"] == doc["rows"] and again["fits"] == doc["fits"]


def test_unknown_model_options_are_a_clear_error(ev, capsys):
    with pytest.raises(SystemExit):
        ev.parse_args(["--models", "se3+bogus=1", "--experiments", "continue/07_01"])
    assert "train_on_clips takes no option bogus" in capsys.readouterr().err


def test_baselines_shown_are_those_of_the_first_models_encoding(ev, tmp_path):
    meta = {"models": ["se3", "se3+features=quaternion"], "command": "c", "settings": {"horizons": [0.1]}}
    results = ev.Results(tmp_path, meta)
    for model, enc, cv in (("se3+features=quaternion", "q", 9.0), ("se3", "e", 7.0), ("se3", "e", 7.0)):
        fit = {"task": "new", "test": "07_02", "model": model, "seed": 0 if cv == 9.0 else len(results.fits),
               "encoding": {"k": enc}}  # fmt: skip
        base = [{**_cell("new", "07_02", "07_02", "baseline:constant_velocity", None, 30, 0.1, cv),
                 "encoding": ev.encoding_key(fit["encoding"])}]  # fmt: skip
        results.add({"fit": fit, "cells": [], "baselines": base})
    (shown,) = results.baseline_cells()
    assert shown["mpjpe_mm"] == 7.0 and results.spread == 0.0
    assert results.encoding_difference() == pytest.approx(2.0)

"""Tracks: built-in layouts, importers, speed profile, and every bad-input case."""

import json

import numpy as np
import pytest

from asnmpc.errors import UserError
from asnmpc.track.library import TrackLibrary
from asnmpc.track.speed_profile import speed_profile
from asnmpc.track.store import make_track

BUILTIN = ("monteblanco", "monteblanco-synth", "modena", "lvms", "circle", "oval")
LAYOUTS = BUILTIN[1:]  # the project's own layouts, whose speed is computed (monteblanco's is the race line's)


@pytest.fixture
def lib(tmp_path):
    return TrackLibrary(tmp_path / "user")


def test_builtin_tracks_listed(lib):
    assert set(BUILTIN) <= set(lib.names())


def test_analytic_lengths(lib, ggv):
    assert lib.load("circle", ggv).length == pytest.approx(2 * np.pi * 100, rel=1e-3)
    assert lib.load("oval", ggv).length == pytest.approx(600 + 100 * np.pi, rel=1e-3)


def test_circle_speed_is_lateral_limit_or_top_speed(lib, ggv):
    t = lib.load("circle", ggv, v_top=50.0)
    assert np.allclose(t.v_ref, np.sqrt(ggv.ay_max * 100.0), rtol=1e-3)
    assert np.allclose(t.kappa, 0.01, rtol=1e-3)


@pytest.mark.parametrize("name", LAYOUTS)
def test_speed_profile_respects_ggv_and_closes(lib, ggv, name):
    t = lib.load(name, ggv)
    a_lat = t.v_ref**2 * t.kappa
    h = ggv.h(t.a_ref, a_lat, t.v_ref)
    assert np.max(h) <= 1.02
    assert t.v_ref.max() <= (37.5 + 1e-9)
    # a_ref uses the step from the last point to the first, so h above covers the wrap; and more
    # laps of passes change nothing: the profile has converged around the closed lap.
    again = speed_profile(t.ds, t.kappa, ggv, t.v_max, laps=6)
    assert np.allclose(again, t.v_ref, atol=1e-9)


def test_a_kept_speed_profile_is_the_one_computed_afresh(lib, ggv):
    """The profiles a process keeps: a copy each time, and a line with another ggv or top speed gets its own."""
    import dataclasses

    from asnmpc.track.speed_profile import _profile
    from asnmpc.vehicle.ggv import Ggv

    t = lib.load("oval", ggv)
    first = speed_profile(t.ds, t.kappa, ggv, 37.5)
    first[:] = 0.0  # a caller's change stays its own
    kept = speed_profile(t.ds, t.kappa, ggv, 37.5)
    _profile.cache_clear()
    np.testing.assert_array_equal(kept, speed_profile(t.ds, t.kappa, ggv, 37.5))
    slower = Ggv(dataclasses.replace(ggv.p, ay_max_mps2=0.5 * ggv.p.ay_max_mps2))
    slow = speed_profile(t.ds, t.kappa, slower, 37.5)
    assert np.all(slow <= kept + 1e-12) and np.any(slow < kept - 1.0)
    assert speed_profile(t.ds, t.kappa, ggv, 20.0).max() <= 20.0 < kept.max()


def test_modelled_tracks_have_their_features(lib, ggv):
    mb, mo, lv = (lib.load(n, ggv) for n in ("monteblanco-synth", "modena", "lvms"))
    assert mb.v_max == pytest.approx(37.5) and mo.v_max == pytest.approx(37.5)
    assert lv.v_max == pytest.approx(28.0)
    assert 1.0 / np.abs(mb.kappa).max() == pytest.approx(15.4, abs=1.0)  # hairpin arc 15.41 m
    assert 1.0 / np.abs(lv.kappa).max() == pytest.approx(21.6, abs=1.0)  # arcs 21.62 m
    w = mb.w_left + mb.w_right
    assert w.min() >= 9.0 - 1e-6 and w.max() <= 15.0 + 1e-6


def test_builtin_monteblanco_is_the_tum_line_converted(lib, ggv, shared_dir):
    """The shipped ``monteblanco`` equals the importer's conversion of the TUM-CONTROL files (to its 0.1 mm rounding)."""
    from asnmpc.track.importers import import_tum_control

    ref = import_tum_control(shared_dir / "track_monteblanco.json", shared_dir / "reftraj_monteblanco_edgar.json")
    t = lib.load("monteblanco", ggv)
    for key, got in (("x", t.x), ("y", t.y), ("w_left", t.w_left), ("w_right", t.w_right), ("v", t.v_ref)):
        np.testing.assert_allclose(got, ref[key], rtol=0, atol=6e-5, err_msg=key)
    assert t.length == pytest.approx(2377.0, rel=0.01) and t.v_max == pytest.approx(37.5)
    notice = (lib.builtin_dir / "NOTICE.md").read_text()
    assert "TUM-CONTROL" in notice and "LGPL-3.0" in notice and "monteblanco.yaml" in notice


def test_import_shared_monteblanco(lib, ggv, shared_dir):
    dest = lib.import_file(shared_dir / "track_monteblanco.json", "mb_real", ggv, shared_dir / "reftraj_monteblanco_edgar.json")
    assert dest.is_file()
    t = lib.load("mb_real", ggv)
    assert t.length == pytest.approx(2377.0, rel=0.01)
    assert t.v_max == pytest.approx(37.5)
    assert t.lap_time == pytest.approx(108.0, rel=0.02)
    w = t.w_left + t.w_right
    assert 8.0 < w.min() and w.max() < 16.0


def test_import_centreline_only_computes_speed(lib, ggv, shared_dir):
    lib.import_file(shared_dir / "track_monteblanco.json", "mb_centre", ggv)
    t = lib.load("mb_centre", ggv)
    assert t.length == pytest.approx(2377.0, rel=0.01)
    assert t.v_max == pytest.approx(37.5)


def test_tumftm_csv_roundtrip(lib, ggv, tmp_path):
    phi = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    rows = "\n".join(f"{80*np.cos(p):.4f},{80*np.sin(p):.4f},4.0,5.0" for p in phi)
    f = tmp_path / "ring.csv"
    f.write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + rows + "\n")
    lib.import_file(f, "ring", ggv)
    t = lib.load("ring", ggv)
    assert t.length == pytest.approx(2 * np.pi * 80, rel=1e-3)
    assert np.allclose(t.w_left, 5.0) and np.allclose(t.w_right, 4.0)
    assert lib.load(str(f), ggv).length == pytest.approx(t.length)


def _tum_files(tmp_path, **changes):
    phi = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    data = {
        "X": list(100 * np.cos(phi)), "Y": list(100 * np.sin(phi)),
        "X_i": list(94 * np.cos(phi)), "Y_i": list(94 * np.sin(phi)),
        "X_o": list(106 * np.cos(phi)), "Y_o": list(106 * np.sin(phi)),
    }
    data.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        del data[k]
    f = tmp_path / "track_bad.json"
    f.write_text(json.dumps(data).replace("NaN", "NaN"))
    return f


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"X_o": None}, "missing keys X_o"),
        ({"Y": [0.0] * 99}, "different lengths"),
        ({"X": [float("nan")] + [100.0] * 99}, "non-finite"),
        ({"X": [0.0, 1.0, 2.0], "Y": [0.0, 1.0, 0.0]}, "at least"),
        ({"X": list(np.linspace(0, 990, 100)), "Y": [0.0] * 100}, "unclosed loop"),
    ],
)
def test_bad_tum_file_is_one_clear_error(lib, ggv, tmp_path, changes, message):
    f = _tum_files(tmp_path, **changes)
    with pytest.raises(UserError, match=message) as e:
        lib.import_file(f, "bad", ggv)
    assert str(f) in str(e.value) or "track_bad" in str(e.value)
    assert not (lib.user_dir / "bad.yaml").exists()


def test_good_synthetic_tum_file_imports(lib, ggv, tmp_path):
    lib.import_file(_tum_files(tmp_path), "ok", ggv)
    t = lib.load("ok", ggv)
    assert np.allclose(t.w_left, 6.0, atol=0.05) and np.allclose(t.w_right, 6.0, atol=0.05)


def test_negative_width_rejected(ggv):
    phi = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    w = np.full(50, 3.0)
    w[7] = -1.0
    with pytest.raises(UserError, match="negative width"):
        make_track("neg", {"x": np.cos(phi) * 50, "y": np.sin(phi) * 50, "w_left": w, "w_right": np.full(50, 3.0)}, ggv, None)


def test_malformed_yaml_and_unclosed_layout(lib, ggv, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nlayout: [unclosed\n")
    with pytest.raises(UserError, match="not valid YAML"):
        lib.load(str(bad), ggv)
    open_loop = tmp_path / "open.yaml"
    open_loop.write_text("name: open\nlayout:\n  segments:\n    - {straight: 100}\n    - {arc: 20, angle: 180}\n    - {straight: 90}\n    - {arc: 20, angle: 180}\n")
    with pytest.raises(UserError, match="unclosed loop"):
        lib.load(str(open_loop), ggv)


def test_unknown_track_lists_known(lib, ggv):
    with pytest.raises(UserError, match="unknown track 'nowhere'.*monteblanco"):
        lib.load("nowhere", ggv)


def test_missing_import_file(lib, ggv, tmp_path):
    with pytest.raises(UserError, match="not found"):
        lib.import_file(tmp_path / "none.json", "x", ggv)


@pytest.mark.parametrize("name", ["oval", "modena"])
def test_fields_at_is_np_interp_over_the_closed_lap(lib, ggv, name):
    """Several fields at once give, bit for bit, numpy's interpolation of each over the closed lap at random arc
    lengths over several laps (the yaw gaining its turn per lap), at the points, at multiples of the lap length
    and just below them; a scalar gives one value per field and an array its own shape."""
    track = lib.load(name, ggv)
    L = track.length
    rng = np.random.default_rng(1)
    s = np.concatenate([rng.uniform(-3 * L, 5 * L, 5000), track.s, track.s + 2 * L, L * np.arange(-2, 4), np.nextafter(L, 0) * np.arange(1, 4)])
    names = ("x", "y", "yaw", "v_ref", "w_left", "w_right", "kappa", "a_ref")

    def interp(field, q):
        values, turn = getattr(track, field), track.yaw_per_lap if field == "yaw" else 0.0
        laps = np.floor(q / L)
        return np.interp(q - laps * L, np.append(track.s, L), np.append(values, values[0] + turn)) + laps * turn

    got = track.fields_at(names, s)
    for i, field in enumerate(names):
        assert np.array_equal(got[i], interp(field, s)), field
        assert np.array_equal(track.at(field, s), got[i])
    assert track.fields_at(names, 12.5).shape == (len(names),)
    assert [float(v) for v in track.fields_at(("x", "yaw"), 12.5)] == [float(interp("x", 12.5)), float(interp("yaw", 12.5))]
    assert track.fields_at(("x", "yaw"), s[:10].reshape(2, 5)).shape == (2, 2, 5)

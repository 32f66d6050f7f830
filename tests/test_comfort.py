"""ISO 2631-1 weighting Wk/Wd (analog and digital), weighted r.m.s., a_v and Annex C bands."""

import math

import numpy as np
import pytest
from scipy import signal

from maglev_mj.comfort import (
    COMFORT_BANDS,
    comfort_band,
    comfort_bands,
    ride_comfort,
    weighted_rms,
    weighted_signal,
    weighting_filter,
    weighting_response,
)

# |W| values: the brief's check values, then ISO 2631-1 Table 3 entries (factor / 1000)
CHECK = [("k", 1.0, "0.482"), ("k", 6.3, "1.054"), ("d", 1.0, "1.011"), ("d", 4.0, "0.512")]
TABLE3 = [
    ("k", 0.5, "0.418"), ("k", 2.0, "0.531"), ("k", 4.0, "0.967"), ("k", 8.0, "1.036"),
    ("k", 12.5, "0.902"), ("k", 31.5, "0.405"), ("k", 80.0, "0.132"),
    ("d", 0.5, "0.853"), ("d", 2.0, "0.890"), ("d", 8.0, "0.253"), ("d", 20.0, "0.100"),
    ("d", 63.0, "0.0295"),
]


def half_unit(text):
    """Half a unit in the last digit of a decimal string."""
    return 0.5 * 10.0 ** -len(text.split(".")[1])


@pytest.mark.parametrize("kind,f,text", CHECK + TABLE3)
def test_analog_gain_matches_iso_values(kind, f, text):
    assert abs(abs(weighting_response(f, kind=kind)) - float(text)) <= half_unit(text)


def test_analog_response_shape_dc_and_symmetry():
    f = np.array([[0.0, 1.0], [-3.0, 3.0]])
    for kind in "kd":
        w = weighting_response(f, kind=kind)
        assert w.shape == f.shape and np.iscomplexobj(w)
        assert w[0, 0] == 0
        assert w[1, 0] == pytest.approx(np.conj(w[1, 1]))
    # far above the band the low-pass band limit dominates: f^-3 (Ht f^-1, Hl f^-2)
    for kind in "kd":
        ratio = abs(weighting_response(2e4, kind=kind)) / abs(weighting_response(1e4, kind=kind))
        assert ratio == pytest.approx(1 / 8, rel=1e-2)


def digital_error(kind, fs, f_hi, method="matched"):
    f = np.geomspace(0.5, f_hi, 600)
    _, h = signal.sosfreqz(weighting_filter(kind, fs, method=method), worN=f, fs=fs)
    return np.max(np.abs(np.abs(h) / np.abs(weighting_response(f, kind=kind)) - 1.0))


@pytest.mark.parametrize("fs", [1000.0, 5000.0])
@pytest.mark.parametrize("kind", "kd")
def test_digital_matches_analog_to_0p2_fs(kind, fs):
    assert digital_error(kind, fs, 0.2 * fs) < 0.01


@pytest.mark.parametrize("fs", [100.0, 128.0, 250.0, 512.0, 2000.0, 20000.0])
@pytest.mark.parametrize("kind", "kd")
def test_digital_matches_analog_to_0p4_fs_over_sampling_rates(kind, fs):
    # including fs < 2 f2 = 200 Hz, where the 100 Hz band limit lies above Nyquist
    assert digital_error(kind, fs, 0.4 * fs) < 0.01


@pytest.mark.parametrize("kind", "kd")
def test_bilinear_option(kind):
    fs = 1000.0
    sos = weighting_filter(kind, fs, method="bilinear")
    assert digital_error(kind, fs, 0.02 * fs, method="bilinear") < 0.01
    # the frequency warping it cannot avoid, which the default design removes
    assert digital_error(kind, fs, 0.2 * fs, method="bilinear") > 0.1
    _, h0 = signal.sosfreqz(sos, worN=[0.0], fs=fs)
    assert abs(h0[0]) < 1e-12
    assert weighting_filter(kind, 100.0, method="bilinear").shape[1] == 6


def test_filter_is_a_stable_fresh_copy():
    for kind in "kd":
        for fs in (100.0, 1000.0, 5000.0):
            sos = weighting_filter(kind, fs)
            assert sos.shape[1] == 6 and np.all(sos[:, 3] == 1.0)
            for row in sos:
                assert np.all(np.abs(np.roots(row[3:])) < 1.0)  # poles
                assert np.all(np.abs(np.roots(row[:3])) <= 1.0 + 1e-9)  # minimum phase
            sos[:] = 0.0
            assert np.any(weighting_filter(kind, fs) != 0.0)


def sine_record(amplitude, f, fs, discard_s, keep_s, phase=0.3):
    n = int(round((discard_s + keep_s) * fs))
    t = np.arange(n) / fs
    return amplitude * np.sin(2 * np.pi * f * t + phase)


@pytest.mark.parametrize(
    "kind,fs,f",
    [(kind, 1000.0, f) for kind in "kd"
     for f in (0.5, 1.0, 2.0, 4.0, 6.3, 10.0, 16.0, 31.5, 80.0, 160.0)]
    + [(kind, 100.0, f) for kind in "kd" for f in (0.5, 5.0, 12.5, 20.0, 40.0)],
)
def test_sine_weighted_rms(kind, fs, f):
    amplitude, discard_s, keep_s = 1.7, 20.0, 20.0  # 20 s holds a whole number of cycles
    x = sine_record(amplitude, f, fs, discard_s, keep_s)
    expected = amplitude / math.sqrt(2) * abs(weighting_response(f, kind=kind))
    for initial in ("steady", "zero"):
        got = weighted_rms(x, fs, kind, discard_s=discard_s, initial=initial)
        assert got == pytest.approx(expected, rel=0.01)


def test_weighted_signal_is_causal_and_shaped():
    fs = 500.0
    x = np.zeros(2000)
    x[700] = 1.0
    for kind in "kd":
        y = weighted_signal(x, fs, kind)
        assert y.shape == x.shape
        assert np.all(y[:700] == 0.0) and y[700] != 0.0


def test_ride_comfort_combines_axes():
    fs, discard_s, keep_s = 1000.0, 20.0, 20.0
    ax = sine_record(0.3, 1.0, fs, discard_s, keep_s)
    ay = sine_record(0.2, 2.0, fs, discard_s, keep_s, phase=1.1)
    az = sine_record(0.5, 6.3, fs, discard_s, keep_s, phase=2.0) + 9.81
    r = ride_comfort(ax, ay, az, fs, discard_s=discard_s)
    assert r["a_wx"] == weighted_rms(ax, fs, "d", discard_s=discard_s)
    assert r["a_wy"] == weighted_rms(ay, fs, "d", discard_s=discard_s)
    assert r["a_wz"] == weighted_rms(az, fs, "k", discard_s=discard_s)
    assert r["a_wx"] == pytest.approx(0.3 / math.sqrt(2) * 1.011, rel=0.01)
    assert r["a_wz"] == pytest.approx(0.5 / math.sqrt(2) * 1.054, rel=0.01)
    total = math.sqrt(r["a_wx"] ** 2 + r["a_wy"] ** 2 + r["a_wz"] ** 2)
    assert r["a_v"] == pytest.approx(total, rel=1e-12)
    assert r["band"] == comfort_band(r["a_v"]) and r["bands"] == comfort_bands(r["a_v"])

    k = ride_comfort(ax, ay, az, fs, kx=1.4, ky=1.4, kz=1.0, discard_s=discard_s)
    assert (k["a_wx"], k["a_wy"], k["a_wz"]) == (r["a_wx"], r["a_wy"], r["a_wz"])
    expected = math.sqrt((1.4 * r["a_wx"]) ** 2 + (1.4 * r["a_wy"]) ** 2 + r["a_wz"] ** 2)
    assert k["a_v"] == pytest.approx(expected, rel=1e-12)

    # a_v from one axis alone is that axis' k a_w
    zero = np.zeros_like(ax)
    assert ride_comfort(zero, zero, az, fs, kz=2.0)["a_v"] == pytest.approx(
        2.0 * weighted_rms(az, fs, "k"), rel=1e-12)


def test_zero_signal():
    z = np.zeros(5000)
    for kind in "kd":
        assert weighted_rms(z, 1000.0, kind) == 0.0
        assert weighted_rms(z, 1000.0, kind, initial="zero") == 0.0
    r = ride_comfort(z, z, z, 1000.0)
    assert (r["a_wx"], r["a_wy"], r["a_wz"], r["a_v"]) == (0.0, 0.0, 0.0, 0.0)
    assert r["band"] == "not uncomfortable"


@pytest.mark.parametrize("fs", [100.0, 1000.0, 5000.0])
@pytest.mark.parametrize("kind", "kd")
def test_gravity_offset_is_rejected(kind, fs):
    g = np.full(int(60 * fs), 9.81)
    # filter at rest: the step rings down with the 0.4 Hz high-pass
    assert weighted_rms(g, fs, kind, initial="zero", discard_s=30.0) < 1e-6
    assert weighted_rms(g, fs, kind, initial="zero") > 0.1  # the transient is real
    # steady-state start: no transient at all
    assert weighted_rms(g, fs, kind) < 1e-7  # round-off of the steady state, 1e-8 of g
    # offset plus vibration: the vibration alone
    x = sine_record(0.4, 3.15, fs, 20.0, 20.0)
    assert weighted_rms(x + 9.81, fs, kind, discard_s=20.0) == pytest.approx(
        weighted_rms(x, fs, kind, discard_s=20.0), rel=1e-6)


@pytest.mark.parametrize(
    "a_v,band",
    [
        (0.0, "not uncomfortable"), (0.3149, "not uncomfortable"),
        (0.315, "a little uncomfortable"), (0.4999, "a little uncomfortable"),
        (0.5, "fairly uncomfortable"), (0.63, "fairly uncomfortable"),
        (0.7999, "fairly uncomfortable"),
        (0.8, "uncomfortable"), (1.0, "uncomfortable"), (1.2499, "uncomfortable"),
        (1.25, "very uncomfortable"), (1.6, "very uncomfortable"), (2.0, "very uncomfortable"),
        (2.0001, "extremely uncomfortable"), (2.5, "extremely uncomfortable"),
        (30.0, "extremely uncomfortable"),
    ],
)
def test_comfort_band_boundaries(a_v, band):
    assert comfort_band(a_v) == band
    assert comfort_bands(a_v)[-1] == band


def test_comfort_bands_overlap():
    names = [b[0] for b in COMFORT_BANDS]
    assert comfort_bands(0.2) == (names[0],)
    assert comfort_bands(0.6) == (names[1], names[2])
    assert comfort_bands(0.63) == (names[1], names[2])
    assert comfort_bands(0.7) == (names[2],)
    assert comfort_bands(0.9) == (names[2], names[3])
    assert comfort_bands(1.5) == (names[3], names[4])
    assert comfort_bands(2.0) == (names[4],)
    assert comfort_bands(2.2) == (names[4], names[5])
    assert comfort_bands(3.0) == (names[5],)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_comfort_band_rejects(bad):
    with pytest.raises(ValueError):
        comfort_band(bad)


def test_input_validation():
    x = np.zeros(100)
    with pytest.raises(ValueError, match="kind"):
        weighting_response(1.0, kind="w")
    with pytest.raises(ValueError, match="kind"):
        weighting_filter("z", 1000.0)
    with pytest.raises(ValueError, match="method"):
        weighting_filter("k", 1000.0, method="impulse")
    for fs in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="fs_hz"):
            weighting_filter("k", fs)
    with pytest.raises(ValueError, match="too low"):
        weighting_filter("k", 20.0)
    with pytest.raises(ValueError, match="1-D"):
        weighted_signal(np.zeros((10, 3)), 1000.0, "k")
    with pytest.raises(ValueError, match="empty"):
        weighted_rms([], 1000.0, "k")
    with pytest.raises(ValueError, match="non-finite"):
        weighted_rms([0.0, float("nan")], 1000.0, "k")
    with pytest.raises(ValueError, match="initial"):
        weighted_signal(x, 1000.0, "k", initial="warm")
    with pytest.raises(ValueError, match="no samples"):
        weighted_rms(x, 1000.0, "k", discard_s=0.1)
    with pytest.raises(ValueError, match="same length"):
        ride_comfort(x, x, x[:50], 1000.0)
    with pytest.raises(ValueError, match="kx"):
        ride_comfort(x, x, x, 1000.0, kx=-1.0)

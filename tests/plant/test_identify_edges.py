"""Identification: sampling checks, spectrum scaling and padding, the peak estimators on spectra
built by hand, peak selection rules, the damped fit's time origin, the CSV reader, plotting
helpers and the refused inputs of the amplitude sweeps.

References (independent of ``plant.identify``): a Hann main lobe's adjacent-bin ratio
|X_{k+1}| / |X_k| = (1 + d) / (2 - d) for a tone d bins above bin k (so the two-bin estimator
must return d exactly); a Gaussian magnitude, whose log is a parabola (so the log-parabolic
estimator must return its centre exactly); signals of known frequency and amplitude; the
stated rules of each function (n >= 8 samples, 1 % uniformity, 4-bin separation, min_hz, ...).
"""
import numpy as np
import pytest

from plant import preset
from plant.identify import (Spectrum, amplitude_bands, amplitude_sweep, find_peaks_hz, fit_damped_modes,
                            identify_signal, padded_spectrum, plot_spectrum_peaks, read_angles_csv,
                            refine_peak_hz, spectrum, spectrum_xlim_hz)

T60 = np.arange(600) / 60.0   # 10 s at 60 Hz: bins 0.1 Hz apart


# ----------------------------------------------------------------------------- sampling


def test_eight_samples_are_enough_seven_are_not():
    t = np.arange(8) * 0.1
    s = spectrum(t, np.cos(2 * np.pi * 2.5 * t))
    assert s.sample_rate_hz == pytest.approx(10.0) and s.freqs_hz.size == 5
    with pytest.raises(ValueError, match="at least 8 samples"):
        spectrum(t[:7], t[:7])
    with pytest.raises(ValueError, match="1-D"):
        spectrum(np.stack([T60, T60]), np.stack([T60, T60]))


def test_sampling_must_increase_and_be_uniform_within_one_percent():
    jitter = np.tile([1.0, -1.0], 300)
    ok = T60 + 0.004 / 60 * jitter            # steps of (1 +- 0.8 %) / 60: accepted
    assert spectrum(ok, np.sin(ok)).sample_rate_hz == pytest.approx(60.0, rel=1e-3)
    bad = T60 + 0.008 / 60 * jitter           # steps of (1 +- 1.6 %) / 60
    with pytest.raises(ValueError, match="uniformly sampled"):
        spectrum(bad, np.sin(bad))
    with pytest.raises(ValueError, match="increase strictly"):
        spectrum(np.r_[T60[:5], T60[4], T60[6:]], T60)
    with pytest.raises(ValueError, match="same shape"):
        spectrum(T60, T60[:-1])
    with pytest.raises(ValueError, match="same shape"):
        padded_spectrum(T60, T60[:-1])


def test_spectrum_scales_a_tone_to_its_amplitude_and_removes_the_mean():
    for window in ("hann", "rect"):
        s = spectrum(T60, 7.0 + 3.0 * np.cos(2 * np.pi * 4.0 * T60), window=window)
        assert s.window == window and s.sample_rate_hz == pytest.approx(60.0)
        assert s.freqs_hz[1] == pytest.approx(0.1) and s.freqs_hz[-1] == pytest.approx(30.0)
        k = int(np.argmax(s.amplitude))
        assert s.freqs_hz[k] == pytest.approx(4.0)
        assert s.amplitude[k] == pytest.approx(3.0, rel=2e-3)
        assert s.amplitude[0] < 1e-4            # the offset of 7 (DC 14 if kept) is removed first


def test_padding_to_a_power_of_two():
    s = padded_spectrum(T60, np.cos(2 * np.pi * 4.0 * T60))
    assert s.freqs_hz.size == 8192 // 2 + 1 and s.freqs_hz[1] == pytest.approx(60.0 / 8192)
    s1 = padded_spectrum(T60, np.cos(2 * np.pi * 4.0 * T60), pad_factor=1)
    assert s1.freqs_hz.size == 1024 // 2 + 1
    assert s1.amplitude.max() == pytest.approx(1.0, rel=2e-2)
    r = padded_spectrum(T60, np.cos(2 * np.pi * 4.0 * T60), window="rect", pad_factor=2)
    assert r.window == "rect" and r.freqs_hz.size == 2048 // 2 + 1
    with pytest.raises(ValueError, match="pad_factor must be at least 1"):
        padded_spectrum(T60, T60, pad_factor=0)


# ----------------------------------------------------------------------------- peak estimators


def hann_lobe(d, k=20, n=64, df=0.5):
    """Amplitudes of a Hann main lobe for a tone d bins above bin k (|d| < 1), by hand."""
    a = np.full(n, 1e-6)
    a[k] = 1.0
    if d >= 0:
        a[k + 1] = (1 + d) / (2 - d)
        a[k - 1] = 0.5 * (1 - d) / (1 + d) * 0.5
    else:
        a[k - 1] = (1 - d) / (2 + d)
        a[k + 1] = 0.25 * (1 + d) / (1 - d)
    return Spectrum(np.arange(n) * df, a, "hann", 64.0)


@pytest.mark.parametrize("d", [0.0, 0.3, 0.49, -0.2, -0.45])
def test_hann_two_bin_estimator_inverts_the_main_lobe_ratio(d):
    assert refine_peak_hz(hann_lobe(d), 20) == pytest.approx(10.0 + d * 0.5, abs=1e-12)
    # a spectrum over a band that does not start at 0 Hz: the shift is in units of its bin spacing
    s = hann_lobe(d)
    band = Spectrum(s.freqs_hz + 3.0, s.amplitude, "hann", 64.0)
    assert refine_peak_hz(band, 20) == pytest.approx(13.0 + d * 0.5, abs=1e-12)


@pytest.mark.parametrize("centre", [2.237, 2.16, 2.2])
def test_rect_log_parabola_finds_a_gaussian_centre(centre):
    f = np.arange(50) * 0.1
    s = Spectrum(f, 0.5 * np.exp(-((f - centre) / 0.3) ** 2), "rect", 10.0)
    assert refine_peak_hz(s, 22) == pytest.approx(centre, abs=1e-12)
    shifted = Spectrum(f + 7.0, s.amplitude, "rect", 10.0)
    assert refine_peak_hz(shifted, 22) == pytest.approx(centre + 7.0, abs=1e-12)


def test_flat_top_and_edge_bins_are_not_moved():
    f = np.arange(10) * 0.25
    flat = Spectrum(f, np.full(10, 0.2), "rect", 5.0)
    assert refine_peak_hz(flat, 4) == 1.0                 # no curvature: the bin itself
    ramp = Spectrum(f, np.linspace(1.0, 2.0, 10), "hann", 5.0)
    assert refine_peak_hz(ramp, 0) == 0.0 and refine_peak_hz(ramp, 9) == 2.25
    zeros = Spectrum(f, np.r_[0.0, 0.0, 1e-3, 0.0, np.zeros(6)], "rect", 5.0)
    assert refine_peak_hz(zeros, 2) == pytest.approx(0.5, abs=1e-12)   # symmetric: no shift


def test_peaks_closer_than_four_bins_count_once():
    # tones 3 bins apart: the default separation (4 bins) keeps only the larger one; an explicit
    # smaller separation finds both; 6 bins apart both are found by default
    t = np.arange(1200) / 60.0      # bins 0.05 Hz
    near = 2.0 * np.cos(2 * np.pi * 2.0 * t) + np.cos(2 * np.pi * 2.15 * t)
    (f, a), = find_peaks_hz(t, near, n_peaks=1)
    assert f == pytest.approx(2.0, abs=0.02) and a == pytest.approx(2.0, rel=0.1)
    two = find_peaks_hz(t, near, n_peaks=2)
    assert all(abs(fk - 2.15) > 0.1 for fk, _ in two)
    both = find_peaks_hz(t, near, n_peaks=2, min_separation_hz=0.1)
    assert [round(fk, 2) for fk, _ in both] == [2.0, 2.15]
    far = 2.0 * np.cos(2 * np.pi * 2.0 * t) + np.cos(2 * np.pi * 2.3 * t)
    assert [round(fk, 2) for fk, _ in find_peaks_hz(t, far, n_peaks=2)] == [2.0, 2.3]


def test_peaks_are_the_largest_returned_by_frequency_above_min_hz():
    t = np.arange(4000) * 0.05        # 200 s at 20 Hz: bins 0.005 Hz
    x = 5.0 * np.cos(2 * np.pi * 0.03 * t) + 1.0 * np.cos(2 * np.pi * 1.0 * t) + 3.0 * np.cos(2 * np.pi * 4.0 * t)
    peaks = find_peaks_hz(t, x, n_peaks=2)        # 0.03 Hz is below the default min_hz of 0.05
    assert [round(f, 3) for f, _ in peaks] == [1.0, 4.0]
    assert [round(a, 1) for _, a in peaks] == [1.0, 3.0]
    low = find_peaks_hz(t, x, n_peaks=2, min_hz=0.01)
    assert [round(f, 3) for f, _ in low] == [0.03, 4.0]
    three = find_peaks_hz(t, x, n_peaks=3, min_hz=0.01)
    assert [round(f, 3) for f, _ in three] == [0.03, 1.0, 4.0]


def test_rect_window_identification():
    t = np.arange(1200) / 60.0
    w = 2 * np.pi * 1.5
    x = 2.0 * np.exp(-0.02 * w * t) * np.cos(w * np.sqrt(1 - 0.02 ** 2) * t)
    (est,) = identify_signal(t, x, n_modes=1, window="rect")
    assert est.damping_ratio == pytest.approx(0.02, rel=1e-4)
    assert est.freq_hz == pytest.approx(1.5 * np.sqrt(1 - 0.02 ** 2), rel=1e-6)
    with pytest.raises(ValueError, match="window"):
        identify_signal(t, x, window="kaiser")


def test_a_signal_without_a_peak_is_refused():
    with pytest.raises(ValueError, match="no spectral peak"):
        identify_signal(T60, np.full(600, 3.0))


def test_damped_fit_measures_from_the_first_sample():
    # a record that starts at t = 50 s: amplitude and phase are those at its first sample
    t = 50.0 + np.arange(1200) / 60.0
    w, z = 2 * np.pi * 0.9, 0.03
    x = 4.0 * np.exp(-z * w * (t - 50.0)) * np.cos(w * np.sqrt(1 - z * z) * (t - 50.0) + 0.4) - 1.5
    (m,) = fit_damped_modes(t, x, [0.92])
    assert m.amplitude == pytest.approx(4.0, rel=1e-6)
    assert m.damping_ratio == pytest.approx(z, rel=1e-5)
    assert m.freq_hz == pytest.approx(0.9 * np.sqrt(1 - z * z), rel=1e-7)


def test_undamped_tone_fits_zero_damping():
    t = np.arange(1200) / 60.0
    (m,) = fit_damped_modes(t, 2.5 * np.sin(2 * np.pi * 1.3 * t), [1.31])
    assert m.damping_ratio == pytest.approx(0.0, abs=1e-7)
    assert m.amplitude == pytest.approx(2.5, rel=1e-5) and m.freq_hz == pytest.approx(1.3, rel=1e-7)


@pytest.mark.parametrize("freqs", [[], [[1.0, 2.0]], [1.0, 0.0], [-2.0]])
def test_damped_fit_needs_positive_start_frequencies(freqs):
    with pytest.raises(ValueError, match="freqs_hz must be a non-empty list of positive frequencies"):
        fit_damped_modes(T60, np.sin(T60), freqs)


# ----------------------------------------------------------------------------- plot helpers


def test_xlim_from_the_highest_peak_with_floor_and_nyquist():
    assert spectrum_xlim_hz([1.1, 2.8], 100.0, 20.0) == (0.0, pytest.approx(7.0))
    assert spectrum_xlim_hz([0.01], 100.0, 10.0) == (0.0, 2.0)            # 20 record bins
    assert spectrum_xlim_hz([40.0], 50.0, 100.0) == (0.0, 25.0)          # Nyquist
    assert spectrum_xlim_hz([np.nan, 1.0, np.inf], 100.0, 100.0) == (0.0, 2.5)
    assert spectrum_xlim_hz([], 30.0, 100.0) == (0.0, 15.0)
    assert spectrum_xlim_hz([], 32.0, 100.0) == (0.0, 16.0)             # no peak: up to Nyquist
    assert spectrum_xlim_hz([0.01], 100.0, 30.0) == (0.0, pytest.approx(2 / 3))


def test_peak_marks_sit_on_the_curve_with_hz_labels():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots()
    spec = Spectrum(np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 2.0, 4.0, 1.0]), "hann", 6.0)
    labels = plot_spectrum_peaks(ax, spec, [1.5, 2.25], color="red", label="x")
    assert labels == ["1.500 Hz", "2.250 Hz"]
    line, dot1, dot2 = ax.get_lines()
    assert line.get_label() == "x" and list(line.get_ydata()) == [0.0, 2.0, 4.0, 1.0]
    assert (dot1.get_xdata()[0], dot1.get_ydata()[0]) == (1.5, 3.0)      # halfway from 2 to 4
    assert (dot2.get_xdata()[0], dot2.get_ydata()[0]) == (2.25, 3.25)    # a quarter from 4 to 1
    assert [tx.get_text() for tx in ax.texts] == labels
    plt.close(fig)


# ----------------------------------------------------------------------------- CSV


def write(p, lines):
    p.write_text("\n".join(lines) + "\n")
    return p


def test_csv_header_columns_in_any_order_comments_and_blank_rows(tmp_path):
    rows = [f"{2 * k},{k / 10},{k * 3}" for k in range(8)]
    p = write(tmp_path / "a.csv", ["# recorded by hand", "theta2_deg, t_s ,THETA1", ""] + rows + ["", "# end"])
    d = read_angles_csv(p)
    assert d["t"].tolist() == [k / 10 for k in range(8)]
    assert d["theta1_deg"].tolist() == [3.0 * k for k in range(8)]
    assert d["theta2_deg"].tolist() == [2.0 * k for k in range(8)]


def test_csv_without_header_or_unknown_header_is_t_theta1_theta2(tmp_path):
    rows = [f"{k / 10},{k},{-k},99" for k in range(8)]
    for head in ([], ["time,theta1,theta2,other"]):
        d = read_angles_csv(write(tmp_path / "b.csv", head + rows))
        assert d["t"][-1] == pytest.approx(0.7) and d["theta1_deg"][-1] == 7.0 and d["theta2_deg"][-1] == -7.0


def test_csv_errors_name_the_file_and_row(tmp_path):
    with pytest.raises(ValueError, match="cannot read .*nope.csv: No such file"):
        read_angles_csv(tmp_path / "nope.csv")
    rows = [f"{k / 10},{k},{-k}" for k in range(8)]
    with pytest.raises(ValueError, match=r"b.csv: row 4 needs columns t, theta1, theta2"):
        read_angles_csv(write(tmp_path / "b.csv", rows[:3] + ["0.3,1"] + rows[3:]))
    with pytest.raises(ValueError, match=r"c.csv: needs at least 8 data rows, has 7"):
        read_angles_csv(write(tmp_path / "c.csv", ["t,theta1,theta2"] + rows[:7]))
    assert read_angles_csv(write(tmp_path / "d.csv", rows))["t"].size == 8


# ----------------------------------------------------------------------------- sweeps: refused inputs


@pytest.mark.parametrize("mode", [2, -1])
def test_sweep_mode_must_be_0_or_1(fmi, mode):
    with pytest.raises(ValueError, match="mode must be 0 or 1"):
        amplitude_sweep(fmi, mode, [5.0])


@pytest.mark.parametrize("amp", [0.0, -3.0, 90.0, np.nan])
def test_sweep_amplitudes_must_be_below_90_deg(fmi, amp):
    with pytest.raises(ValueError, match="amplitudes_deg must be in"):
        amplitude_sweep(fmi, 0, [amp])


@pytest.mark.parametrize("kw, msg", [
    ({"max_amplitude_deg": 0.0}, "max_amplitude_deg"), ({"max_amplitude_deg": 90.0}, "max_amplitude_deg"),
    ({"max_amplitude_deg": np.nan}, "max_amplitude_deg"), ({"n_amplitudes": 0}, "n_amplitudes"),
    ({"duration_s": 1.99}, "duration_s must be at least 2 s"), ({"duration_s": np.inf}, "duration_s"),
])
def test_band_arguments_are_checked(fmi, kw, msg):
    with pytest.raises(ValueError, match=msg):
        amplitude_bands(fmi, **kw)


# ----------------------------------------------------------------------------- sweeps: peak choice
# The sweeps' simulator is replaced by one that returns chosen tones, so that the rule they
# state (start in the linear mode shape scaled to the amplitude; the strongest peak of the
# larger link within 0.5..1.2 x the linear frequency, else the strongest peak) is checked
# against signals whose answer is known. The simulator itself is tested in test_multibody.


class ToneCrane:
    """A stand-in for MultibodyCrane: records its calls, returns the tones of ``TONES``."""

    TONES: dict = {}
    calls: list = []

    def __init__(self, crane, servo_tau_s=None, step_s=None):
        ToneCrane.calls.append(("init", crane.name, servo_tau_s, step_s))

    def reset(self, theta1_deg=0.0, theta2_deg=0.0):
        ToneCrane.calls.append(("reset", theta1_deg, theta2_deg))

    def simulate_profile(self, profile, t_end_s, dt_out_s, theta0_deg=None):
        ToneCrane.calls.append(("run", float(profile.velocity(1.0)), t_end_s, dt_out_s))
        t = np.arange(int(round(t_end_s / dt_out_s)) + 1) * dt_out_s
        out = {"t": t}
        for key in ("theta1_deg", "theta2_deg"):
            out[key] = sum(a * np.cos(2 * np.pi * f * t) for f, a in ToneCrane.TONES.get(key, [(7.77, 1e-3)]))
        return out


@pytest.fixture
def tones(monkeypatch):
    import plant.multibody
    monkeypatch.setattr(plant.multibody, "MultibodyCrane", ToneCrane)
    ToneCrane.calls = []
    ToneCrane.TONES = {}
    return ToneCrane


def test_sweep_starts_in_the_mode_shape_and_reads_the_larger_link(fmi, tones):
    from plant import linear_modes
    m = linear_modes(fmi)
    f1 = m.frequencies_hz[0]
    tones.TONES = {"theta2_deg": [(1.07, 1.0)], "theta1_deg": [(0.8, 5.0)]}
    out = amplitude_sweep(fmi, 0, [10.0, 20.0], duration_s=20.0, sample_rate_hz=50.0)
    assert out == pytest.approx([1.07, 1.07], abs=1e-3)     # link 2 swings more in mode 1 (chi1 = 1.48)
    assert tones.calls[0] == ("init", "fmi", 0.0, 2e-3)
    resets = [c for c in tones.calls if c[0] == "reset"]
    chi1 = m.mode_ratios[0]
    assert resets[0][1:] == pytest.approx((10.0 / chi1, 10.0)) and resets[1][1:] == pytest.approx((20.0 / chi1, 20.0))
    runs = [c for c in tones.calls if c[0] == "run"]
    assert runs == [("run", 0.0, 20.0, pytest.approx(0.02))] * 2
    # the second mode: links in opposite senses, link 2 larger (chi2 = -2.66)
    tones.calls = []
    tones.TONES = {"theta2_deg": [(2.7, 1.0)], "theta1_deg": [(2.0, 5.0)]}
    assert amplitude_sweep(fmi, 1, [8.0], duration_s=20.0) == pytest.approx([2.7], abs=1e-3)
    reset = [c for c in tones.calls if c[0] == "reset"][0]
    # theta1 keeps its sign, the larger link 2 swings the other way by the amplitude
    assert reset[1:] == pytest.approx((8.0 / abs(m.mode_ratios[1]), -8.0))
    assert f1 < 1.2


def test_sweep_takes_the_strongest_peak_inside_the_modes_band(fmi, tones):
    # linear mode 1 at 1.1007 Hz: band 0.55 .. 1.32 Hz. Stronger tones at 0.53 Hz and 1.35 Hz lie
    # just outside it (their lobes reach into the band, rising at its top, falling at its
    # bottom, higher than the peak inside: only a local maximum counts), a weaker one at 1.05 Hz
    # inside
    tones.TONES = {"theta2_deg": [(0.53, 8.0), (1.05, 1.0), (1.35, 8.0)]}
    assert amplitude_sweep(fmi, 0, [5.0]) == pytest.approx([1.05], abs=1e-3)
    # two tones inside: the stronger wins
    tones.TONES = {"theta2_deg": [(0.7, 1.0), (1.2, 2.0)]}
    assert amplitude_sweep(fmi, 0, [5.0]) == pytest.approx([1.2], abs=1e-3)
    # nothing inside the band: the strongest peak anywhere
    tones.TONES = {"theta2_deg": [(0.3, 1.0), (2.0, 3.0)]}
    assert amplitude_sweep(fmi, 0, [5.0]) == pytest.approx([2.0], abs=1e-3)


def test_bands_span_the_linear_frequency_and_every_amplitude(fmi, tones):
    from plant import linear_modes
    crane = fmi.replace(name="fmi-tones")        # its own lru_cache entry
    f_lin = linear_modes(crane).frequencies_hz
    tones.TONES = {"theta2_deg": [(1.05, 1.0), (2.5, 1.0)]}
    bands = amplitude_bands(crane, max_amplitude_deg=30.0, n_amplitudes=3, duration_s=10.0)
    assert bands == [pytest.approx((1.05, f_lin[0]), abs=1e-3), pytest.approx((2.5, f_lin[1]), abs=1e-3)]
    amps = [c[2] for c in tones.calls if c[0] == "reset"]     # link 2's start, the larger link
    assert amps == pytest.approx([10.0, 20.0, 30.0, -10.0, -20.0, -30.0])
    assert {c[2] for c in tones.calls if c[0] == "run"} == {10.0}
    # a measured frequency above the linear one widens the band upwards
    tones.TONES = {"theta2_deg": [(1.2, 1.0), (2.9, 1.0)]}
    hi = amplitude_bands(crane, max_amplitude_deg=30.0, n_amplitudes=1, duration_s=10.0)
    assert hi == [pytest.approx((f_lin[0], 1.2), abs=1e-3), pytest.approx((f_lin[1], 2.9), abs=1e-3)]
    # the shortest record allowed, 2 s
    short = amplitude_bands(crane, max_amplitude_deg=30.0, n_amplitudes=1, duration_s=2.0)
    assert [c for c in tones.calls if c[0] == "run"][-1] == ("run", 0.0, 2.0, pytest.approx(0.01))
    assert len(short) == 2
    # the same arguments again: the cached bands, no new simulation
    n = len(tones.calls)
    assert amplitude_bands(crane, max_amplitude_deg=30.0, n_amplitudes=1, duration_s=10.0) == hi
    assert len(tones.calls) == n


def test_free_vibration_peaks_of_link_2(fmi, tones):
    from plant.identify import free_vibration_frequencies_hz
    tones.TONES = {"theta2_deg": [(0.9, 1.0), (2.1, 0.5), (3.3, 0.2)], "theta1_deg": [(1.6, 9.0)]}
    f = free_vibration_frequencies_hz(fmi, (12.0, -4.0), duration_s=16.0, sample_rate_hz=40.0, n_modes=3)
    assert f == pytest.approx([0.9, 2.1, 3.3], abs=1e-3)
    assert ("reset", 12.0, -4.0) in tones.calls and ("run", 0.0, 16.0, pytest.approx(0.025)) in tones.calls
    assert free_vibration_frequencies_hz(fmi, (1.0, 1.0), duration_s=16.0) == pytest.approx([0.9, 2.1], abs=1e-3)


def test_damped_fit_keeps_each_mode_near_its_start():
    # the fit's bounds: a mode's damped frequency within 0.8..1.2 x its start frequency (so two
    # modes cannot drift onto each other) and its damping ratio within 0..0.5. A 2 s record of a
    # tone outside that band, started at 1 Hz, ends on the band's edge.
    t = np.arange(200) / 100.0
    (lo,) = fit_damped_modes(t, np.cos(2 * np.pi * 0.75 * t + 0.3), [1.0])
    (hi,) = fit_damped_modes(t, np.cos(2 * np.pi * 1.3 * t + 0.3), [1.0])
    assert lo.freq_hz == pytest.approx(0.8, abs=1e-9) and hi.freq_hz == pytest.approx(1.2, abs=1e-9)
    assert 0.0 <= lo.damping_ratio < 1e-6 and 0.0 <= hi.damping_ratio < 1e-6
    t = np.arange(600) / 60.0
    w = 2 * np.pi * 1.0
    (heavy,) = fit_damped_modes(t, np.exp(-0.7 * w * t) * np.cos(w * np.sqrt(1 - 0.49) * t), [0.714])
    assert heavy.damping_ratio == pytest.approx(0.5, abs=1e-9)


def test_exactly_one_percent_jitter_is_uniform_enough():
    # steps of 99 and 101 s: mean 100 s, every step exactly 1 % (1.0 s, 0.01 x 100 rounds to 1.0)
    # off the mean: "within 1 %" includes it
    t = np.concatenate([[0.0], np.cumsum(np.tile([99.0, 101.0], 5))])
    s = spectrum(t, np.cos(2 * np.pi * t / 400.0))
    assert s.sample_rate_hz == 0.01


def test_peak_selection_boundaries_are_inclusive():
    # a peak on the min_hz bin itself counts (20 s at 60 Hz: bin 1 is exactly 0.05 Hz)
    t = np.arange(1200) / 60.0
    (f, a), = find_peaks_hz(t, 5 * np.cos(2 * np.pi * 0.05 * t) + np.cos(2 * np.pi * 1.0 * t), n_peaks=1)
    assert a == pytest.approx(5.0, rel=1e-2) and f < 0.06
    # tones exactly 4 bins apart (bins of 1/16 Hz, exact in binary) are both found
    t = np.arange(1024) / 64.0
    peaks = find_peaks_hz(t, np.cos(2 * np.pi * 2.0 * t) + 0.8 * np.cos(2 * np.pi * 2.25 * t), n_peaks=2)
    assert [round(f, 3) for f, _ in peaks] == [2.0, 2.25]

"""Identification: FFT refinement and damping on synthetic signals, then the crane's amplitude dependence."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from plant import FIG7_THETA_DEG, FIG8_THETA_DEG, amplitude_bands, linear_modes
from plant.identify import (find_peaks_hz, fit_damped_modes, free_vibration_frequencies_hz, identify_signal,
                            read_angles_csv, spectrum)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(f=st.floats(0.5, 5.0), phase=st.floats(0, 6.28))
def test_hann_subbin_refinement_beats_bin_spacing(f, phase):
    t = np.arange(1200) / 60.0           # 20 s at 60 fps: bins 0.05 Hz apart
    x = np.cos(2 * np.pi * f * t + phase)
    (fe, amp), = find_peaks_hz(t, x, n_peaks=1)
    assert abs(fe - f) < 2e-3            # 1/25 of a bin
    assert amp == pytest.approx(1.0, abs=0.2)


def test_two_modes_and_damping_recovered():
    t = np.arange(1800) / 60.0
    w1, w2 = 2 * np.pi * 1.1007, 2 * np.pi * 2.8163
    z1, z2 = 0.01, 0.03
    x = (20 * np.exp(-z1 * w1 * t) * np.cos(w1 * np.sqrt(1 - z1 ** 2) * t + 0.3)
         + 6 * np.exp(-z2 * w2 * t) * np.cos(w2 * np.sqrt(1 - z2 ** 2) * t - 1.0) + 0.5)
    est = identify_signal(t, x, n_modes=2)
    assert est[0].freq_hz == pytest.approx(1.1007 * np.sqrt(1 - z1 ** 2), rel=1e-6)
    assert est[1].freq_hz == pytest.approx(2.8163 * np.sqrt(1 - z2 ** 2), rel=1e-6)
    assert est[0].damping_ratio == pytest.approx(z1, rel=1e-4)
    assert est[1].damping_ratio == pytest.approx(z2, rel=1e-4)
    assert (est[0].amplitude, est[1].amplitude) == pytest.approx((20, 6), rel=1e-4)


def test_rect_window_and_bad_input():
    t = np.arange(600) / 60.0
    s = spectrum(t, np.sin(2 * np.pi * 2.0 * t), window="rect")
    assert s.freqs_hz[np.argmax(s.amplitude)] == pytest.approx(2.0)
    with pytest.raises(ValueError, match="window"):
        spectrum(t, t, window="kaiser")
    with pytest.raises(ValueError, match="uniformly"):
        spectrum(np.r_[t[:-1], t[-1] + 1.0], t)
    with pytest.raises(ValueError, match="freqs_hz"):
        fit_damped_modes(t, t, [-1.0])


def test_simulated_free_vibration_matches_linear_at_small_swing(fmi):
    f = free_vibration_frequencies_hz(fmi, (0.5 * 1.0, 0.5 * 1.4762743), duration_s=40.0)
    np.testing.assert_allclose(f[0], linear_modes(fmi).frequencies_hz[0], rtol=2e-4)


def test_fig7_and_fig8_second_mode(fmi):
    # errata: free vibration from Fig. 8's condition shows 2.17 Hz, from Fig. 7's about 2.8 Hz
    f8 = free_vibration_frequencies_hz(fmi, FIG8_THETA_DEG)
    f7 = free_vibration_frequencies_hz(fmi, FIG7_THETA_DEG)
    assert f8[1] == pytest.approx(2.17, abs=0.01)
    assert f7[1] == pytest.approx(2.8, abs=0.05)
    assert f7[0] == pytest.approx(1.08, abs=0.02)


def test_amplitude_bands(fmi):
    bands = amplitude_bands(fmi, max_amplitude_deg=40.0)
    f_lin = linear_modes(fmi).frequencies_hz
    (lo1, hi1), (lo2, hi2) = bands
    assert hi1 == pytest.approx(f_lin[0]) and hi2 == pytest.approx(f_lin[1])  # softening: linear is the top
    assert lo2 == pytest.approx(2.2, abs=0.06)     # about 2.8 -> 2.2 Hz at large swing
    assert 1.07 < lo1 < f_lin[0]
    small = amplitude_bands(fmi, max_amplitude_deg=5.0)
    assert small[1][0] > lo2 and small[1][1] - small[1][0] < 0.05
    with pytest.raises(ValueError, match="max_amplitude_deg"):
        amplitude_bands(fmi, max_amplitude_deg=95.0)


def test_read_csv_by_header(tmp_path):
    p = tmp_path / "d.csv"
    rows = ["t_s,x_m,v_mps,theta1_deg,theta2_deg"] + [f"{k / 60},0,0,{np.sin(k / 9)},{np.cos(k / 9)}" for k in range(20)]
    p.write_text("\n".join(rows))
    d = read_angles_csv(p)
    assert d["theta2_deg"][0] == pytest.approx(1.0)
    p.write_text("t,theta1,theta2\n0,1,2\n0.1,x,3\n")
    with pytest.raises(ValueError, match="row 3"):
        read_angles_csv(p)


def test_identify_plot_labels_the_identified_modes_and_fits_a_slow_crane(tmp_path, capsys):
    """plant identify --plot: the peak labels drawn are the identified modes (in Hz), and the
    x range comes from the data: a 0.24 Hz crane is not a sliver of a 0-10 Hz axis."""
    import json

    from plant.cli import main, plot_identified
    from plant.identify import padded_spectrum, read_angles_csv

    t = np.arange(0, 60, 0.005)
    th1 = 2.0 * np.exp(-0.01 * t) * np.sin(2 * np.pi * 0.2415 * t) + 0.5 * np.sin(2 * np.pi * 0.679 * t + 0.3)
    th2 = 2.4 * np.exp(-0.01 * t) * np.sin(2 * np.pi * 0.2415 * t) - 1.2 * np.sin(2 * np.pi * 0.679 * t + 0.3)
    csv_path = tmp_path / "swing.csv"
    np.savetxt(csv_path, np.column_stack([t, th1, th2]), delimiter=",", header="t_s,theta1_deg,theta2_deg",
               comments="")
    png = tmp_path / "spec.png"
    assert main(["identify", str(csv_path), "--json", "--plot", str(png)]) == 0
    est = json.loads(capsys.readouterr().out)
    assert png.stat().st_size > 0
    found = sorted(est["theta1_deg"]["frequencies_hz"])
    assert found == pytest.approx([0.2415, 0.679], abs=2e-3)
    labels = plot_identified(str(tmp_path / "again.png"), read_angles_csv(csv_path), est)
    assert labels == [f"{f:.3f} Hz" for k in ("theta1_deg", "theta2_deg") for f in est[k]["frequencies_hz"]]
    import matplotlib.pyplot as plt
    from plant.identify import spectrum_xlim_hz
    lo, hi = spectrum_xlim_hz(found, 200.0, 60.0)
    assert lo == 0.0 and 0.679 < hi < 2.0
    # zero padding: bins at least 8x finer than the record's 1/60 Hz
    s = padded_spectrum(t, th1)
    assert s.freqs_hz[1] <= 1 / (8 * 60)
    plt.close("all")

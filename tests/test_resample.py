"""Logged traces (formulation §2): timestamps off the step's grid resampled with the distance
kept, no negative speed, and gaps refused or bridged as documented."""
import numpy as np
import pytest

from phev_cosim.cli import main
from phev_cosim.model.cycles import CycleError, load_cycle


def _csv(tmp_path, t, v, name="log.csv", unit="mps", extra=None):
    head = f"time_s,speed_{unit}" + ("" if extra is None else f",{extra[0]}")
    rows = [f"{float(a)!r},{float(b)!r}" + ("" if extra is None else f",{float(c)!r}") for a, b, c in
            zip(t, v, v if extra is None else extra[1])]
    p = tmp_path / name
    p.write_text(head + "\n" + "\n".join(rows) + "\n")
    return p


def _logged_trace(seed=3, n=400):
    """A 1 Hz logger with jitter, stops and a sharp peak; it ends on a whole second."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.6, 1.4, n))
    t = np.concatenate([[0.0], t * (np.floor(t[-1]) / t[-1])])     # first at 0, last on a grid point
    v = np.abs(12 * np.sin(t / 25.0)) + rng.uniform(0, 1, len(t))
    v *= np.clip((np.abs(t - 60.0) - 8.0) / 10.0, 0.0, 1.0)          # a stop from 52 s to 68 s
    v[200] = v[199] + 3.0                                            # a peak between grid points
    return t, v


@pytest.mark.parametrize("unit, scale", [("mps", 1.0), ("kmh", 1 / 3.6), ("mph", 0.44704)])
def test_distance_is_conserved_off_grid(tmp_path, unit, scale):
    t, v = _logged_trace()
    c = load_cycle(_csv(tmp_path, t, v / scale, unit=unit))
    # the trace's distance with the speed linear between samples: the trapezoid rule over its
    # samples (exact for a piecewise-linear speed), computed here without the loader
    exact = float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)))
    assert c.n_samples == int(t[-1]) + 1
    assert c.step_distance_m.sum() == pytest.approx(exact, rel=1e-12)
    assert np.all(c.speed >= 0)
    # inside the stop the resampled speed is exactly 0 away from its edges
    assert np.all(c.speed[53:68] == 0.0) and np.all(c.speed[:50] > 0)


def test_cell_means_by_hand(tmp_path):
    """Samples at 0, 0.5, 2.5 s (speeds 0, 2, 2): D(t) = 2 t^2 to 0.5 s, then 0.5 + 2 (t - 0.5)."""
    c = load_cycle(_csv(tmp_path, [0.0, 0.5, 2.5], [0.0, 2.0, 2.0]))
    D = lambda x: 2 * x * x if x <= 0.5 else 0.5 + 2 * (x - 0.5)   # noqa: E731
    want = [(D(0.5) - D(0)) / 0.5, D(1.5) - D(0.5), (D(2.0) - D(1.5)) / 0.5]
    assert np.allclose(c.speed, want, rtol=0, atol=1e-12)
    # the grid stops at 2 s: the trapezoid distance is D(2)
    assert c.step_distance_m.sum() == pytest.approx(D(2.0), rel=1e-12)


def test_on_grid_subset_is_linear_interpolation(tmp_path):
    """Samples on whole seconds but every 3 s: linear interpolation reproduces the trace exactly."""
    c = load_cycle(_csv(tmp_path, [0.0, 3.0, 6.0], [0.0, 6.0, 3.0]))
    assert np.array_equal(c.speed, [0, 2, 4, 6, 5, 4, 3])


def test_elevation_of_a_logged_climb(tmp_path):
    """Elevation along the road, off-grid samples: what the cycle climbs is the file's rise."""
    t, v = _logged_trace(seed=5)
    v = v + 1.0                                      # always moving
    D = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    z = 200.0 + 0.04 * D                             # a steady 4% climb along the road
    c = load_cycle(_csv(tmp_path, t, v, extra=("elevation_m", z)))
    assert c.elevation_gain_m == pytest.approx(z[-1] - z[0], rel=1e-9) and c.elevation_loss_m == 0.0
    assert np.allclose(np.sin(c.grade[:-1]), 0.04, rtol=0, atol=1e-9)


def _gap_file(tmp_path):
    t = [0.0, 1.0, 2.0, 14.5, 15.5, 16.5]
    v = [0.0, 2.0, 4.0, 4.0, 3.0, 2.0]
    return _csv(tmp_path, t, v, "gap.csv"), t, v


def test_gap_refused_with_file_line_and_time(tmp_path):
    p, _, _ = _gap_file(tmp_path)
    with pytest.raises(CycleError) as e:
        load_cycle(p)
    msg = str(e.value)
    # line 5 of the file (the header is line 1) is the sample after the gap
    assert str(p) in msg and "line 5" in msg and "12.5 s" in msg and "t = 2 s to t = 14.5 s" in msg
    assert "\n" not in msg


def test_gap_within_the_threshold_or_bridged(tmp_path):
    p, t, v = _gap_file(tmp_path)
    exact = float(np.sum(0.5 * (np.add(v[1:], v[:-1])) * np.diff(t)))
    for kw in ({"max_gap_s": 13.0}, {"bridge_gaps": True}):
        c = load_cycle(p, **kw)
        assert c.n_samples == 17
        # the grid ends at 16 s, half a second before the last sample (speed 2.5 -> 2 there)
        assert c.step_distance_m.sum() == pytest.approx(exact - 0.5 * (2.5 + 2.0) / 2, rel=1e-12)
        # bridged: the speed is linear across the gap (4 m/s at both ends)
        assert np.all(c.speed[3:14] == pytest.approx(4.0))
    with pytest.raises(CycleError, match="--max-gap"):
        load_cycle(p, max_gap_s=0.0)


def test_cli_gap_rules(tmp_path, capsys):
    p, _, _ = _gap_file(tmp_path)
    assert main(["cycles", "--cycle", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "line 5" in err and "--bridge-gaps" in err
    assert main(["cycles", "--cycle", str(p), "--bridge-gaps"]) == 0
    assert main(["cycles", "--cycle", str(p), "--max-gap", "20"]) == 0
    assert main(["cycles", "--cycle", str(p), "--max-gap", "-1"]) == 2


def test_noisy_elevation_while_creeping(tmp_path):
    """A car creeping at 0.2 m/s on a flat road whose logged elevation jitters by 5 cm: over the
    10 m the grade is read over, the jitter is well under 2%, not the 25% of 5 cm in 20 cm."""
    t = np.arange(0.0, 121.0)
    v = np.where(t < 60, 0.2, np.minimum(0.2 + (t - 60) * 0.5, 15.0))
    z = 50.0 + 0.05 * np.where(np.arange(len(t)) % 2, 1.0, -1.0)
    c = load_cycle(_csv(tmp_path, t, v, extra=("elevation_m", z)))
    assert np.max(np.abs(np.tan(c.grade))) < 0.02

"""Tests of crane_sim.plan.paths: profile (6.2), line path (6.1), cylindrical path (section 6.1)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crane_sim.plan.paths import (
    CylindricalPath,
    LinePath,
    RestToRestProfile,
    TrajectoryError,
    make_path,
)

# Paper data, section 6.2.
START = (5.0, 0.0, -5.0)
TARGET = (-2.0, 2.0, -2.0)
TAU = 20.0
TAU0 = 5.0
KINDS = ("line", "cylindrical")
FD_STEP = 1e-4  # [s]; truncation ~1e-8 relative, rounding ~1e-12 relative for these scales
FD_RTOL = 5e-8


def paper_s(t: np.ndarray, tau: float, tau0: float) -> np.ndarray:
    """Eq. (6.2) transcribed independently, term by term as printed."""
    t = np.asarray(t, dtype=float)
    c = 1.0 / (tau - tau0)
    s1 = c * (
        -5 * t**8 / (2 * tau0**7) + 10 * t**7 / tau0**6 - 14 * t**6 / tau0**5 + 7 * t**5 / tau0**4
    )
    s2 = c * (t - tau0 / 2)
    u = tau - t
    s3 = 1 + c * (
        5 * u**8 / (2 * tau0**7) - 10 * u**7 / tau0**6 + 14 * u**6 / tau0**5 - 7 * u**5 / tau0**4
    )
    return np.where(t <= tau0, s1, np.where(t < tau - tau0, s2, s3))


def fd_times(tau: float, tau0: float, n: int = 4001) -> np.ndarray:
    """Sample times in [0, tau] away (> 1e-3 s) from the ends and phase joints."""
    t = np.linspace(0.0, tau, n)
    joints = np.array([0.0, tau0, tau - tau0, tau])
    return t[np.min(np.abs(t[:, None] - joints[None, :]), axis=1) > 1e-3]


def assert_fd_consistent(func, t: np.ndarray) -> None:
    """Each derivative k = 1..4 equals the central difference of derivative k - 1."""
    d = func(t)
    fd = (func(t + FD_STEP)[:-1] - func(t - FD_STEP)[:-1]) / (2.0 * FD_STEP)
    for k in range(1, 5):
        scale = np.max(np.abs(d[k]))
        assert scale > 0.0
        err = np.max(np.abs(fd[k - 1] - d[k])) / scale
        assert err < FD_RTOL, f"derivative {k}: relative error {err:.3e}"


def bell_partial(s: np.ndarray, n: int, k: int) -> np.ndarray:
    """Partial Bell polynomial B_{n,k}(s', s'', ...) for n <= 4 (s[j] = j-th derivative)."""
    s1, s2, s3, s4 = s[1], s[2], s[3], s[4]
    table = {
        (1, 1): s1,
        (2, 1): s2,
        (2, 2): s1**2,
        (3, 1): s3,
        (3, 2): 3 * s1 * s2,
        (3, 3): s1**3,
        (4, 1): s4,
        (4, 2): 4 * s1 * s3 + 3 * s2**2,
        (4, 3): 6 * s1**2 * s2,
        (4, 4): s1**4,
    }
    return table[(n, k)]


def cylindrical_by_composition(path: CylindricalPath, t: np.ndarray) -> np.ndarray:
    """Independent formula: x + i y = f(s(t)), f(s) = (r0 + dr s) exp(i (phi0 + dphi s)).

    f^(k)(s) = e^{i phi} [(i dphi)^k r + k dr (i dphi)^(k-1)], and Faa di Bruno in s(t):
    w^(n) = sum_k f^(k)(s) B_{n,k}(s', s'', ...).
    """
    x0, y0, z0 = path.start
    xf, yf, zf = path.target
    r0, rf = math.hypot(x0, y0), math.hypot(xf, yf)
    phi0 = math.atan2(y0, x0)
    dphi = path.swing_angle
    s = path.profile.derivatives(t)
    r = r0 + (rf - r0) * s[0]
    e = np.exp(1j * (phi0 + dphi * s[0]))
    fk = [e * ((1j * dphi) ** k * r + k * (rf - r0) * (1j * dphi) ** (k - 1)) for k in range(5)]
    out = np.empty((5, 3, t.size))
    w = [fk[0]] + [sum(fk[k] * bell_partial(s, n, k) for k in range(1, n + 1)) for n in range(1, 5)]
    for n in range(5):
        out[n, 0], out[n, 1] = w[n].real, w[n].imag
        out[n, 2] = (zf - z0) * s[n]
    out[0, 2] += z0
    return out


@pytest.fixture
def profile() -> RestToRestProfile:
    return RestToRestProfile(duration=TAU, accel_time=TAU0)


@pytest.fixture(params=KINDS)
def path(request) -> LinePath | CylindricalPath:
    return make_path(request.param, START, TARGET, TAU, TAU0)


# ---------------------------------------------------------------- profile (6.2)


def test_profile_matches_paper_formula(profile):
    t = np.linspace(-1.0, TAU + 1.0, 2201)
    expected = np.clip(paper_s(np.clip(t, 0.0, TAU), TAU, TAU0), 0.0, 1.0)
    np.testing.assert_allclose(profile.derivatives(t)[0], expected, rtol=0, atol=1e-14)


def test_profile_known_values(profile):
    d = profile.derivatives(np.array([0.0, TAU0 / 2, TAU0, TAU / 2, TAU - TAU0 / 2, TAU]))
    # s(tau0) = tau0 / (2 (tau - tau0)); s(tau/2) = 1/2; ds = 1/(tau - tau0) in phase II.
    assert d[0, 0] == 0.0 and d[0, -1] == 1.0
    assert d[0, 2] == pytest.approx(TAU0 / (2 * (TAU - TAU0)), rel=1e-14)
    assert d[0, 3] == pytest.approx(0.5, rel=1e-14)
    assert d[1, 3] == pytest.approx(1 / 15, rel=1e-14)
    assert profile.peak_rate == pytest.approx(1 / 15, rel=1e-15)
    # d2s = 140 x^3 (1 - x)^3 / (tau0 (tau - tau0)), peak at x = 1/2: 140/64/75 = 7/240.
    assert d[2, 1] == pytest.approx(7 / 240, rel=1e-13)
    assert d[2, 4] == pytest.approx(-7 / 240, rel=1e-13)
    # d3s vanishes at mid-acceleration, d4s = tau0^-3/(tau-tau0) * (-4200/16 + 8400/8 - 5040/4 + 420)
    assert abs(d[3, 1]) < 1e-15
    assert d[4, 1] == pytest.approx((-262.5 + 1050 - 1260 + 420) / (TAU0**3 * 15), rel=1e-12)


def test_profile_derivatives_match_finite_differences(profile):
    assert_fd_consistent(profile.derivatives, fd_times(TAU, TAU0))


@pytest.mark.parametrize("t_end", [0.0, TAU])
def test_profile_rest_at_both_ends(profile, t_end):
    d = profile.derivatives(t_end)
    assert d.shape == (5, 1)
    assert d[0, 0] == (0.0 if t_end == 0.0 else 1.0)
    assert np.all(np.abs(d[1:, 0]) == 0.0)


def test_profile_constant_outside_interval(profile):
    d = profile.derivatives(np.array([-100.0, -1e-9, TAU + 1e-9, 1e6]))
    np.testing.assert_array_equal(d[0], [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(np.abs(d[1:]), 0.0)


@pytest.mark.parametrize(("tau", "tau0"), [(TAU, TAU0), (10.0, 5.0), (3.0, 0.2)])
def test_profile_c4_continuity_at_joints(tau, tau0):
    prof = RestToRestProfile(tau, tau0)
    scale = np.max(np.abs(prof.derivatives(np.linspace(0.0, tau, 2001))), axis=1)
    # Over 2e-9 s, d^k changes by at most 2e-9 max|d^(k+1)|; max|d^5| = 840 / (tau0^4 (tau - tau0))
    # (|p^(5)| <= 840 on [0, 1]). A wrong coefficient would give a jump O(max|d^k|).
    slope = np.append(scale[1:], 840.0 / (tau0**4 * (tau - tau0)))
    bound = 2.5e-9 * slope + 1e-12 * scale
    for joint in (tau0, tau - tau0):
        left = prof.derivatives(joint - 1e-9)[:, 0]
        right = prof.derivatives(joint + 1e-9)[:, 0]
        at = prof.derivatives(joint)[:, 0]
        np.testing.assert_array_less(np.abs(right - left), bound)
        np.testing.assert_array_less(np.abs(at - left), bound)
        assert np.all(bound < 1e-6 * scale)


def test_profile_fifth_derivative_jumps_so_c4_is_sharp(profile):
    # d4s has a kink at tau0: one-sided slopes p^(5)(1) / (tau0^4 (tau - tau0)) with
    # p^(5)(1) = -2.5 * 6720 + 10 * 2520 - 14 * 720 + 7 * 120 = -840 (phase I) vs 0 (phase II).
    h = 1e-4
    d4 = profile.derivatives(np.array([TAU0 - h, TAU0, TAU0 + h]))[4]
    assert (d4[2] - d4[1]) / h == 0.0
    assert (d4[1] - d4[0]) / h == pytest.approx(-840.0 / (TAU0**4 * 15), rel=1e-3)


def test_profile_without_phase_two():
    prof = RestToRestProfile(duration=10.0, accel_time=5.0)
    d = prof.derivatives(np.array([0.0, 5.0, 10.0]))
    assert d[0].tolist() == pytest.approx([0.0, 0.5, 1.0], abs=1e-15)
    assert d[1, 1] == pytest.approx(1 / 5, rel=1e-14)
    assert_fd_consistent(prof.derivatives, fd_times(10.0, 5.0))


def test_profile_shapes():
    prof = RestToRestProfile(TAU, TAU0)
    assert prof.derivatives(3.0).shape == (5, 1)
    assert prof.derivatives(np.linspace(0, TAU, 7)).shape == (5, 7)
    assert prof.derivatives(np.array([], dtype=float)).shape == (5, 0)
    with pytest.raises(TrajectoryError, match="1-D"):
        prof.derivatives(np.zeros((2, 2)))
    with pytest.raises(TrajectoryError, match="finite"):
        prof.derivatives(np.array([0.0, np.nan]))


@settings(max_examples=60, deadline=None)
@given(
    duration=st.floats(min_value=0.1, max_value=1000.0),
    fraction=st.floats(min_value=0.01, max_value=0.5),
)
def test_profile_monotone_and_rate_integrates_to_one(duration, fraction):
    prof = RestToRestProfile(duration=duration, accel_time=fraction * duration)
    t = np.linspace(0.0, duration, 20001)
    d = prof.derivatives(t)
    assert np.all(np.diff(d[0]) >= -1e-15)
    assert np.all(d[1] >= 0.0)
    assert d[0, 0] == 0.0 and d[0, -1] == 1.0
    integral = float(np.sum(0.5 * (d[1][1:] + d[1][:-1]) * np.diff(t)))
    assert abs(integral - 1.0) < 1e-6
    np.testing.assert_allclose(d[0], paper_s(t, duration, fraction * duration), atol=1e-13)


# ---------------------------------------------------------------- paths


def test_make_path_kinds():
    assert isinstance(make_path("line", START, TARGET, TAU, TAU0), LinePath)
    cyl = make_path("cylindrical", START, TARGET, TAU, TAU0)
    assert isinstance(cyl, CylindricalPath)
    assert cyl.kind == "cylindrical" and cyl.duration == TAU
    assert cyl.start == START and cyl.target == TARGET


def test_path_is_frozen(path):
    with pytest.raises(dataclasses.FrozenInstanceError):
        path.start = (1.0, 1.0, -1.0)  # type: ignore[misc]


def test_path_derivatives_match_finite_differences(path):
    assert_fd_consistent(path.reference, fd_times(TAU, TAU0))


def test_path_endpoints_and_rest(path):
    ref = path.reference(np.array([0.0, TAU]))
    assert ref.shape == (5, 3, 2)
    np.testing.assert_allclose(ref[0, :, 0], START, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ref[0, :, 1], TARGET, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(np.abs(ref[1:]), 0.0)
    outside = path.reference(np.array([-5.0, TAU + 5.0]))
    np.testing.assert_array_equal(outside[0], ref[0])
    np.testing.assert_array_equal(np.abs(outside[1:]), 0.0)


def test_path_c4_continuity_at_joints(path):
    scale = np.max(np.abs(path.reference(np.linspace(0.0, TAU, 2001))), axis=(1, 2))
    for joint in (TAU0, TAU - TAU0):
        left = path.reference(joint - 1e-9)[..., 0]
        right = path.reference(joint + 1e-9)[..., 0]
        assert np.all(np.abs(right - left) < 1e-8 * scale[:, None])


def test_path_scalar_time_shape(path):
    assert path.reference(7.0).shape == (5, 3, 1)
    np.testing.assert_allclose(
        path.reference(7.0)[..., 0], path.reference(np.array([1.0, 7.0]))[..., 1], atol=1e-15
    )


def test_line_path_is_eq_6_1():
    path = make_path("line", START, TARGET, TAU, TAU0)
    t = np.linspace(-1.0, TAU + 1.0, 501)
    s = path.profile.derivatives(t)
    ref = path.reference(t)
    delta = np.subtract(TARGET, START)
    np.testing.assert_allclose(
        ref[0], np.add.outer(START, np.zeros_like(t)) + np.outer(delta, s[0])
    )
    for k in range(1, 5):
        np.testing.assert_allclose(ref[k], np.outer(delta, s[k]), rtol=0, atol=1e-15)


def test_cylindrical_matches_independent_composition_formula():
    path = make_path("cylindrical", START, TARGET, TAU, TAU0)
    t = np.linspace(-0.5, TAU + 0.5, 1001)
    ref = path.reference(t)
    other = cylindrical_by_composition(path, t)
    for k in range(5):
        scale = np.max(np.abs(other[k]))
        np.testing.assert_allclose(ref[k], other[k], rtol=0, atol=1e-12 * scale)


def test_cylindrical_radius_between_ends_and_angle_monotone():
    path = make_path("cylindrical", START, TARGET, TAU, TAU0)
    t = np.linspace(0.0, TAU, 2001)
    ref = path.reference(t)
    r = np.hypot(ref[0, 0], ref[0, 1])
    r0, rf = math.hypot(*START[:2]), math.hypot(*TARGET[:2])
    assert np.all(r <= max(r0, rf) + 1e-12) and np.all(r >= min(r0, rf) - 1e-12)
    np.testing.assert_allclose(r, r0 + (rf - r0) * path.profile.derivatives(t)[0], atol=1e-12)
    # r decreases monotonically from 5 to 2 sqrt(2); the angle grows from 0 to 3 pi / 4.
    assert np.all(np.diff(r) <= 1e-15)
    phi = np.unwrap(np.arctan2(ref[0, 1], ref[0, 0]))
    assert np.all(np.diff(phi) >= -1e-15)
    assert phi[0] == 0.0
    assert phi[-1] == pytest.approx(3 * math.pi / 4, rel=1e-14)
    assert path.swing_angle == pytest.approx(3 * math.pi / 4, rel=1e-15)
    # Angular rate about the tower: (x dy - y dx) / r^2 = dphi * ds.
    rate = (ref[0, 0] * ref[1, 1] - ref[0, 1] * ref[1, 0]) / r**2
    np.testing.assert_allclose(rate, 0.75 * math.pi * path.profile.derivatives(t)[1], atol=1e-14)
    np.testing.assert_allclose(ref[0, 2], -5.0 + 3.0 * path.profile.derivatives(t)[0], atol=1e-14)


@pytest.mark.parametrize(
    ("start_deg", "target_deg", "swing_deg"),
    [(170.0, -170.0, 20.0), (-170.0, 170.0, -20.0), (10.0, 120.0, 110.0), (90.0, -89.0, -179.0)],
)
def test_cylindrical_turns_the_shorter_way(start_deg, target_deg, swing_deg):
    a, b = math.radians(start_deg), math.radians(target_deg)
    start = (4.0 * math.cos(a), 4.0 * math.sin(a), -3.0)
    target = (3.0 * math.cos(b), 3.0 * math.sin(b), -1.0)
    path = make_path("cylindrical", start, target, 10.0, 2.0)
    assert path.swing_angle == pytest.approx(math.radians(swing_deg), rel=1e-12)
    ref = path.reference(np.linspace(0.0, 10.0, 1001))
    phi = np.unwrap(np.arctan2(ref[0, 1], ref[0, 0]))
    assert phi[-1] - phi[0] == pytest.approx(math.radians(swing_deg), rel=1e-12)
    np.testing.assert_allclose(ref[0, :, -1], target, atol=1e-13)


def test_cylindrical_pure_rotation_speed():
    # Constant radius: |v| = r |dphi| ds, tangential; centripetal acceleration r (dphi ds)^2.
    path = make_path("cylindrical", (3.0, 0.0, -2.0), (0.0, 3.0, -2.0), 8.0, 2.0)
    t = np.linspace(0.0, 8.0, 801)
    ref, s = path.reference(t), path.profile.derivatives(t)
    w = 0.5 * math.pi * s[1]
    np.testing.assert_allclose(np.hypot(ref[1, 0], ref[1, 1]), 3.0 * w, atol=1e-14)
    radial = (ref[0, 0] * ref[2, 0] + ref[0, 1] * ref[2, 1]) / 3.0
    np.testing.assert_allclose(radial, -3.0 * w**2, atol=1e-14)
    np.testing.assert_array_equal(ref[1:, 2], 0.0)


# ---------------------------------------------------------------- validation


def _raises(match_field: str, value_text: str, func, *args, **kwargs) -> str:
    with pytest.raises(TrajectoryError) as info:
        func(*args, **kwargs)
    msg = str(info.value)
    assert match_field in msg, msg
    assert value_text in msg, msg
    return msg


@pytest.mark.parametrize(
    ("duration", "text"),
    [
        (0.0, "0.0"),
        (-1.0, "-1.0"),
        (math.nan, "nan"),
        (math.inf, "inf"),
        ("20", "'20'"),
        (True, "True"),
    ],
)
def test_invalid_duration(duration, text):
    msg = _raises("trajectory.duration", text, make_path, "line", START, TARGET, duration, 1.0)
    assert "> 0" in msg or "number" in msg


@pytest.mark.parametrize(
    ("accel_time", "text"),
    [(0.0, "0.0"), (-2.0, "-2.0"), (10.5, "10.5"), (math.nan, "nan"), (None, "None")],
)
def test_invalid_accel_time(accel_time, text):
    _raises("trajectory.accel_time", text, RestToRestProfile, TAU, accel_time)


def test_accel_time_message_states_the_rule():
    msg = _raises("trajectory.accel_time", "10.5", make_path, "line", START, TARGET, 20.0, 10.5)
    assert "2 * accel_time <= trajectory.duration" in msg and "20.0" in msg


def test_accel_time_half_duration_allowed():
    for kind in KINDS:
        make_path(kind, START, TARGET, 20.0, 10.0)


@pytest.mark.parametrize("field_name", ["start", "target"])
@pytest.mark.parametrize(
    ("point", "text"),
    [
        ((5.0, 0.0), "[5.0, 0.0]"),
        ((5.0, 0.0, -1.0, 2.0), "[5.0, 0.0, -1.0, 2.0]"),
        ((5.0, math.nan, -1.0), "nan"),
        ((5.0, 1.0, -math.inf), "inf"),
        ("abc", "'abc'"),
        (5.0, "5.0"),
        ((5.0, "x", -1.0), "'x'"),
        ((3.0, 3.0, 0.0), "[3.0, 3.0, 0.0]"),
        ((3.0, 3.0, 1.5), "[3.0, 3.0, 1.5]"),
    ],
)
@pytest.mark.parametrize("kind", KINDS)
def test_invalid_points(field_name, point, text, kind):
    args = {"start": START, "target": TARGET, field_name: point}
    msg = _raises(
        f"trajectory.{field_name}", text, make_path, kind, duration=TAU, accel_time=TAU0, **args
    )
    if text.startswith("(3.0, 3.0"):
        assert "z < 0" in msg


def test_numpy_points_accepted_and_shown_as_lists():
    path = make_path("line", np.array(START), np.array(TARGET), TAU, TAU0)
    assert path.start == START and all(type(v) is float for v in path.start)
    _raises("trajectory.target", "[1.0, 1.0, 1.0]", make_path, "line", START, np.ones(3), TAU, TAU0)


@pytest.mark.parametrize("kind", ["circle", "Line", "", 3])
def test_invalid_kind(kind):
    msg = _raises("trajectory.kind", repr(kind), make_path, kind, START, TARGET, TAU, TAU0)
    assert '"line"' in msg and '"cylindrical"' in msg


@pytest.mark.parametrize(
    ("field_name", "start", "target", "text"),
    [
        ("trajectory.start", (0.3, 0.0, -5.0), TARGET, "[0.3, 0.0, -5.0]"),
        ("trajectory.target", START, (0.0, -0.2, -2.0), "[0.0, -0.2, -2.0]"),
    ],
)
@pytest.mark.parametrize("kind", KINDS)
def test_points_too_close_to_tower(field_name, start, target, text, kind):
    msg = _raises(field_name, text, make_path, kind, start, target, TAU, TAU0)
    assert "min_radius = 0.5" in msg and "tower axis" in msg


def test_cylindrical_min_radius_is_configurable():
    make_path("cylindrical", (0.3, 0.0, -5.0), TARGET, TAU, TAU0, min_radius=0.25)
    _raises(
        "trajectory.start",
        "[0.3, 0.0, -5.0]",
        make_path,
        "cylindrical",
        (0.3, 0, -5),
        TARGET,
        TAU,
        TAU0,
        min_radius=0.35,
    )
    _raises("min_radius", "-1.0", make_path, "line", START, TARGET, TAU, TAU0, min_radius=-1.0)


@pytest.mark.parametrize("target", [(-3.0, 0.0, -2.0), (-3.0, 1e-12, -2.0), (-3.0, -2e-9, -2.0)])
def test_cylindrical_opposite_target_is_ambiguous(target):
    msg = _raises(
        "trajectory.target", repr(list(target)), make_path, "cylindrical", START, target, TAU, TAU0
    )
    assert "opposite" in msg and "ambiguous" in msg


def test_cylindrical_nearly_opposite_is_fine():
    path = make_path("cylindrical", START, (-3.0, 1e-6, -2.0), TAU, TAU0)
    assert path.swing_angle == pytest.approx(math.pi - 1e-6 / 3, abs=1e-12)


def test_line_through_tower_suggests_cylindrical():
    target = (-5.0, 0.4, -5.0)  # passes 0.1998 m from the axis
    msg = _raises(
        "trajectory.target", "[-5.0, 0.4, -5.0]", make_path, "line", START, target, TAU, TAU0
    )
    assert "trajectory.start" in msg and "[5.0, 0.0, -5.0]" in msg
    assert 'kind = "cylindrical"' in msg
    assert f"{2.0 / math.hypot(10.0, 0.4):.6g} m" in msg
    # The same task is fine as a cylindrical path, and a line that clears the tower is fine.
    make_path("cylindrical", START, target, TAU, TAU0)
    make_path("line", START, target, TAU, TAU0, min_radius=0.15)


def test_line_clearance_is_segment_not_infinite_line():
    # The infinite line through these points hits the axis, the segment stays 2 m away.
    make_path("line", (4.0, 0.0, -1.0), (2.0, 0.0, -3.0), TAU, TAU0)
    # Paper data: the segment passes 10 / sqrt(53) = 1.37 m from the axis.
    make_path("line", START, TARGET, TAU, TAU0, min_radius=1.37)
    msg = _raises(
        "trajectory.kind", "'line'", make_path, "line", START, TARGET, TAU, TAU0, min_radius=1.38
    )
    assert f"{10 / math.sqrt(53):.6g} m" in msg


def test_line_exactly_through_axis_suggests_splitting():
    msg = _raises(
        "trajectory.target",
        "[-5.0, 0.0, -5.0]",
        make_path,
        "line",
        START,
        (-5.0, 0.0, -5.0),
        TAU,
        TAU0,
    )
    assert "split the maneuver" in msg


def test_profile_type_checked():
    with pytest.raises(TrajectoryError, match="profile"):
        LinePath(START, TARGET, profile=(20.0, 5.0))  # type: ignore[arg-type]

"""Scenario validation, TOML round trip, derived values."""

import dataclasses
import math

import numpy as np
import pytest

from irslc import InvalidInputError, InvalidTypeError, Scenario

# One bad value per field (a value the field's rule must reject).
BAD = {
    "n_carriers": [0, 2.5, True],
    "n_sense_subcarriers": [0, 129],
    "n_symbols": [0, -1],
    "carrier_hz": [0.0, -1.0, math.inf, math.nan],
    "bandwidth_hz": [0.0, math.nan],
    "cyclic_prefix": [-0.1, math.inf],
    "n_tx": [0, 1.0],
    "n_rx": [0, "8"],
    "element_spacing_wavelengths": [0.0, -0.5],
    "speed_of_light_mps": [0.0, math.inf],
    "bs_position_m": [(0.0,), (math.nan, 0.0), "xy"],
    "bs_axis_deg": [math.nan, math.inf],
    "cell_radius_m": [0.0, 4.0],
    "min_distance_m": [0.0, 60.0],
    "angle_min_deg": [0.0, 180.0, 175.0],
    "angle_max_deg": [180.0, 5.0],
    "n_scatterers": [-1, 1.5],
    "scatterer_clearance_m": [-1.0],
    "speed_min_mps": [math.nan, 30.0],
    "speed_max_mps": [math.inf, -1.0],
    "frame_interval_s": [0.0, 100.0, math.nan],
    "accel_psd_m2s3": [-1.0, math.nan, 1e5],
    "shadowing_corr_m": [0.0, math.inf],
    "sensing_power_w": [0.0, -1.0, math.nan],
    "noise_rad_w": [0.0, -1e-14],
    "beam": ["wide", 3],
    "beam_offset_deg": [90.0, math.nan],
    "ref_distance_m": [0.0],
    "pathloss_exponent": [0.0, -2.0],
    "shadowing_var_db2": [-1.0],
    "noise_com_w": [0.0],
    "interference_w": [-1e-9, math.inf],
    "rician_k_db": [math.nan],
    "n_downlink_taps": [-1],
    "delay_spread_s": [0.0],
    "angular_spread_deg": [-1.0],
    "p_max_w": [0.0, -50.0],
    "c_min_bits": [-1.0, math.nan],
    "i_min_bits": [-600.0],
    "eta_min": [0.0, 2e7],
    "eta_max": [0.0, 0.01],
    "n_eta": [0, 2.0],
}


def test_every_field_has_bad_values():
    assert set(BAD) == {f.name for f in dataclasses.fields(Scenario)}


@pytest.mark.parametrize("name,value", [(name, v) for name, values in BAD.items() for v in values])
def test_bad_value_raises_naming_field(name, value):
    with pytest.raises(InvalidInputError, match=rf"Scenario\.{name}\b"):
        Scenario.paper().replace(**{name: value})


def test_paper_defaults_and_derived_values():
    s = Scenario.paper()
    # docs/model.md §1 table
    assert (s.n_carriers, s.n_sense_subcarriers, s.n_symbols, s.n_tx, s.n_rx) == (128, 10, 10, 8, 8)
    assert s.subcarrier_spacing_hz == pytest.approx(781.25e3)
    assert s.symbol_time_s == pytest.approx(1.28e-6)
    assert s.element_spacing_m == pytest.approx(3e8 / (2 * 60e9))
    # docs/model.md: the paper's σ² = 1e-14 is read as the per-subcarrier noise power (W)
    assert s.sense_noise_variance_w == s.com_noise_variance_w == 1e-14
    assert len(s.etas) == s.n_eta


def test_frozen_and_replace():
    s = Scenario.paper()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.n_tx = 4
    t = s.replace(n_tx=4, n_rx=4)
    assert (t.n_tx, t.n_rx, s.n_tx) == (4, 4, 8)
    with pytest.raises(InvalidInputError, match="unknown Scenario field"):
        s.replace(n_antennas=4)


def test_toml_round_trip_is_exact(tmp_path):
    s = Scenario.paper().replace(
        sensing_power_w=0.1 + 0.2, bs_position_m=(1.0 / 3.0, -2.5), beam="paper", n_tx=16
    )
    p = tmp_path / "s.toml"
    s.to_toml(p)
    assert Scenario.from_toml(p) == s


def test_toml_missing_keys_take_defaults_and_unknown_key_raises(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("n_tx = 4\n")
    assert Scenario.from_toml(p) == Scenario.paper().replace(n_tx=4)
    p.write_text("n_tx = 4\nn_antenas = 3\n")
    with pytest.raises(InvalidInputError, match="n_antenas"):
        Scenario.from_toml(p)
    p.write_text("n_tx = 0\n")
    with pytest.raises(InvalidInputError, match=r"Scenario\.n_tx"):
        Scenario.from_toml(p)


LIMITED = [
    (n, lo, hi) for n, (lo, hi) in Scenario.limits().items() if lo is not None or hi is not None
]


def test_every_numeric_field_has_a_stated_limit():
    """Issue 10: every field whose size or scale could overflow the maths or memory is capped."""
    free = {"beam", "beam_offset_deg", "angle_min_deg", "angle_max_deg", "bs_position_m"}
    names = {f.name for f in dataclasses.fields(Scenario)} - free
    assert names <= {n for n, _, _ in LIMITED}


def _beyond(default, bound, up):
    """The first value past ``bound`` (integers by one, floats by a relative 1e-9)."""
    if isinstance(default, int):
        return int(bound) + (1 if up else -1)
    step = abs(bound) * 1e-9 or 1e-300
    return bound + step if up else bound - step


@pytest.mark.parametrize("name,lo,hi", LIMITED)
def test_a_value_beyond_its_limit_names_the_field(name, lo, hi):
    default = getattr(Scenario.paper(), name)
    for bound, up in ((lo, False), (hi, True)):
        if bound is None:
            continue
        with pytest.raises(InvalidInputError, match=rf"Scenario\.{name}\b.*limit"):
            Scenario.paper().replace(**{name: _beyond(default, bound, up)})


def test_the_fuzz_reproducers_are_refused_at_construction():
    """The aborts of issue 10: 4.8 TB and 19 TB allocations from a 'valid' scenario."""
    for kw in ({"n_rx": 10**9}, {"cell_radius_m": 1e12}, {"carrier_hz": 1e-310}):
        with pytest.raises(InvalidInputError, match=rf"Scenario\.{next(iter(kw))}"):
            Scenario(**kw)
    with pytest.raises(InvalidInputError, match="complex samples"):
        Scenario(n_rx=1024, n_symbols=4096)


#: One value of the wrong type per kind of field (issue 10 item 4).
_WRONG_TYPE = {"int": ["8", 8.0, None], "float": ["1.0", 1j, None, [1.0]], "beam": [3, None],
               "vec2": [5, "xy", (1j, 0.0), None]}  # fmt: skip


def _kind(name: str) -> str:
    rule = next(f for f in dataclasses.fields(Scenario) if f.name == name).metadata["check"]
    return "int" if rule.startswith("int") else rule if rule in ("beam", "vec2") else "float"


@pytest.mark.parametrize(
    "name,value",
    [(f.name, v) for f in dataclasses.fields(Scenario) for v in _WRONG_TYPE[_kind(f.name)]],
)
def test_a_wrong_type_is_a_type_error_naming_the_field(name, value):
    with pytest.raises(InvalidTypeError, match=rf"^Scenario\.{name} = .*, got \w+$"):
        Scenario(**{name: value})


def test_huge_integers_and_numpy_numbers():
    """An integer too large for a float is a named error, not OverflowError; NumPy numbers are
    numbers (stored as Python int / float, so the scenario equals the plain one)."""
    with pytest.raises(InvalidInputError, match=r"^Scenario\.carrier_hz = .*does not fit a float"):
        Scenario(carrier_hz=10**400)
    with pytest.raises(InvalidInputError, match=r"^Scenario\.bs_position_m"):
        Scenario(bs_position_m=(10**400, 0))
    with pytest.raises(InvalidInputError, match=r"^Scenario\.n_tx = 10{30}: must be <= 1024"):
        Scenario(n_tx=10**30)
    s = Scenario(n_tx=np.int64(4), carrier_hz=np.float32(6e10), bs_position_m=np.array([1, 2]))
    assert s == Scenario(n_tx=4, carrier_hz=float(np.float32(6e10)), bs_position_m=(1.0, 2.0))
    assert type(s.n_tx) is int and type(s.carrier_hz) is float


@pytest.mark.parametrize(
    "path,error", [(3, InvalidTypeError), (0, InvalidTypeError), (None, InvalidTypeError),
                   (b"s.toml", InvalidTypeError), ("", InvalidInputError),
                   ("/nonexistent/s.toml", InvalidInputError), ("/", InvalidInputError)],
)  # fmt: skip
def test_a_bad_path_is_a_named_error(path, error):
    """An int would be read as a file descriptor (0 = stdin); a missing file or a directory is
    InvalidInputError naming the path argument, not a bare OSError."""
    with pytest.raises(error, match=r"^path: "):
        Scenario.from_toml(path)
    with pytest.raises(error, match=r"^path: "):
        Scenario.paper().to_toml(path)


def test_a_toml_type_error_keeps_its_type_and_names_file_and_field(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("bs_position_m = 5\n")
    with pytest.raises(InvalidTypeError, match=rf"^{p}: Scenario\.bs_position_m = 5:"):
        Scenario.from_toml(p)
    p.write_bytes(b"n_tx = 4\n\xff\xfe\n")
    with pytest.raises(InvalidInputError, match="not valid TOML"):
        Scenario.from_toml(p)

"""The scenario: every parameter of the system (docs/model.md §1) and the choices of §§2–3, 5.

A :class:`Scenario` is frozen and validated at construction: a bad value raises
``irslc.InvalidInputError`` (a ``ValueError``; a wrong type also a ``TypeError``) naming the
field and the value. Units are SI and in the field names; angles are
degrees here (the user's edge) and radians everywhere inside the code.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, NoReturn

import tomllib

from irslc._util import InvalidInputError, InvalidTypeError, check_path

BEAMS = ("steered", "paper")
#: The most complex samples one frame's echo (or transmit block) may hold: 2^24, 256 MiB.
MAX_FRAME_SAMPLES = 2**24


def _spec(default: Any, doc: str, check: str = "", **bounds: Any) -> Any:
    """A dataclass field carrying its documentation and validation rule in metadata."""
    return field(default=default, metadata={"doc": doc, "check": check, **bounds})


@dataclass(frozen=True)
class Scenario:
    """All parameters of one simulated IRSLC cell (docs/model.md §1).

    Defaults are the paper's Section V values (``Scenario.paper()``); the free numbers the
    paper does not give (sensing power, other-cell interference, the downlink multipath, the
    η grid) are the project's calibrated choices, documented in ``docs/model.md`` §8. Every
    field is a keyword argument of the constructor, validated at construction against its
    rule and its stated range (:meth:`limits`); NumPy numbers are stored as Python ``int`` /
    ``float``. Units are SI and in the field names; angles are degrees here only.

    Attributes
    ----------
    FIELDS
        (one entry per field, written at import from the field's metadata: its meaning, unit,
        rule and stated range, as :meth:`describe` and :meth:`limits` give them)

    Raises
    ------
    InvalidInputError
        A field outside its rule or range, or two fields that contradict each other (e.g.
        ``n_sense_subcarriers > n_carriers``, a frame of more than 2^24 samples), naming the
        field and the value.
    InvalidTypeError
        A field of the wrong type (e.g. a float for an integer field, a str for a number).

    Examples
    --------
    >>> import irslc
    >>> s = irslc.Scenario.paper()
    >>> s.n_carriers, s.subcarrier_spacing_hz
    (128, 781250.0)
    >>> s.replace(n_tx=4, n_rx=4).n_tx
    4
    """

    # --- OFDM frame (docs/model.md §1) ---
    n_carriers: int = _spec(128, "N, carriers in the system band", "int>=1", hi=65536)
    n_sense_subcarriers: int = _spec(
        10, "N_c, sensing subcarriers in one coherence band", "int>=1", hi=4096
    )
    n_symbols: int = _spec(10, "M, OFDM symbols per sensing frame", "int>=1", hi=4096)
    carrier_hz: float = _spec(
        60e9, "f_c, carrier frequency (Hz)", "pos", lo=1000000.0, hi=10000000000000.0
    )
    bandwidth_hz: float = _spec(
        100e6, "B = 1/T_s, system bandwidth (Hz)", "pos", lo=1000.0, hi=1000000000000.0
    )
    cyclic_prefix: float = _spec(
        0.0, "cyclic-prefix ratio: T_sym = N T_s (1 + cp)", "nonneg", hi=10.0
    )
    n_tx: int = _spec(8, "N_T, transmit ULA elements", "int>=1", hi=1024)
    n_rx: int = _spec(8, "N_R, receive ULA elements", "int>=1", hi=1024)
    element_spacing_wavelengths: float = _spec(
        0.5, "d_A in carrier wavelengths (0.5 = half wavelength)", "pos", lo=0.001, hi=100.0
    )
    speed_of_light_mps: float = _spec(
        3e8, "c, speed of light (m/s)", "pos", lo=1000000.0, hi=1000000000.0
    )
    # --- geometry (docs/model.md §2) ---
    bs_position_m: tuple[float, float] = _spec((0.0, 0.0), "Q_BS, BS array position (m)", "vec2")
    bs_axis_deg: float = _spec(
        0.0,
        "direction of the ULA axis e_x in the world frame (deg)",
        "finite",
        lo=-3600.0,
        hi=3600.0,
    )
    cell_radius_m: float = _spec(50.0, "R, cell radius (m)", "pos", hi=10000.0)
    min_distance_m: float = _spec(5.0, "d_min, nearest UE/building distance (m)", "pos", lo=0.001)
    angle_min_deg: float = _spec(
        10.0, "smallest UE/building angle from the array axis (deg)", "angle"
    )
    angle_max_deg: float = _spec(
        170.0, "largest UE/building angle from the array axis (deg)", "angle"
    )
    n_scatterers: int = _spec(2, "K, indirect (building) reflection paths", "int>=0", hi=32)
    scatterer_clearance_m: float = _spec(
        1.0, "least distance between a building and the UE (m)", "nonneg", hi=10000.0
    )
    speed_min_mps: float = _spec(
        0.0, "lower end of the UE radial speed U[min, max] (m/s)", "finite", lo=-10000.0, hi=10000.0
    )
    speed_max_mps: float = _spec(
        20.0,
        "upper end of the UE radial speed U[min, max] (m/s)",
        "finite",
        lo=-10000.0,
        hi=10000.0,
    )
    # --- a moving UE (docs/model.md §10; irslc.draw_trajectory, irslc.track) ---
    frame_interval_s: float = _spec(
        0.01, "T_f, time between two sensing frames of a trajectory (s)", "pos", lo=1e-6, hi=10.0
    )
    accel_psd_m2s3: float = _spec(
        1.0,
        "q, spectral density of the white acceleration of the nearly-constant-velocity model"
        " (m²/s³)",
        "nonneg",
        hi=1e4,
    )
    shadowing_corr_m: float = _spec(
        10.0, "d_corr, decorrelation distance of the shadowing along a trajectory (m)", "pos",
        lo=1e-3, hi=1e6,
    )  # fmt: skip
    # --- sensing phase (docs/model.md §3) ---
    sensing_power_w: float = _spec(
        1e-6, "P_sense, transmit power per sensing subcarrier (W)", "pos", lo=1e-30, hi=1000000.0
    )
    noise_rad_w: float = _spec(
        1e-14,
        "σ_R², sensing noise power per subcarrier (W); see docs/model.md",
        "pos",
        lo=1e-30,
        hi=1000000.0,
    )
    beam: str = _spec(
        "steered", "sensing beam: 'steered' (at a prior direction) or 'paper' (eq. 50)", "beam"
    )
    beam_offset_deg: float = _spec(
        3.0, "default prior direction = true UE angle + this offset (deg), steered beam", "offset"
    )
    # --- communication phase (docs/model.md §5) ---
    ref_distance_m: float = _spec(
        1.0, "d_0, path-loss reference distance (m)", "pos", lo=0.001, hi=1000.0
    )
    pathloss_exponent: float = _spec(2.9, "ε, path-loss exponent", "pos", lo=0.1, hi=10.0)
    shadowing_var_db2: float = _spec(
        5.7, "σ_ζ², log-normal shadowing variance (dB²)", "nonneg", hi=1000.0
    )
    noise_com_w: float = _spec(
        1e-14, "σ_C², communication noise power per subcarrier (W)", "pos", lo=1e-30, hi=1000000.0
    )
    interference_w: float = _spec(
        1e-14, "I_n, other-cell sensing interference per subcarrier (W)", "nonneg", hi=1000000.0
    )
    rician_k_db: float = _spec(
        3.0, "D4: Rician K-factor of the downlink (dB)", "finite", lo=-100.0, hi=100.0
    )
    n_downlink_taps: int = _spec(8, "D4: scattered downlink taps", "int>=0", hi=1024)
    delay_spread_s: float = _spec(
        50e-9, "D4: RMS delay spread of the scattered taps (s)", "pos", lo=1e-15, hi=0.001
    )
    angular_spread_deg: float = _spec(
        15.0, "D4: std of the taps' departure angles (deg)", "nonneg", hi=180.0
    )
    # --- allocation (docs/model.md §6) ---
    p_max_w: float = _spec(
        50.0, "P_max, per-subcarrier power cap (W)", "pos", lo=1e-30, hi=1000000000.0
    )
    c_min_bits: float = _spec(
        200.0, "C_min, communication sum rate target (bit/s/Hz)", "nonneg", hi=1000000000.0
    )
    i_min_bits: float = _spec(
        550.0, "I_min, sensing mutual information target (bit/s/Hz)", "nonneg", hi=1000000000.0
    )
    eta_min: float = _spec(
        1.0, "smallest η of the figures' η grid (Algorithm 4 is exact)", "pos", lo=1e-300, hi=1e300
    )
    eta_max: float = _spec(1e7, "largest η of the figures' η grid", "pos", lo=1e-300, hi=1e300)
    n_eta: int = _spec(200, "points of the (log-spaced) η grid", "int>=1", hi=1000000)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = _check(f.name, f.metadata["check"], getattr(self, f.name))
            lo, hi = f.metadata.get("lo"), f.metadata.get("hi")
            if lo is not None and value < lo:
                _bad(f.name, value, f"must be >= {lo!r} (the stated limit, docs/model.md §1)")
            if hi is not None and value > hi:
                _bad(f.name, value, f"must be <= {hi!r} (the stated limit, docs/model.md §1)")
            object.__setattr__(self, f.name, value)
        self._check_relations()

    def _check_relations(self) -> None:
        if self.n_sense_subcarriers > self.n_carriers:
            _bad(
                "n_sense_subcarriers",
                self.n_sense_subcarriers,
                f"must be <= Scenario.n_carriers = {self.n_carriers}",
            )
        if not self.cell_radius_m > self.min_distance_m:
            _bad(
                "cell_radius_m",
                self.cell_radius_m,
                f"must be > Scenario.min_distance_m = {self.min_distance_m}",
            )
        if not self.angle_min_deg < self.angle_max_deg:
            _bad(
                "angle_max_deg",
                self.angle_max_deg,
                f"must be > Scenario.angle_min_deg = {self.angle_min_deg}",
            )
        if not self.speed_min_mps <= self.speed_max_mps:
            _bad(
                "speed_max_mps",
                self.speed_max_mps,
                f"must be >= Scenario.speed_min_mps = {self.speed_min_mps}",
            )
        samples = self.n_sense_subcarriers * self.n_symbols * max(self.n_tx, self.n_rx)
        if samples > MAX_FRAME_SAMPLES:
            _bad(
                "n_rx" if self.n_rx >= self.n_tx else "n_tx",
                max(self.n_tx, self.n_rx),
                f"one frame would hold N_c·M·max(N_T, N_R) = {samples} complex samples"
                f" ({16 * samples / 2**30:.1f} GiB); at most {MAX_FRAME_SAMPLES} (docs/model.md §1)",
            )
        if not self.eta_min < self.eta_max:
            _bad("eta_max", self.eta_max, f"must be > Scenario.eta_min = {self.eta_min}")

    # ----- constructors and conversions -----
    @classmethod
    def paper(cls) -> Scenario:
        """The paper's Section V setup with the project's calibrated free numbers.

        Returns
        -------
        Scenario
            ``Scenario()``: every field at its default (docs/model.md §1, §8).
        """
        return cls()

    def replace(self, **changes: Any) -> Scenario:
        """Return a copy with some fields changed, validated like a new scenario.

        Parameters
        ----------
        **changes
            Field name → new value.

        Returns
        -------
        Scenario
            The changed copy (``self`` is frozen and unchanged).

        Raises
        ------
        InvalidInputError
            An unknown field name, or a new value outside its rule or range.
        InvalidTypeError
            A new value of the wrong type.
        """
        names = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise InvalidInputError(
                f"{', '.join(unknown)}: unknown Scenario field(s); valid: {sorted(names)}"
            )
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        """Read a scenario from a flat TOML file; missing keys take the defaults.

        An unknown key is an error, not silently ignored.

        Parameters
        ----------
        path : str or os.PathLike
            The TOML file (keys are field names, e.g. ``n_tx = 4``).

        Returns
        -------
        Scenario
            The validated scenario.

        Raises
        ------
        InvalidInputError
            A file that cannot be read (naming ``path``), invalid TOML, an unknown key or a bad
            value (the message starts with the file name).
        InvalidTypeError
            ``path`` is not a str or path, or a value of the wrong type.
        """
        path = check_path("path", path)
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except OSError as e:
            raise InvalidInputError(f"path: cannot read {path!r}: {e.strerror or e}") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise InvalidInputError(f"{path}: not valid TOML: {e}") from None
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InvalidInputError(
                f"{path}: unknown Scenario key(s) {unknown}; valid keys: {sorted(names)}"
            )
        try:
            return cls(**data)
        except InvalidInputError as e:
            raise type(e)(f"{path}: {e}") from None

    def to_toml(self, path: str | Path) -> None:
        """Write every field as flat TOML, floats with full precision (the round trip is exact).

        Each line carries the field's documentation as a comment.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (overwritten).

        Raises
        ------
        InvalidInputError
            The file cannot be written (naming ``path``).
        InvalidTypeError
            ``path`` is not a str or path.
        """
        path = check_path("path", path)
        lines = ["# irslc scenario (units in the key names; see docs/model.md)"]
        for f in fields(self):
            lines.append(f"{f.name} = {_toml_value(getattr(self, f.name))}  # {f.metadata['doc']}")
        try:
            Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
        except OSError as e:
            raise InvalidInputError(f"path: cannot write {path!r}: {e.strerror or e}") from None

    def as_dict(self) -> dict[str, Any]:
        """Return every field as a dict.

        Returns
        -------
        dict of str to int, float, str or tuple
            Field name → value, in the field order (``Scenario(**s.as_dict()) == s``).
        """
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # ----- derived values (read-only) -----
    @property
    def subcarrier_spacing_hz(self) -> float:
        """Δf = B / N (Hz)."""
        return self.bandwidth_hz / self.n_carriers

    @property
    def symbol_time_s(self) -> float:
        """T_sym = N T_s (1 + cp) (s)."""
        return self.n_carriers / self.bandwidth_hz * (1.0 + self.cyclic_prefix)

    @property
    def wavelength_m(self) -> float:
        """λ_c = c / f_c (m)."""
        return self.speed_of_light_mps / self.carrier_hz

    @property
    def element_spacing_m(self) -> float:
        """d_A (m)."""
        return self.element_spacing_wavelengths * self.wavelength_m

    @property
    def sense_noise_variance_w(self) -> float:
        """Per-subcarrier sensing noise power σ_R² (W): the variance of each echo sample."""
        return self.noise_rad_w

    @property
    def com_noise_variance_w(self) -> float:
        """Per-subcarrier communication noise power σ_C² (W)."""
        return self.noise_com_w

    @property
    def axis(self) -> tuple[float, float]:
        """e_x: the unit vector of the array axis in the world frame, ``bs_axis_deg`` from x."""
        a = math.radians(self.bs_axis_deg)
        return (math.cos(a), math.sin(a))

    @property
    def normal(self) -> tuple[float, float]:
        """e_y: the array axis turned by +90°; the scene lies where (Q − Q_BS)·e_y > 0."""
        ex, ey = self.axis
        return (-ey, ex)

    @property
    def etas(self) -> Any:
        """The η grid of the paper's Figs. 4–5 curves: (n_eta,) float64, log-spaced.

        From ``eta_min`` to ``eta_max`` (docs/model.md §6.5). Algorithm 4 itself is exact over
        every distinct η-split and needs no grid (docs/model.md §6.4).
        """
        import numpy as np

        return np.geomspace(self.eta_min, self.eta_max, self.n_eta)

    def frame_kwargs(self) -> dict[str, Any]:
        """Return the keyword arguments of ``irslc._core.Frame`` for this scenario.

        Returns
        -------
        dict of str to float, int or tuple
            ``carrier_hz, subcarrier_spacing_hz, n_sub, n_sym, n_tx, n_rx, symbol_time_s,
            spacing_m, c, origin, axis`` in SI units (m, s, Hz, m/s).
        """
        return dict(
            carrier_hz=self.carrier_hz,
            subcarrier_spacing_hz=self.subcarrier_spacing_hz,
            n_sub=self.n_sense_subcarriers,
            n_sym=self.n_symbols,
            n_tx=self.n_tx,
            n_rx=self.n_rx,
            symbol_time_s=self.symbol_time_s,
            spacing_m=self.element_spacing_m,
            c=self.speed_of_light_mps,
            origin=self.bs_position_m,
            axis=self.axis,
        )

    def frame(self) -> Any:
        """Return the Rust frame configuration of this scenario.

        Returns
        -------
        irslc._core.Frame
            Built from :meth:`frame_kwargs`.
        """
        from irslc._core import Frame

        return Frame(**self.frame_kwargs())

    @classmethod
    def limits(cls) -> dict[str, tuple[float | None, float | None]]:
        """Return the stated range of every field, beyond its basic rule.

        Inside these ranges the maths stays finite and a frame fits in memory (docs/model.md
        §1). Relations between fields are checked as well (e.g. the echo of one frame,
        N_c · M · max(N_T, N_R) complex samples, is at most 2^24).

        Returns
        -------
        dict of str to (float or None, float or None)
            Field name → (lowest, highest) accepted value; None = no limit on that side.
        """
        return {f.name: (f.metadata.get("lo"), f.metadata.get("hi")) for f in fields(cls)}

    @classmethod
    def describe(cls) -> dict[str, str]:
        """Return the documentation of every field.

        Returns
        -------
        dict of str to str
            Field name → its meaning with its unit (as in the TOML comments).
        """
        return {f.name: f.metadata["doc"] for f in fields(cls)}


_RULES = {
    "int>=0": "an integer ≥ 0",
    "int>=1": "an integer ≥ 1",
    "pos": "> 0",
    "nonneg": "≥ 0",
    "finite": "finite",
    "angle": "in (0, 180) deg",
    "offset": "in (−90, 90) deg",
    "beam": "one of 'steered', 'paper'",
    "vec2": "a pair of finite numbers within 1e7 m of the origin",
}


def _field_docs() -> str:
    """The ``Attributes`` entries of :class:`Scenario`'s docstring, one per field, written from
    the field metadata (the one source of :meth:`Scenario.describe`, ``limits`` and the TOML
    comments) so that the docstring cannot fall out of step with the fields."""
    lines = []
    for f in fields(Scenario):
        lo, hi = f.metadata.get("lo"), f.metadata.get("hi")
        bounds = (
            f"; stated range [{lo:g}, {hi:g}]" if lo is not None and hi is not None
            else f"; at most {hi:g}" if hi is not None
            else f"; at least {lo:g}" if lo is not None
            else ""
        )  # fmt: skip
        lines.append(f"    {f.name} : {f.type}, default {f.default!r}")
        lines.append(f"        {f.metadata['doc']}; {_RULES[f.metadata['check']]}{bounds}.")
    return "\n".join(lines)


_FIELDS_PLACEHOLDER = """    FIELDS
        (one entry per field, written at import from the field's metadata: its meaning, unit,
        rule and stated range, as :meth:`describe` and :meth:`limits` give them)"""
if Scenario.__doc__:  # None under python -OO
    Scenario.__doc__ = Scenario.__doc__.replace(_FIELDS_PLACEHOLDER, _field_docs())


def _bad(
    name: str, value: Any, why: str, error: type[InvalidInputError] = InvalidInputError
) -> NoReturn:
    raise error(f"Scenario.{name} = {value!r}: {why}")


def _bad_type(name: str, value: Any, why: str) -> NoReturn:
    _bad(name, value, f"{why}, got {type(value).__name__}", InvalidTypeError)


def _check(name: str, rule: str, value: Any) -> Any:
    if rule.startswith("int"):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            _bad_type(name, value, "must be an integer")
        value = int(value)
        low = int(rule.split(">=")[1])
        if value < low:
            _bad(name, value, f"must be >= {low}")
        return value
    if rule == "beam":
        if not isinstance(value, str):
            _bad_type(name, value, f"must be one of {BEAMS}")
        if value not in BEAMS:
            _bad(name, value, f"must be one of {BEAMS}")
        return value
    if rule == "vec2":
        if isinstance(value, str | bytes) or not all(
            isinstance(c, numbers.Real) and not isinstance(c, bool) for c in _items(value)
        ):
            _bad_type(name, value, "must be a pair of finite numbers")
        try:
            pair = tuple(float(c) for c in value)
        except OverflowError:
            _bad(name, value, "must be a pair of finite numbers")
        if len(pair) != 2 or not all(math.isfinite(c) for c in pair):
            _bad(name, value, "must be a pair of finite numbers")
        if any(abs(c) > 1e7 for c in pair):
            _bad(name, value, "must be within 1e7 m of the origin (the stated limit)")
        return pair
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        _bad_type(name, value, "must be a real number")
    try:
        v = float(value)
    except OverflowError:
        _bad(name, value, "does not fit a float")
    if not math.isfinite(v):
        _bad(name, value, "must be finite")
    if rule == "pos" and not v > 0:
        _bad(name, value, "must be > 0")
    if rule == "nonneg" and not v >= 0:
        _bad(name, value, "must be >= 0")
    if rule == "angle" and not 0 < v < 180:
        _bad(name, value, "must be in (0, 180) degrees")
    if rule == "offset" and not abs(v) < 90:
        _bad(name, value, "must be in (-90, 90) degrees")
    return v


def _items(value: Any) -> list[Any]:
    """The items of an iterable (an empty list for a non-iterable, which fails the check)."""
    try:
        return list(value)
    except TypeError:
        return [None]


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(c) for c in v) + "]"
    raise InvalidTypeError(f"cannot write {v!r} as TOML")

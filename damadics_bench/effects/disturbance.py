"""Disturbance models: what a calibrated model leaves in the residuals of X and F, as a random process that a
simulation replays on top of the model's outputs.

Per output signal, in % of span, a disturbance is white noise plus coloured components, each with a centre
frequency, a width and an RMS:

- ``line``: a sinusoid at ``frequency_hz`` of RMS ``rms`` (amplitude ``rms * sqrt(2)``) and random phase;
- ``band``: a resonance, the second-order autoregression whose poles sit at ``frequency_hz`` with the damping that
  gives a half-power width of ``width_hz``;
- ``low-pass``: first-order autoregressive noise, flat below ``width_hz / 2`` and falling above it (centred on 0 Hz,
  half-power width ``width_hz`` counted over negative and positive frequencies, as for a band).

A component's process at a sample time ``dt`` follows from its continuous-time poles: radius ``exp(-pi width dt)``,
angle ``2 pi frequency dt``, so the same model is replayed at any sample time whose Nyquist frequency is not below
its components. ``white_rms`` is the RMS per sample of the white part as the record shows it, the transducers' own noise
included: a simulation with noise on adds ``sqrt(white_rms^2 - sigma^2)`` on top of its own transducer noise
(sigma), so the reading's white level is the measured one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy import signal as sps

from .._validation import Number, fail
from ..errors import ModelError

KINDS = ("line", "band", "low-pass")
#: The signals a disturbance model describes: the two outputs calibration compares with a record.
SIGNALS = ("X", "F")
#: Entropy mixed with the scenario seed for the disturbance streams (one per signal), apart from the transducers'.
DISTURBANCE_SEED = 2001_10_11


class ComponentSpec(BaseModel):
    """One coloured component of a disturbance (``damadics schema --kind model``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["line", "band", "low-pass"] = Field(
        description="line: a sinusoid of random phase; band: a resonance (2nd-order autoregression); low-pass: "
                    "1st-order autoregressive noise centred on 0 Hz")
    frequency_hz: Number = Field(0.0, ge=0, description="centre frequency [Hz] (0 for a low-pass component)")
    width_hz: Number = Field(0.0, ge=0, description="half-power width [Hz] (0 for a line)")
    rms: Number = Field(gt=0, description="RMS of the component [% of span]")

    @model_validator(mode="after")
    def _shape(self):
        if self.kind == "line" and (self.frequency_hz <= 0 or self.width_hz != 0):
            raise fail("a line needs frequency_hz > 0 and width_hz 0, got frequency_hz "
                       f"{self.frequency_hz:g}, width_hz {self.width_hz:g}")
        if self.kind == "band" and (self.frequency_hz <= 0 or self.width_hz <= 0):
            raise fail("a band needs frequency_hz > 0 and width_hz > 0, got frequency_hz "
                       f"{self.frequency_hz:g}, width_hz {self.width_hz:g}")
        if self.kind == "low-pass" and (self.frequency_hz != 0 or self.width_hz <= 0):
            raise fail("a low-pass component needs frequency_hz 0 and width_hz > 0, got frequency_hz "
                       f"{self.frequency_hz:g}, width_hz {self.width_hz:g}")
        return self


class SignalDisturbanceSpec(BaseModel):
    """The disturbance of one signal."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    white_rms: Number = Field(ge=0, description="RMS per sample of the white part [% of span], the transducer "
                                                "noise included")
    components: list[ComponentSpec] = Field(default_factory=list, description="coloured components")


class DisturbanceSpec(BaseModel):
    """The ``disturbance:`` section of a calibrated model file: per output signal, what the model leaves in the
    record's residuals, replayed by every noisy simulation that names the model."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    sample_time_s: Optional[Number] = Field(None, gt=0, description="sample time of the record it was measured on "
                                                                    "[s] (information)")
    window_s: Optional[list[Number]] = Field(None, min_length=2, max_length=2,
                                             description="[start, stop) of the residuals it was fitted to [s] "
                                                         "(information)")
    X: Optional[SignalDisturbanceSpec] = Field(None, description="stem position X")
    F: Optional[SignalDisturbanceSpec] = Field(None, description="flow F")


@dataclass(frozen=True)
class Component:
    kind: str
    frequency_hz: float
    width_hz: float
    rms: float

    def poles(self, sample_time_s: float) -> tuple[float, float]:
        """(radius, angle [rad per sample]) of the component's poles at the sample time."""
        return math.exp(-math.pi * self.width_hz * sample_time_s), 2.0 * math.pi * self.frequency_hz * sample_time_s

    def ar(self, sample_time_s: float) -> np.ndarray:
        """Autoregressive polynomial [1, -phi1, ...] at the sample time (band: 2nd order; low-pass: 1st)."""
        rho, theta = self.poles(sample_time_s)
        if self.kind == "low-pass":
            return np.array([1.0, -rho])
        return np.array([1.0, -2.0 * rho * math.cos(theta), rho * rho])

    def innovation_sd(self, sample_time_s: float) -> float:
        """Standard deviation of the white innovation that gives the process its RMS [% of span]."""
        return self.rms / math.sqrt(_gamma(self.ar(sample_time_s))[0])

    def psd(self, f: np.ndarray, sample_time_s: float) -> np.ndarray:
        """One-sided power spectral density [%^2/Hz] at frequencies ``f`` [Hz]; 0 for a line (a line has power
        but no density)."""
        f = np.asarray(f, dtype=float)
        if self.kind == "line":
            return np.zeros_like(f)
        a = self.ar(sample_time_s)
        z = np.exp(-2j * np.pi * f * sample_time_s)
        den = np.abs(sum(c * z**i for i, c in enumerate(a))) ** 2
        return 2.0 * sample_time_s * self.innovation_sd(sample_time_s) ** 2 / den

    def sample(self, n: int, sample_time_s: float, rng: np.random.Generator) -> np.ndarray:
        if self.kind == "line":
            phase = rng.uniform(0.0, 2.0 * math.pi)
            t = np.arange(n) * sample_time_s
            return self.rms * math.sqrt(2.0) * np.sin(2.0 * math.pi * self.frequency_hz * t + phase)
        a = self.ar(sample_time_s)
        gamma = _gamma(a)
        p = len(a) - 1
        # the process in its stationary state from the first sample: the p values before it drawn from the
        # stationary covariance
        cov = np.array([[gamma[abs(i - j)] for j in range(p)] for i in range(p)])
        before = np.linalg.cholesky(cov) @ rng.standard_normal(p)
        e = rng.standard_normal(n)
        zi = sps.lfiltic([1.0], a, y=before)
        sd = self.innovation_sd(sample_time_s)
        return sd * sps.lfilter([1.0], a, e, zi=zi)[0]


def _gamma(a: np.ndarray) -> np.ndarray:
    """Autocovariances at lags 0..p-1 of the AR process with polynomial ``a`` (order p = 1 or 2), unit innovation."""
    if len(a) == 2:
        phi = -a[1]
        return np.array([1.0 / (1.0 - phi * phi)])
    phi1, phi2 = -a[1], -a[2]
    g0 = (1.0 - phi2) / ((1.0 + phi2) * ((1.0 - phi2) ** 2 - phi1 * phi1))
    return np.array([g0, phi1 * g0 / (1.0 - phi2)])


@dataclass(frozen=True)
class SignalDisturbance:
    white_rms: float
    components: tuple[Component, ...] = ()

    def psd(self, f: np.ndarray, sample_time_s: float) -> np.ndarray:
        """One-sided power spectral density [%^2/Hz] of the white part and the bands (lines excluded)."""
        out = np.full(np.shape(f), 2.0 * sample_time_s * self.white_rms**2)
        for c in self.components:
            out = out + c.psd(f, sample_time_s)
        return out

    @property
    def rms(self) -> float:
        """RMS of the whole disturbance [% of span]."""
        return math.sqrt(self.white_rms**2 + sum(c.rms**2 for c in self.components))

    def sample(self, n: int, sample_time_s: float, rng: np.random.Generator, *,
               own_noise_rms: float = 0.0) -> np.ndarray:
        """``n`` samples [% of span]; the white part is reduced by ``own_noise_rms``, the noise the simulator's
        transducer adds itself (in quadrature)."""
        nyquist = 0.5 / sample_time_s
        for c in self.components:
            if c.frequency_hz > nyquist:
                raise ModelError(f"disturbance: a {c.kind} at {c.frequency_hz:g} Hz lies above the Nyquist "
                                 f"frequency {nyquist:g} Hz of the sample time {sample_time_s:g} s; sample at "
                                 f"most every {0.5 / c.frequency_hz:.3g} s")
        white = math.sqrt(max(self.white_rms**2 - own_noise_rms**2, 0.0))
        out = white * rng.standard_normal(n)
        for c in self.components:
            out += c.sample(n, sample_time_s, rng)
        return out

    def to_dict(self) -> dict:
        return {"white_rms": float(self.white_rms),
                "components": [{"kind": c.kind, "frequency_hz": float(c.frequency_hz),
                                "width_hz": float(c.width_hz), "rms": float(c.rms)} for c in self.components]}


@dataclass(frozen=True)
class Disturbance:
    signals: dict[str, SignalDisturbance] = field(default_factory=dict)
    sample_time_s: float | None = None
    window_s: tuple[float, float] | None = None

    @classmethod
    def from_spec(cls, spec: DisturbanceSpec) -> Disturbance:
        signals = {}
        for name in SIGNALS:
            s = getattr(spec, name)
            if s is not None:
                signals[name] = SignalDisturbance(
                    white_rms=s.white_rms,
                    components=tuple(Component(c.kind, c.frequency_hz, c.width_hz, c.rms) for c in s.components))
        return cls(signals=signals, sample_time_s=spec.sample_time_s,
                   window_s=tuple(spec.window_s) if spec.window_s else None)

    def to_dict(self) -> dict:
        out: dict = {}
        if self.sample_time_s is not None:
            out["sample_time_s"] = float(self.sample_time_s)
        if self.window_s is not None:
            out["window_s"] = [float(v) for v in self.window_s]
        out.update({name: self.signals[name].to_dict() for name in SIGNALS if name in self.signals})
        return out

    def generators(self, seed: int) -> dict[str, np.random.Generator]:
        """One generator per signal, from the scenario seed, apart from the transducer noise streams."""
        return {name: np.random.default_rng(np.random.SeedSequence([int(seed), DISTURBANCE_SEED, i]))
                for i, name in enumerate(SIGNALS)}

    def sample(self, n: int, sample_time_s: float, seed: int, *, own_noise_rms: float = 0.0) -> dict[str, np.ndarray]:
        """``n`` samples of each signal's disturbance [% of span], the same for the same seed."""
        rngs = self.generators(seed)
        return {name: d.sample(n, sample_time_s, rngs[name], own_noise_rms=own_noise_rms)
                for name, d in self.signals.items()}

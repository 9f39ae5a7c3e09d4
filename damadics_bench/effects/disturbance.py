"""Disturbance models: what a calibrated model leaves in the residuals of X and F, as a random process that a
simulation replays on top of the model's outputs.

Per output signal, in % of span, a disturbance is white noise plus coloured components, each with a centre
frequency, a width and an RMS:

- ``line``: a sinusoid at ``frequency_hz`` of RMS ``rms`` (amplitude ``rms * sqrt(2)``) and random phase;
- ``band``: a resonance, the second-order autoregression whose poles sit at ``frequency_hz`` with the damping that
  gives a half-power width of ``width_hz``;
- ``low-pass``: first-order autoregressive noise, flat below ``width_hz / 2`` and falling above it (centred on 0 Hz,
  half-power width ``width_hz`` counted over negative and positive frequencies, as for a band);
- ``spikes``: isolated single-sample outliers, ``rate_hz`` of them per second on average (a Bernoulli draw per
  sample), of random sign, their sizes normal or Laplace (``sizes``) with RMS ``rms`` (the size of one spike, not
  the component's RMS, which is ``rms * sqrt(rate_hz * dt)`` at sample time ``dt``).

The white part's and the coloured components' innovations are normal by default. A plant's residual is often
heavier-tailed: ``innovations`` draws them instead, scaled to unit variance, from a Student-t distribution of
``dof`` degrees of freedom or from a scale mixture of two normals (a share ``weight`` of the draws ``scale`` times
wider than the others), so the replay keeps the spectrum and has the tails (excess kurtosis ``6 / (dof - 4)`` of an
innovation for the t; for the mixture ``3 (w k^4 + 1 - w) / (w k^2 + 1 - w)^2 - 3``). A mixture with
``duration_s`` draws its wide spells as a two-state Markov chain whose wide spells last ``duration_s`` on average
(the share of time in them still ``weight``): a residual whose level comes and goes in bursts (volatility
clustering), whose tails a filter of independent draws averages away.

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

from .._validation import Number, fail
from ..errors import ModelError

KINDS = ("line", "band", "low-pass", "spikes")
#: The kind of residual structure (effects.library.STRUCTURE_KINDS) each component and the tails model explain.
EXPLAINS = {"line": "line", "band": "band", "low-pass": "drift", "spikes": "outliers", "innovations": "outliers"}
SIZES = ("normal", "laplace")
INNOVATIONS = ("normal", "student-t", "mixture")
#: The signals a disturbance model describes: the two outputs calibration compares with a record.
SIGNALS = ("X", "F")
#: Entropy mixed with the scenario seed for the disturbance streams (one per signal), apart from the transducers'.
DISTURBANCE_SEED = 2001_10_11


class ComponentSpec(BaseModel):
    """One coloured component of a disturbance (``damadics schema --kind model``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["line", "band", "low-pass", "spikes"] = Field(
        description="line: a sinusoid of random phase; band: a resonance (2nd-order autoregression); low-pass: "
                    "1st-order autoregressive noise centred on 0 Hz; spikes: isolated single-sample outliers")
    frequency_hz: Number = Field(0.0, ge=0, description="centre frequency [Hz] (0 for a low-pass component and "
                                                        "spikes)")
    width_hz: Number = Field(0.0, ge=0, description="half-power width [Hz] (0 for a line and spikes)")
    rms: Number = Field(gt=0, description="RMS of the component [% of span]; for spikes the RMS size of one spike")
    rate_hz: Number = Field(0.0, ge=0, description="spikes: their mean number per second [Hz] (0 for the others)")
    sizes: Literal["normal", "laplace"] = Field("normal", description="spikes: the distribution of their sizes")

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
        if self.kind == "spikes" and (self.rate_hz <= 0 or self.frequency_hz != 0 or self.width_hz != 0):
            raise fail("spikes need rate_hz > 0 and frequency_hz, width_hz 0, got rate_hz "
                       f"{self.rate_hz:g}, frequency_hz {self.frequency_hz:g}, width_hz {self.width_hz:g}")
        if self.kind != "spikes" and (self.rate_hz != 0 or self.sizes != "normal"):
            raise fail(f"rate_hz and sizes belong to spikes, not to a {self.kind}")
        return self


class InnovationsSpec(BaseModel):
    """The distribution of a signal's innovations (white part and coloured components), scaled to unit variance."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["normal", "student-t", "mixture"] = Field(
        description="normal; student-t (dof degrees of freedom); mixture: a share weight of the draws scale times "
                    "wider than the others")
    dof: Optional[Number] = Field(None, gt=2, le=1000, description="student-t: degrees of freedom (> 2, so that "
                                                                   "the variance exists)")
    weight: Optional[Number] = Field(None, gt=0, lt=1, description="mixture: share of the wide draws")
    scale: Optional[Number] = Field(None, gt=1, le=100, description="mixture: their standard deviation over the "
                                                                    "narrow ones'")
    duration_s: Optional[Number] = Field(None, gt=0, description="mixture: the mean length of a wide spell [s] "
                                                                 "(default: every draw independent)")

    @model_validator(mode="after")
    def _parameters(self):
        need = {"normal": (), "student-t": ("dof",), "mixture": ("weight", "scale")}[self.kind]
        for name in ("dof", "weight", "scale", "duration_s"):
            given = getattr(self, name) is not None
            if given != (name in need) and not (name == "duration_s" and self.kind == "mixture"):
                raise fail(f"{self.kind} innovations {'need' if name in need else 'take no'} {name}")
        return self


class SignalDisturbanceSpec(BaseModel):
    """The disturbance of one signal."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    white_rms: Number = Field(ge=0, description="RMS per sample of the white part [% of span], the transducer "
                                                "noise included")
    components: list[ComponentSpec] = Field(default_factory=list, description="coloured components")
    innovations: Optional[InnovationsSpec] = Field(None, description="the distribution of the innovations of the "
                                                                     "white part and the coloured components "
                                                                     "(default normal)")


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
class Innovations:
    """A distribution of unit variance for the innovations of a disturbance (module docstring)."""

    kind: str = "normal"
    dof: float | None = None
    weight: float | None = None
    scale: float | None = None
    duration_s: float | None = None

    def draw(self, rng: np.random.Generator, n: int, sample_time_s: float = 1.0) -> np.ndarray:
        """``n`` draws of unit variance at the sample time (normal: exactly ``rng.standard_normal(n)``)."""
        if self.kind == "student-t":
            return rng.standard_t(self.dof, n) * math.sqrt((self.dof - 2.0) / self.dof)
        if self.kind == "mixture":
            narrow = 1.0 / math.sqrt(1.0 - self.weight + self.weight * self.scale**2)
            wide = (rng.random(n) < self.weight if self.duration_s is None
                    else spells(rng, n, self.weight, self.duration_s / sample_time_s))
            return rng.standard_normal(n) * np.where(wide, self.scale * narrow, narrow)
        return rng.standard_normal(n)

    @property
    def excess_kurtosis(self) -> float:
        """Excess kurtosis of one draw (0 for normal; infinite for a t of 4 or fewer degrees of freedom)."""
        if self.kind == "student-t":
            return 6.0 / (self.dof - 4.0) if self.dof > 4.0 else math.inf
        if self.kind == "mixture":
            w, k2 = self.weight, self.scale**2
            return 3.0 * (w * k2 * k2 + 1.0 - w) / (w * k2 + 1.0 - w) ** 2 - 3.0
        return 0.0

    def to_dict(self) -> dict:
        out: dict = {"kind": self.kind}
        out.update({k: float(v) for k in ("dof", "weight", "scale", "duration_s")
                    if (v := getattr(self, k)) is not None})
        return out


NORMAL = Innovations()


def spells(rng: np.random.Generator, n: int, weight: float, duration: float) -> np.ndarray:
    """``n`` states of a two-state Markov chain, True in a wide spell: the spells last ``duration`` samples on
    average (geometric lengths), the calm ones ``duration (1 - weight) / weight``, so a share ``weight`` of the
    time is wide; the first state drawn from that share."""
    out = np.zeros(n, dtype=bool)
    calm = duration * (1.0 - weight) / weight
    wide = bool(rng.random() < weight)
    i = 0
    while i < n:
        length = int(rng.geometric(1.0 / max(duration if wide else calm, 1.0)))
        out[i:i + length] = wide
        i += length
        wide = not wide
    return out


@dataclass(frozen=True)
class Component:
    kind: str
    frequency_hz: float
    width_hz: float
    rms: float  # spikes: the RMS size of one spike
    rate_hz: float = 0.0  # spikes: mean number per second
    sizes: str = "normal"  # spikes: normal or laplace

    def variance(self, sample_time_s: float) -> float:
        """Variance per sample [%^2] at the sample time (spikes: their share of the samples times a size's)."""
        if self.kind == "spikes":
            return self.rms**2 * min(1.0, self.rate_hz * sample_time_s)
        return self.rms**2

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
        if self.kind == "spikes":  # independent from sample to sample: white
            return np.full_like(f, 2.0 * sample_time_s * self.variance(sample_time_s))
        a = self.ar(sample_time_s)
        z = np.exp(-2j * np.pi * f * sample_time_s)
        den = np.abs(sum(c * z**i for i, c in enumerate(a))) ** 2
        return 2.0 * sample_time_s * self.innovation_sd(sample_time_s) ** 2 / den

    def sample(self, n: int, sample_time_s: float, rng: np.random.Generator,
               innovations: Innovations = NORMAL) -> np.ndarray:
        if self.kind == "line":
            phase = rng.uniform(0.0, 2.0 * math.pi)
            t = np.arange(n) * sample_time_s
            return self.rms * math.sqrt(2.0) * np.sin(2.0 * math.pi * self.frequency_hz * t + phase)
        if self.kind == "spikes":
            hit = rng.random(n) < min(1.0, self.rate_hz * sample_time_s)
            k = int(hit.sum())
            if self.sizes == "laplace":  # scale rms / sqrt(2): RMS rms
                size = rng.laplace(0.0, self.rms / math.sqrt(2.0), k)
            else:
                size = self.rms * rng.standard_normal(k)
            out = np.zeros(n)
            out[hit] = size
            return out
        a = self.ar(sample_time_s)
        gamma = _gamma(a)
        p = len(a) - 1
        # the process in its stationary state from the first sample: the p values before it drawn from the
        # stationary covariance
        cov = np.array([[gamma[abs(i - j)] for j in range(p)] for i in range(p)])
        before = np.linalg.cholesky(cov) @ rng.standard_normal(p)
        e = innovations.draw(rng, n, sample_time_s)
        from scipy import signal as sps  # here, not at import: scipy.signal takes most of a second to import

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
    innovations: Innovations = NORMAL

    def psd(self, f: np.ndarray, sample_time_s: float) -> np.ndarray:
        """One-sided power spectral density [%^2/Hz] of the white part and the bands (lines excluded)."""
        out = np.full(np.shape(f), 2.0 * sample_time_s * self.white_rms**2)
        for c in self.components:
            out = out + c.psd(f, sample_time_s)
        return out

    @property
    def rms(self) -> float:
        """RMS of the whole disturbance but its spikes [% of span] (theirs depends on the sample time:
        :meth:`rms_at`)."""
        return math.sqrt(self.white_rms**2 + sum(c.rms**2 for c in self.components if c.kind != "spikes"))

    def rms_at(self, sample_time_s: float) -> float:
        """RMS of the whole disturbance [% of span] at the sample time."""
        return math.sqrt(self.white_rms**2 + sum(c.variance(sample_time_s) for c in self.components))

    def reading_rms_at(self, sample_time_s: float, own_noise_rms: float) -> float:
        """RMS [% of span] of what a simulation adds to the reading at the sample time: the disturbance whose white
        part is topped up from the transducer's own noise ``own_noise_rms`` (see :meth:`sample`), that noise
        included."""
        return math.sqrt(self.rms_at(sample_time_s)**2 + max(own_noise_rms**2 - self.white_rms**2, 0.0))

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
        out = white * self.innovations.draw(rng, n, sample_time_s)
        for c in self.components:
            out += c.sample(n, sample_time_s, rng, self.innovations)
        return out

    def to_dict(self) -> dict:
        comps = []
        for c in self.components:
            d = {"kind": c.kind, "frequency_hz": float(c.frequency_hz), "width_hz": float(c.width_hz),
                 "rms": float(c.rms)}
            if c.kind == "spikes":
                d.update(rate_hz=float(c.rate_hz), sizes=c.sizes)
            comps.append(d)
        out = {"white_rms": float(self.white_rms), "components": comps}
        if self.innovations.kind != "normal":
            out["innovations"] = self.innovations.to_dict()
        return out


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
                    components=tuple(Component(c.kind, c.frequency_hz, c.width_hz, c.rms, c.rate_hz, c.sizes)
                                     for c in s.components),
                    innovations=NORMAL if s.innovations is None else Innovations(
                        s.innovations.kind, s.innovations.dof, s.innovations.weight, s.innovations.scale,
                        s.innovations.duration_s))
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

"""The tails of the plant's residual against those the calibrated disturbance replays.

Calibrates the real Lublin hour (every candidate effect, as ``damadics calibrate`` does), then replays the measured
disturbance on the record's inputs with the calibrated model (the check of the calibration: 8 seeds, noise on) twice:
as fitted (its spikes and the innovations chosen by the held-out likelihood) and with normal innovations and no
spikes (the disturbance model before tails were modelled). Prints, per signal, the excess kurtosis and the 99.9 %
quantile of |e| of the held-out residual against each replay (pooled over the seeds, the range over single runs in
brackets), the innovations chosen with their held-out log-likelihoods, and the spikes found.

Measured on the 2-core machine shared with other work (load average ~10; the calibration took 248 s of wall time,
with quantisation selected on both readings: the logger writes X to 0.1 % and F to 0.1 t/h):

    | signal | measure | measured | replayed, normal innovations, no spikes | replayed, as calibrated |
    |---|---|---|---|---|
    | X | excess kurtosis | 1.55 | -0.08 (-0.17–0.01) | 1.26 (-0.05–3.39) |
    | X | 99.9 % quantile of abs(e) [% of span] | 9.03 | 5.66 (5.36–5.72) | 6.35 (5.68–9.61) |
    | F | excess kurtosis | 0.19 | 0.02 (-0.19–0.23) | 0.12 (-0.02–0.32) |
    | F | 99.9 % quantile of abs(e) [% of span] | 15.88 | 16.01 (15.11–17.04) | 16.29 (14.31–16.99) |

X's tails are three outlying samples in the held-out half hour (9.6 % at 2508 s, 8.9 and 10.7 % at 3130-3131 s):
without them its excess kurtosis is 0.37. They are kept as spikes (held-out gain 10.7 nats); the whitened residual
between them is normal (a t gains 0.3 nats). Three spikes in 1800 samples replay as 0-9 per run, so a single run's
kurtosis and 99.9 % quantile scatter widely around the measured ones (brackets); pooled over 8 runs the kurtosis
comes back to within 0.3. F's innovations come in spells of a mixture (3.3 nats over the normal), its tails close to
normal already.

Usage: ``python benchmarks/disturbance_tails.py [RECORD.csv] [--jobs N] [--model OUT.yaml]`` (default record:
$DAMADICS_DATA or ../shared/data; with ``--model`` the calibrated model file is written there).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT = Path(os.environ.get("DAMADICS_DATA", REPO.parent / "shared" / "data")) / "lublin-actuator3-2001-10-11.csv"


def gaussian(disturbance):
    """The same disturbance with normal innovations and without its spikes."""
    from damadics_bench.effects.disturbance import NORMAL

    signals = {s: dataclasses.replace(d, innovations=NORMAL,
                                      components=tuple(c for c in d.components if c.kind != "spikes"))
               for s, d in disturbance.signals.items()}
    return dataclasses.replace(disturbance, signals=signals)


def main() -> None:
    from damadics_bench.calibrate import calibrate, read_record
    from damadics_bench.calibrate.disturbance_fit import replay
    from damadics_bench.calibrate.records import OUTPUT_SIGNALS
    from damadics_bench.effects import with_effects, write_model_file
    from damadics_bench.physics.parameters import get_model

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("record", nargs="?", type=Path, default=DEFAULT)
    ap.add_argument("--map", default="lublin-actuator3")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--model", type=Path, default=None)
    args = ap.parse_args()

    t0 = time.perf_counter()
    cal = calibrate(read_record(args.record, args.map), jobs=args.jobs, separate=False)
    print(f"calibrated {args.record.name} in {time.perf_counter() - t0:.1f} s: selected "
          f"{', '.join(cal.selected) or 'nothing'}")
    if args.model:
        write_model_file(cal.model, args.model)
    d = cal.disturbance
    fitted = d["check"]
    params = with_effects(get_model(cal.base), cal.model.effects)
    masks = {s: cal.windows.mask(cal.record, "held", s) for s in OUTPUT_SIGNALS}
    before = replay(cal.record, params, gaussian(d["model"]), cal.calibrated.outputs, masks, [],
                    seeds=fitted["seeds"])

    def cell(v, lo, hi, pct=False):
        u = "%" if pct else ""
        return f"{v:.2f}{u} ({lo:.2f}–{hi:.2f})"

    print()
    print("| signal | measure | measured | replayed, normal innovations, no spikes | replayed, as calibrated |")
    print("|---|---|---|---|---|")
    for s in OUTPUT_SIGNALS:
        for key, label, pct in (("excess_kurtosis", "excess kurtosis", False),
                                ("q999_abs", "99.9 % quantile of abs(e) [% of span]", True)):
            a, b = before["signals"][s]["tails"][key], fitted["signals"][s]["tails"][key]
            print(f"| {s} | {label} | {a['measured']:.2f} | {cell(a['simulated'], *a['single_runs'])} | "
                  f"{cell(b['simulated'], *b['single_runs'])} |")
        rb, ra = before["signals"][s]["rms"], fitted["signals"][s]["rms"]
        print(f"| {s} | RMS [% of span] | {ra['measured']:.2f} | {rb['simulated']:.2f} | {ra['simulated']:.2f} |")
    print()
    for s in OUTPUT_SIGNALS:
        t, sp = d["tails"][s], d["spikes"][s]
        ll = ", ".join(f"{k} {v:.1f}" for k, v in t["held_out_loglik"].items())
        inv = d["model"].signals[s].innovations
        print(f"{s}: innovations {inv.to_dict()} (held-out log-likelihood: {ll}; whitened excess kurtosis "
              f"{t['excess_kurtosis']:.2f} over {t['n']} samples); spikes: {sp['count']} found"
              + (f", held-out gain {sp['held_out_gain']:.1f} nats" if sp["held_out_gain"] is not None else "")
              + (f", kept: {sp['rate_hz']:.4f} /s of RMS {sp['rms']:.2f} % ({sp['sizes']})" if sp["rate_hz"]
                 else ", not kept"))


if __name__ == "__main__":
    main()

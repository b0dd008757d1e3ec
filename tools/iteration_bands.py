"""Where the acceleration error of an `iterate` run lies, and how much of it repeats.

    python tools/iteration_bands.py runs/real/done [--replay-seed 99]

Reads the folder `shaketable iterate --out DIR` wrote (iterate.json, drive_*.h5,
achieved_*.h5) and prints, per pass, the RMS of the acceleration error (achieved - target) in
frequency bands. Then it plays the first and the last pass's drive once more on a new noise
seed (same twin options as iterate.json's run) and splits each band's error into the part that
repeats between the two plays (what transfer-function iteration can correct) and the part that
does not (what no drive can remove: half the RMS of the difference between the two plays,
times sqrt 2, is the non-repeating RMS of one play). Also the NRMSE of the error low-passed at
25 Hz, the records' own band (motions/processing.py).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numpy as np

BANDS_HZ = ((0, 1), (1, 5), (5, 10), (10, 25), (25, 50), (50, 100), (100, 200), (200, 500))
DT_S = 1e-3


def band_rms(e: np.ndarray, lo: float, hi: float) -> float:
    """RMS of ``e``'s content in [lo, hi) Hz (Parseval on the one-sided DFT)."""
    spec = np.fft.rfft(e)
    f = np.fft.rfftfreq(e.size, DT_S)
    sel = (f >= lo) & (f < hi)
    w = np.where((f == 0) | (f == f[-1]), 1.0, 2.0)  # one-sided: double all but DC, Nyquist
    return float(np.sqrt(np.sum(w[sel] * np.abs(spec[sel]) ** 2)) / e.size)


def nrmse_pct(e: np.ndarray, target: np.ndarray) -> float:
    """As metrics.tracking.nrmse_pct: RMS error over the target's peak."""
    return float(100 * np.sqrt(np.mean(e ** 2)) / np.max(np.abs(target)))


def lowpass(e: np.ndarray, hz: float) -> np.ndarray:
    spec = np.fft.rfft(e)
    spec[np.fft.rfftfreq(e.size, DT_S) > hz] = 0
    return np.fft.irfft(spec, e.size)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--replay-seed", type=int, default=99)
    ap.add_argument("--twin", default="realistic")
    args = ap.parse_args()
    summary = json.loads((args.folder / "iterate.json").read_text())
    passes = [h for h in summary["iterations"] if h["level"] == summary["levels"][-1]]
    head = " | ".join(f"{lo}-{hi}" for lo, hi in BANDS_HZ)
    print(f"| pass | {head} Hz | NRMSE | NRMSE < 25 Hz |")
    print("|---|" + "---|" * (len(BANDS_HZ) + 2))
    target = None
    for h in passes:
        with h5py.File(Path(h["drive"]), "r") as d:
            target = d["target_a_m_s2"][()]
        ach = Path(h["drive"]).with_name(Path(h["drive"]).name.replace("drive_", "achieved_"))
        with h5py.File(ach, "r") as a:
            e = a["a_m_s2"][()] - target
        cells = " | ".join(f"{band_rms(e, lo, hi):.3f}" for lo, hi in BANDS_HZ)
        print(f"| {h['pass']} | {cells} | {nrmse_pct(e, target):.1f} % | "
              f"{nrmse_pct(lowpass(e, 25.0), target):.1f} % |")

    from shaketable.lab.drive_file import read_drive
    from shaketable.lab.twin import run_reference
    from shaketable.sim.config import load_config

    cfg = load_config()
    print("\nrepeating / non-repeating RMS per band (m/s^2), two plays of the same drive:")
    print(f"| pass | {head} Hz |")
    print("|---|" + "---|" * len(BANDS_HZ))
    for h in (passes[0], passes[-1]):
        d = read_drive(h["drive"])
        plays = []
        for seed in (h["seed"], args.replay_seed):
            r = run_reference(d.drive, cfg, controller=summary["controller"],
                              estimator=summary["estimator"], structure=summary["structure"],
                              seed=seed, options={"twin": args.twin})
            plays.append(np.asarray(r["a_m_s2"]) - d.target.a_m_s2)
        mean, diff = 0.5 * (plays[0] + plays[1]), plays[0] - plays[1]
        cells = []
        for lo, hi in BANDS_HZ:
            nonrep = band_rms(diff, lo, hi) / np.sqrt(2)
            # the mean of two plays still holds half the non-repeating power
            rep = np.sqrt(max(band_rms(mean, lo, hi) ** 2 - 0.5 * nonrep ** 2, 0.0))
            cells.append(f"{rep:.3f} / {nonrep:.3f}")
        print(f"| {h['pass']} | {' | '.join(cells)} |")


if __name__ == "__main__":
    main()

"""Identify the twin from the seed's Table II (mujoco.sysid, rexarm_sim/sysid/table2.py): fit
every key of FIT_KEYS to the real arm's per-pose z sag, keep those whose 95 % interval excludes
nominal, refit those alone, and print the per-pose sag: real, nominal, each fit. With --write,
the final fit becomes models/rexarm/plant_table2.toml.

    python bench/table2_fit.py [--write]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rexarm_sim.plant import NOMINAL_PLANT_TOML, Plant
from rexarm_sim.sysid.table2 import FIT_KEYS, fit, seed_sag_mm, significant

OUT = NOMINAL_PLANT_TOML.parent / "plant_table2.toml"


def show(label: str, f) -> None:
    print(f"{label}:")
    for k, v in f.values.items():
        print(f"  {k:<26} {v:8.3f}  +/- {f.half_widths[k]:.3f} (95 %)")
    e = f.sag_fitted_mm - f.target_sag_mm
    print(f"  per-pose error [mm]: {' '.join(f'{x:+.2f}' for x in e)}  (rms {np.sqrt(np.mean(e**2)):.2f}, "
          f"max |err| {np.abs(e).max():.2f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"write the final fit to {OUT}")
    args = ap.parse_args()
    t0 = time.perf_counter()
    full = fit()
    show(f"fit of {', '.join(FIT_KEYS)}", full)
    keep = significant(full)
    final = fit(keys=keep) if keep and keep.keys() != full.values.keys() else full
    if final is not full:
        show(f"refit of those whose interval excludes nominal ({', '.join(keep)})", final)
    real = seed_sag_mm()
    print(f"{'pose':>4} {'real':>6} {'nominal':>8} {'fit':>6}   z sag [mm], from the fit's rollouts")
    for i, (a, b, c) in enumerate(zip(real, final.sag_start_mm, final.sag_fitted_mm), 1):
        print(f"{i:>4} {a:>6.2f} {b:>8.2f} {c:>6.2f}")
    print(f"fitted in {time.perf_counter() - t0:.0f} s")
    if args.write:
        keys = ", ".join(f"{k} = {v:.3f} +/- {final.half_widths[k]:.3f}" for k, v in final.values.items())
        header = (f"Fitted to the seed's Table II per-pose z sag by bench/table2_fit.py (mujoco.sysid): {keys}\n"
                  "(95 % intervals). Every other key is nominal; see models/rexarm/README.md.")
        OUT.write_text(Plant.dumps(final.plant, header))
        print(f"wrote {OUT}")


if __name__ == "__main__":
    main()

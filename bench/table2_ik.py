"""The seed's Table II experiment in the twin: IK to the eight test positions with the gripper
pointing down, settle under the course defaults (torque limit 0.5, speed 0.25), and print
designated vs reached tcp and the relative error next to the seed's real-arm measurements;
then the per-pose z sag of the real arm, the nominal twin and the twin of the plant fitted to
Table II (models/rexarm/plant_table2.toml, bench/table2_fit.py).

    python bench/table2_ik.py
"""

from __future__ import annotations

import numpy as np

from rexarm_sim.diagnostics import table2
from rexarm_sim.plant import NOMINAL_PLANT_TOML, load_plant

FITTED = NOMINAL_PLANT_TOML.parent / "plant_table2.toml"


def main() -> None:
    rows = table2()
    print("Seed Table II in the twin: gripper down, course defaults (torque limit 0.5, speed 0.25)")
    print(f"{'#':>2} {'x_d':>6} {'y_d':>6} {'z_d':>6} | {'x_a':>7} {'y_a':>7} {'z_a':>7} {'err %':>6} {'dz mm':>6} "
          f"| {'seed err %':>10} {'seed dz':>8}")
    for i, r in enumerate(rows, 1):
        d, a, s = r["designated_mm"], r["twin_mm"], r["seed_mm"]
        print(
            f"{i:>2} {d[0]:>6.0f} {d[1]:>6.0f} {d[2]:>6.0f} | {a[0]:>7.2f} {a[1]:>7.2f} {a[2]:>7.2f} "
            f"{r['twin_err_pct']:>6.2f} {a[2] - d[2]:>6.2f} | {r['seed_err_pct']:>10.2f} {s[2] - d[2]:>8.2f}"
        )
    tw = np.array([r["twin_err_pct"] for r in rows])
    sd = np.array([r["seed_err_pct"] for r in rows])
    sag_t = np.array([r["designated_mm"][2] - r["twin_mm"][2] for r in rows])
    sag_s = np.array([r["designated_mm"][2] - r["seed_mm"][2] for r in rows])
    print(f"mean relative error: twin {tw.mean():.2f} %, seed {sd.mean():.2f} %")
    print(f"z sag: twin {sag_t.min():.2f} .. {sag_t.max():.2f} mm (mean {sag_t.mean():.2f}); "
          f"seed {sag_s.min():.2f} .. {sag_s.max():.2f} mm (mean {sag_s.mean():.2f})")
    fitted = table2(plant=load_plant(FITTED))
    sag_f = np.array([r["designated_mm"][2] - r["twin_mm"][2] for r in fitted])
    print(f"\nper-pose z sag [mm]: real arm, nominal twin, twin of {FITTED.name}")
    print(f"{'#':>2} {'real':>6} {'nominal':>8} {'err':>6} {'fitted':>7} {'err':>6}")
    for i, (a, b, c) in enumerate(zip(sag_s, sag_t, sag_f), 1):
        print(f"{i:>2} {a:>6.2f} {b:>8.2f} {b - a:>+6.2f} {c:>7.2f} {c - a:>+6.2f}")
    for name, x in (("nominal", sag_t), ("fitted", sag_f)):
        e = x - sag_s
        print(f"{name}: rms {np.sqrt(np.mean(e**2)):.2f} mm, max |err| {np.abs(e).max():.2f} mm")


if __name__ == "__main__":
    main()

"""Identification against stand-in arms with hidden parameters (issue targets of `sysid fit`).

For each of N stand-ins drawn at random (servo stiffness and damping scales 0.7-1.4 on the
five fitted joints, horn offsets within +-1.5 deg on base, shoulder and elbow, bus latency
3-15 ms): one `rexarm sysid excite --port virtual --plant HIDDEN`, one `rexarm sysid fit`, then
`rexarm sysid shadow` on examples/shadow_waypoints.toml (a run the fit never saw) with the
nominal model and with the fitted one. Prints the errors against the targets, the fit's wall
time, and the shadow TCP RMS ratio.

    python bench/bench_sysid.py [N] [--seed S]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FITTED_JOINTS = ("base", "shoulder", "elbow", "wrist1", "wrist2")
OFFSET_JOINTS = ("base", "shoulder", "elbow")


def draw(rng: np.random.Generator) -> dict:
    joints = {
        j: {
            "stiffness_scale": round(float(rng.uniform(0.7, 1.4)), 3),
            "damping_scale": round(float(rng.uniform(0.7, 1.4)), 3),
        }
        for j in FITTED_JOINTS
    }
    for j in OFFSET_JOINTS:
        joints[j]["offset_deg"] = round(float(rng.uniform(-1.5, 1.5)), 3)
    return {"joints": joints, "bus": {"latency_ms": round(float(rng.uniform(3.0, 15.0)), 2)}}


def rexarm(*args: str) -> tuple[str, float]:
    t = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "rexarm_sim", *args], cwd=ROOT, capture_output=True, text=True
    )
    if out.returncode not in (0, 1):
        raise SystemExit(f"rexarm {' '.join(args)} failed: {out.stderr.strip()}")
    return out.stdout, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("n", type=int, nargs="?", default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    import tomli_w

    sys.path.insert(0, str(ROOT))
    from rexarm_sim.plant import load_plant

    rng = np.random.default_rng(args.seed)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for k in range(args.n):
            hidden = tmp / f"hidden{k}.toml"
            hidden.write_text(tomli_w.dumps(draw(rng)))
            log, fitted = tmp / f"ex{k}.h5", tmp / f"fitted{k}.toml"
            _, t_excite = rexarm(
                "sysid", "excite", "--port", "virtual", "--plant", str(hidden), "--out", str(log)
            )
            _, t_fit = rexarm("sysid", "fit", str(log), "--out", str(fitted))
            truth, got = load_plant(hidden), load_plant(fitted)
            err = {}
            for j in ("shoulder", "elbow"):
                for key in ("stiffness_scale", "damping_scale"):
                    t, g = getattr(truth.joints[j], key), getattr(got.joints[j], key)
                    err[f"{j}.{key[:5]} %"] = 100 * abs(g - t) / t
            for j in OFFSET_JOINTS:
                err[f"{j}.offset deg"] = abs(got.joints[j].offset_deg - truth.joints[j].offset_deg)
            err["latency ms"] = abs(got.bus.latency_ms - truth.bus.latency_ms)
            shadow = {}
            for name, model in (("nominal", []), ("fitted", ["--model", str(fitted)])):
                js = tmp / f"shadow{k}_{name}.json"
                rexarm(
                    "sysid",
                    "shadow",
                    "examples/shadow_waypoints.toml",
                    "--port",
                    "virtual",
                    "--plant",
                    str(hidden),
                    *model,
                    "--json",
                    str(js),
                )
                shadow[name] = json.loads(js.read_text())["tcp_rms_mm"]
            rows.append((k, err, t_excite, t_fit, shadow))
            print(
                f"stand-in {k}: "
                + ", ".join(f"{n} {v:.3g}" for n, v in err.items())
                + f"; excite {t_excite:.0f} s, fit {t_fit:.0f} s wall; shadow tcp RMS nominal {shadow['nominal']:.2f} mm, "
                f"fitted {shadow['fitted']:.2f} mm ({shadow['nominal'] / max(shadow['fitted'], 1e-9):.1f}x)",
                flush=True,
            )
    print("\nworst over the stand-ins (target):")
    targets = {"stiff %": 10, "dampi %": 15, "offset deg": 0.15, "latency ms": 2}
    for name in rows[0][1]:
        worst = max(r[1][name] for r in rows)
        target = next(v for k, v in targets.items() if k in name)
        print(f"  {name:24} {worst:7.3f}  ({'met' if worst <= target else 'NOT met'}: <= {target:g})")
    fits = [r[3] for r in rows]
    ratios = [r[4]["nominal"] / max(r[4]["fitted"], 1e-9) for r in rows]
    print(f"  fit wall time            {max(fits):7.1f} s (target < 180 s on 2 cores)")
    print(f"  shadow RMS ratio (worst) {min(ratios):7.1f}x (target >= 5x)")


if __name__ == "__main__":
    main()

"""Accuracy figures of the model: DH / MJCF / URDF agreement, IK round trips, grip slip, how a
tall stack creeps and what a physics step costs with and without the noslip pass, how far a
3-stack pushed by a rigid board shears.

    python bench/model_checks.py
"""

from __future__ import annotations

from rexarm_sim.diagnostics import agreement, grip_slip, push_shear, stack_creep


def main() -> None:
    a = agreement(samples=1000)
    print(f"over {a.samples} random in-limit configurations:")
    print(f"  MJCF tcp site vs DH fk: {a.mjcf_m:.2e} m, {a.mjcf_rad:.2e} rad")
    print(f"  URDF tcp link vs DH fk: {a.urdf_m:.2e} m, {a.urdf_rad:.2e} rad")
    print(f"  ik(fk(q)) contains q to {a.ik_miss_rad:.2e} rad; every solution reproduces the pose "
          f"to {a.ik_pose_m:.2e} m, {a.ik_pose_rad:.2e} rad")
    print(f"  in-limit IK solutions per pose (count: poses): {a.ik_solutions}")
    for size in (0.0376, 0.040):
        g = grip_slip(size)
        print(f"grip {g['size_mm']:.1f} mm cube: closed at {g['gripper_closed_deg']:.1f} deg, full-speed swing "
              f"(peak joint speed {g['peak_joint_speed_rad_s']:.2f} rad/s): max slip {g['max_slip_mm']:.2f} mm, "
              f"warnings {g['warnings'] or 'none'}")
    c = stack_creep()
    print(f"{c['levels']}-high stack: max drift {c['drift_mm']:.3f} mm over 60 s (noslip iterations "
          f"{c['noslip_iterations']}); physics step " + ", ".join(f"{us:.0f} us with noslip {k}" for k, us in c["step_us"].items()))
    p = push_shear()
    print(f"{p['levels']}-stack pushed {p['pushed_mm']:.0f} mm by a rigid board in 25 mm strokes: upper blocks end "
          + ", ".join(f"({dx:+.2f}, {dy:+.2f}) mm" for dx, dy in p["offsets_mm"]) + " from the bottom one")


if __name__ == "__main__":
    main()

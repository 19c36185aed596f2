"""The slide's tunables, in one frozen dataclass (the geometry of the tool is geometry.py's)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ...params_check import require_counts, require_positive

__all__ = ["SlideParams", "DEFAULT_PARAMS"]


def _rad(*deg: float) -> tuple[float, ...]:
    return tuple(math.radians(a) for a in deg)


@dataclass(frozen=True)
class SlideParams:
    """Tunables of the slide. Fields named ``column_*`` apply to a tall column only (the
    strategies.Column), ``block_*`` to a single block only (strategies.SingleBlock)."""

    # --- pushing ------------------------------------------------------------------------------
    #: Longest push between two looks [m]: the scorer reads samples more than 40 mm apart as a
    #: lift, so a step plus the camera's error must stay well under that.
    step_m: float = 0.025
    #: Peak tcp speed of a push step [m/s]: well below the acceleration that the blocks'
    #: friction holds a stack against.
    push_m_s: float = 0.06
    #: A push pushes at least this far [m]: less is lost in the tool's lag.
    min_step_m: float = 0.008
    #: A step that moved the block less than this along the push made no progress [m] ...
    min_progress_m: float = 0.0015
    #: ... and after this many such steps in a row the stroke ends.
    max_stalls: int = 2
    #: After a step without progress the next one goes this much further [m]: where a tall
    #: column's top lags its lower blocks (the board pushes them), a step that ends the board
    #: where the top should be moves the top no further.
    stall_step_m: float = 0.005
    #: Wait after each push line, the tool finishing its last mm [s].
    push_settle_s: float = 0.15
    #: Corrections of the servos' sag at the hold between two steps of a stroke (the entry's
    #: hold makes up to skills.HOLD_ITERATIONS): along one stroke the sag changes little, so one
    #: wait and one correction keep the bias current, and each further one costs a wait.
    step_hold_iterations: int = 1
    #: Sideways correction per step, as a fraction of the step: the board's friction carries
    #: the block with it, which brings a block drifting off the side's line back.
    steer: float = 0.4

    # --- carrying a tall column (strategies.Column.grips) -------------------------------------
    #: A tall column's cage strokes close the gripper on its lowest block and carry it along
    #: the board instead of pushing its face: its blocks move as one, where pushed they creep
    #: ahead of the top and drift outwards, and it can be steered in without turning.
    column_grip: bool = True
    #: Peak tcp speed of a carried step [m/s]: faster than a push (nothing yields), while the
    #: step's acceleration stays far below the friction g that holds the blocks above on the
    #: carried one ...
    column_grip_m_s: float = 0.10
    #: ... and its longest step between two looks [m]: carried, the column goes where the tool
    #: goes, so the scorer's 40 mm between samples less the camera's few mm.
    column_grip_step_m: float = 0.035
    #: Closed on it, the gripper is opened this much again [rad]: each board ~0.4 mm off its
    #: face (the slider's 3.8 mm per rad, rexarm.xml), so the boards hold it square between
    #: them without squeezing it: squeezed, it would rise with any rise of the tool ...
    column_grip_ease_rad: float = math.radians(6.0)
    #: ... and waits at most this long for the gripper to close or open [s].
    column_grip_wait_s: float = 1.0

    # --- where a side and a stroke end ------------------------------------------------------
    #: A side's push (all but the last side's) stops this short of its end corner [m]: the
    #: corner counts within 20 mm, and from there the next side's first push (the cage at the
    #: far corner, the block beyond the corner's 283 mm) is within reach for a block the few mm
    #: outwards of the side that a push leaves it.
    corner_cut_m: float = 0.012
    #: ... a tall column's, this short [m]: nearer the base, the next side's first entry can
    #: come down further off the face (a lower block may stand a few mm behind the top). With
    #: column_arrive_m and column_corner_inset_m it leaves the column 14 mm off the corner at
    #: most (hypot(8 + 4, 8)): the corner counts within 20 mm, and the camera errs a few mm.
    column_corner_cut_m: float = 0.008
    #: A stroke ends when the block is this close to its end along the push [m].
    arrive_m: float = 0.004
    #: ... a tall column's side (not the last) counts as done this close to its end [m]: the
    #: heel's last steps at the corner move it little.
    column_arrive_m: float = 0.004
    #: ... and a tall column's stroke that ends short of its side's end, this close [m]: there
    #: the tool reaches no further and its last small steps (lagging the line) move it little.
    column_short_arrive_m: float = 0.007
    #: A stroke that does not move the block fails the slide unless the block already stands
    #: this close to a corner on the way [m] (the corner counts within 20 mm): the next side
    #: goes on from there.
    corner_near_m: float = 0.017

    # --- coming down to a stroke ------------------------------------------------------------
    #: The pusher backs off this far from the block's face before each look [m].
    gap_m: float = 0.004
    #: It comes down this far off the face, the first that is reachable (then closes the gap
    #: in the first step) [m]: coming down, the tool lags its line by a few mm.
    entry_gaps_m: tuple[float, ...] = (0.012, 0.008, 0.004)
    #: ... and off a tall column's, whose lower blocks may stand a few mm off its top's line
    #: (the camera sees only the top) [m].
    column_entry_gaps_m: tuple[float, ...] = (0.016, 0.012, 0.010, 0.008, 0.004)
    #: ... and, where the first stroke of a side can, off a tall column that has just turned a
    #: corner [m]: its lower blocks drift outwards of its top over a side (the bow), and
    #: outwards of the side before is towards the next side's pusher.
    column_corner_entry_gaps_m: tuple[float, ...] = (0.016, 0.012)
    #: ... and, from the second corner on, where a stroke can, a tall column's entry that moves
    #: in sideways comes down at least this far off the face [m]: its board sweeps along the
    #: face's plane and would sweep the lower blocks, dragged outwards over the side before,
    #: sideways off the column.
    column_sweep_gap_m: float = 0.008
    #: ... and every stroke of a tall column's side from the second corner on tries these
    #: first, straight down included [m]: the lower blocks still stand a few mm behind the top
    #: after the first stroke, where a board coming down close to the top's face lands on the
    #: bottom block's edge.
    column_swept_side_gaps_m: tuple[float, ...] = (0.016, 0.012, 0.010)
    #: The cage's leading board comes down at least this far ahead of the block's leading
    #: face [m]: a stack's upper blocks may stand a few mm ahead of its bottom one (and a tall
    #: column's lower blocks, where they lead its top, this far ahead of theirs: realign.py).
    cage_lead_clear_m: float = 0.006
    #: ... and at least this far ahead of a tall column's lower blocks where they lead its top
    #: (realign.LeadEstimate.ahead_m) [m]: the tool stands a few mm off its planned pose (the
    #: servos' horn offsets), and a leading board that comes down on the middle block's edge
    #: tips the column.
    column_lead_board_clear_m: float = 0.003
    #: A single block's boards pass its top edge at least this far off its faces [m] (the
    #: entry's top moved back along the push, its descent a slant, where the foot is nearer):
    #: the servos' horn offsets (up to a degree each) leave the tool a few mm off its planned
    #: pose, and a board that comes down on the block's edge, or sweeps into it moving in
    #: sideways, tips it.
    block_entry_clear_m: float = 0.008
    #: Before coming down to a stroke a single block is looked at from the entry's top, and
    #: seen this far from where the stroke was planned for it, planned for again [m]: the last
    #: exit or the transit can knock it (the servos' horn offsets and their unequal lag put the
    #: tool several mm off the path checked clear), and a board coming down where it stood
    #: lands on it ...
    block_entry_moved_m: float = 0.003
    #: ... up to this many times a stroke.
    block_entry_replans: int = 2
    #: A tall column's entry descents are guarded: the tool stops, rises back and the stroke
    #: is planned again without that entry where the tcp stands this much higher than the
    #: goals sent to the servos [m] ... The camera sees only the top, and a board or the hand
    #: coming down on a lower block that has drifted off the top's footprint stands on it.
    column_guard_m: float = 0.003
    #: ... plus how far the goals go down in this long [s]: a free descent lags its goals (the
    #: servos' lag and the bus's latency), more the faster it goes.
    column_guard_lag_s: float = 0.03
    #: A stroke is planned again after a met descent at most this many times (each costs a rise
    #: and a plan).
    column_guard_tries: int = 3
    #: The tool comes down to a stroke, and rises after it, from at least this high above its
    #: push height [m] ...
    above_m: float = 0.04
    #: ... and from high enough that the tcp is this far above the column's top [m] (the tilted
    #: boards reach 28 mm below the tcp): the transit between strokes then passes over it.
    top_clear_m: float = 0.045
    #: Lower entry tops tried after that one, highest first (each only below it) [m], then
    #: above_m.
    entry_ups_m: tuple[float, ...] = (0.10, 0.08, 0.06)
    #: Where straight down from over the column is out of reach, the tool comes down this much
    #: further towards the base, beside the column, and moves in sideways [m].
    entry_sides_m: tuple[float, ...] = (0.0, 0.03, 0.045, 0.06)
    #: Near the base, where rising or moving towards it folds the elbow past its limit, the
    #: heel comes down this far behind the block (its hand then clears the column) and moves
    #: in [m].
    heel_backs_m: tuple[float, ...] = (0.04,)
    #: Where no stroke's transit starts clear of the column from where the last one left the
    #: tool (its exit, beside the column), the tool first rises by the first of these that has
    #: one [m].
    rises_m: tuple[float, ...] = (0.04, 0.07)
    #: Where no stroke reaches the block from there either (the last stroke left the tool over
    #: the column, where it can neither rise clear nor transit), the tool backs this far towards
    #: the base [m] ...
    back_off_m: float = 0.02
    #: ... and this far up, looks, and plans again [m]: less folded, its strokes reach again.
    back_off_up_m: float = 0.03

    # --- which tool poses a stroke may use --------------------------------------------------
    #: Tool tilts from straight down either pusher may use [rad], in order of preference: steep
    #: tilts keep the hand low beside the block rather than over it.
    tilts_rad: tuple[float, ...] = _rad(75, 70, 65, 60, 55, 50, 45, 40, 35, 30)
    #: Beside a single block the cage stays at least this steep [rad]: lower, its hand comes
    #: over the block's top and hides it from the camera, and the off-centre board turns it.
    block_cage_min_tilt_rad: float = math.radians(50)
    #: A tall column is also pushed from these steeper tilts, up to a level approach (the hand
    #: beside the block's foot) [rad] ...
    column_tilts_rad: tuple[float, ...] = _rad(80, 85, 90)
    #: ... and with the boards raised by these [m]: mid-side, 200 mm from the base, a raised
    #: tool's wrist is further from the shoulder and the elbow stays inside its limit (as long
    #: as the board still reaches column_contact_below_m).
    column_raises_m: tuple[float, ...] = (0.0, 0.01, 0.02)
    #: Lateral offsets of the tcp towards the base from the block's centre line [m], in order
    #: of preference.
    laterals_m: tuple[float, ...] = (0.008, 0.014, 0.0)
    #: A single block gets these wider ones where no narrower one reaches it [m]: left a few mm
    #: outwards of its side or past its end at a corner (the tool pushes a few mm further than
    #: planned), its pose for the next side's cage is within the reach margin; such a board
    #: covers only the base side of the face and may turn it a little (a square push later
    #: squares it again).
    block_wide_laterals_m: tuple[float, ...] = (0.020, 0.026)
    #: A tall column also gets these wider ones (near the base its hand must stay clear of the
    #: column) [m] ...
    column_wide_laterals_m: tuple[float, ...] = (0.026,)
    #: ... used only where no narrower one pushes it this far [m]: such a board covers only the
    #: base side of the face, which turns the column when it is steered.
    column_narrow_first_m: float = 0.04
    #: A stroke the slider's first entry plan finds (wide gaps first, from where the tool is)
    #: that pushes the block less far than this, and not to its side's end, is taken only where
    #: no later plan pushes it further [m]: mid-side a wide gap may fit only a heel that gains a
    #: few mm a stroke, where a cage at a narrower one carries the column on.
    plan_short_m: float = 0.03
    #: For a tall column a stroke's planning tries up to this many entries of a tool pose that
    #: gets nowhere (a wide gap's may be on a bad branch); a single block's, only the best.
    column_entries_per_pose: int = 3
    #: The board on a tall column's trailing face must reach this low on it [m]: the stack tips
    #: forward when it is pushed only higher (the blocks' friction times that height over the
    #: block's half width), and a push mostly on the middle block shears it off the bottom one.
    column_contact_below_m: float = 0.020
    #: A board dragging a tall column sideways towards the base reaches this close to both
    #: side edges of its face [m] (geometry.spans_face).
    span_tol_m: float = 0.004

    # --- steering a tall column -------------------------------------------------------------
    #: A tall column is steered up to this far outwards of a side's line [m] (the scorer allows
    #: 30 mm): mid-side it keeps the folded arm's elbow off its limit ...
    column_bow_m: float = 0.024
    #: ... ramping up over this [m] ...
    column_bow_ramp_m: float = 0.12
    #: ... from this far off each corner [m]: at the corners (283 mm out) the arm reaches only a
    #: column a few mm further out than the corner, and the column lags the steering.
    column_bow_end_m: float = 0.06
    #: A column up to this much further out than its bow is left there [m]: steered in, it
    #: turns.
    column_bow_slack_m: float = 0.003
    #: Every side but the last is steered this far inwards of its end corner [m] (the corner
    #: counts within 20 mm): the next side's first stroke, the cage at the far corner, then
    #: reaches a wide entry gap.
    column_corner_inset_m: float = 0.008
    #: A tall column's heel backs off this much further than gap_m before it rises out of a
    #: stroke, where it can [m]: the top, slipped back on the lower blocks the heel pushes, can
    #: overhang the board by as much, and the rising board would lift it.
    column_heel_exit_back_m: float = 0.008
    #: A board on the base side of a tall column's face does not steer it in (it would turn
    #: it); a stroke with one ends where the column would be this much further out than its
    #: way [m].
    column_lag_m: float = 0.008
    #: Such a stroke stops where the camera sees the top turned this much since it began, and a
    #: column that stands turned this far off square to its side is pushed by a board that
    #: steers it (spans its face, or holds it) where one reaches [rad]: pushed off-centre it
    #: turns, and turned it slides outwards as it is pushed; a board across its face squares
    #: it again (above the seen yaw's noise over a stroke that does not turn it).
    column_turn_rad: float = math.radians(6.0)

    #: Where the camera sees the block under a tall column's top this far ahead of it along
    #: the push after a stroke (perception.column), the top alone is pushed that far [m]: its
    #: lower blocks creep ahead of it on each push, and left so they turn the column at the
    #: next corner (the lead becomes an outward offset the next side's board pushes off-centre).
    column_realign_m: float = 0.005
    #: ... less this [m]: the camera's error on the lead is up to about a pixel, and a top
    #: pushed past the blocks under it leaves their trailing faces behind its own, where the
    #: next stroke's board comes down.
    column_realign_short_m: float = 0.0015
    #: The lead's growth per distance pushed is learned from a stroke at least this long [m]
    #: (a shorter one's lead is mostly the camera's error), the last one seen; where the
    #: top's far side hides the strip (the lower blocks' leading face looks away from the
    #: camera), the lead is taken to grow at that rate.
    column_creep_from_m: float = 0.03
    #: ... with the board raised by these above the block under the top (its top face) [m] ...
    column_top_raises_m: tuple[float, ...] = (0.0028, 0.0088)
    #: ... its lowest point on the face at least this above the block under the top [m]: the
    #: board must meet the top alone (the blocks under it stand ahead of its face).
    column_top_above_m: float = 0.003
    #: Before the lead has been seen to grow, it is taken to grow this much per metre pushed,
    #: as if seen over column_creep_prior_m [-]: one stroke's rate is mostly the camera's error
    #: on the lead (about a pixel), so every stroke seen after is pooled with it, and the pooled
    #: rate grows the lead where the strip is hidden.
    column_creep_prior: float = 0.02
    #: ... [m].
    column_creep_prior_m: float = 0.2
    #: At the end corner of a side (not the last) the top is realigned by at least this [m],
    #: unless the lower blocks were last seen behind it: past the corner the lead is an outward
    #: offset of the lower blocks, which the next side's board (centred on the top, towards the
    #: base) pushes off-centre and no stroke of that side takes back, and the camera reads a
    #: lead of a few mm as none about as often as not ...
    column_corner_realign_m: float = 0.002
    #: ... and pushed this much past it [m]: the lower blocks then start the next side inwards
    #: of the top, against the outward drift they gather over a side (unseen: their outer faces
    #: look away from the camera).
    column_corner_over_m: float = 0.002

    # --- looking -------------------------------------------------------------------------------
    #: Before each look the tool backs off gap_m and moves this much further towards the base
    #: [m]: next to the block, the hand's plate (taller than a block) merges with its top in the
    #: depth image and the detector misses it.
    peek_m: float = 0.016
    #: Where no stroke of a single block has that look aside (its line would leave the IK
    #: branch there), it is planned with this shorter one [m]: half the way still shows the
    #: camera part of the top past the plate; with none, the slide would stop there.
    block_short_peek_m: float = 0.008
    #: A column whose top is at least this high is a tall column [m]: its top stands clear
    #: above the hand (no need to look aside), and it is slid as strategies.Column.
    column_top_m: float = 0.08
    #: A block seen further than this from where a step should have left it is not the one
    #: moved [m].
    track_radius_m: float = 0.030

    # --- moving between and out of strokes --------------------------------------------------
    #: Peak joint speed of the transits between strokes [rad/s]: half the pick-and-place one,
    #: so the arm tracks the path checked clear of the column.
    transit_rad_s: float = 2.5
    #: Speed of the moves into and out of a stroke [m/s] ...
    enter_m_s: float = 0.10
    #: ... and down to it [m/s] ...
    down_m_s: float = 0.08
    #: ... and of the rises and descents well above the board [m/s]. A rise that would turn a
    #: joint too far between two samples goes at enter_m_s instead.
    rise_m_s: float = 0.20
    #: A descent at down_m_s that would turn a joint too far between two samples goes at this
    #: speed instead [m/s].
    down_slow_m_s: float = 0.05

    # --- clearances and checks -------------------------------------------------------------
    #: The hand keeps this clear of the column's sides and top [m] ...
    hand_clear_m: float = 0.005
    #: ... and the whole tool in a transit between strokes [m].
    transit_clear_m: float = 0.012
    #: Points checked along a transit's joint-space move, at least: more where a tool point
    #: would move further than transit_clear_m between two.
    transit_samples: int = 24
    #: In a push the elbow, the wrist centre and the middle of both arm links stay this high
    #: above the board [m]: their servos are ~40 mm wide.
    link_clearance_m: float = 0.04
    #: Largest joint change between neighbouring poses of one stroke [rad]: more is another IK
    #: branch, which the arm would swing to through the block.
    branch_jump_rad: float = math.radians(25.0)
    #: A stroke is planned from samples of the block's way this far apart [m] ...
    stroke_sample_m: float = 0.01
    #: ... and a straight tcp line checked on one IK branch every this far [m].
    walk_step_m: float = 0.01
    #: A line that would leave its IK branch between those checked points (a joint just past
    #: its limit there) goes through them instead, in joint space between them, where the tcp
    #: then strays at most this far off the line [m] (knot_line.py): well under the few mm the
    #: servos' horn offsets leave the tool off its planned pose.
    knot_line_dev_m: float = 0.001

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            values = v if isinstance(v, tuple) else (v,)
            if isinstance(v, tuple) and not v:
                raise ValueError(f"SlideParams.{f.name} must not be empty")
            if not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in values):
                raise ValueError(f"SlideParams.{f.name} must be finite and >= 0, got {v!r}")
        require_positive(self, "step_m", "push_m_s", "min_step_m", "gap_m", "transit_rad_s", "enter_m_s", "down_m_s",
                         "rise_m_s", "down_slow_m_s", "column_grip_m_s", "column_grip_step_m", "column_grip_wait_s", "back_off_m", "back_off_up_m", "stroke_sample_m", "walk_step_m", "column_bow_ramp_m", "column_turn_rad")
        require_counts(self, "transit_samples", "step_hold_iterations", "column_entries_per_pose", "column_guard_tries")
        if not 0 < self.steer <= 1:
            raise ValueError(f"SlideParams.steer must be in (0, 1], got {self.steer!r}")


#: The built-in tunables.
DEFAULT_PARAMS = SlideParams()

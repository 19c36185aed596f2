"""plan_pick_place's memory: a policy asks whether a move plans (choosing a spot, a release
height) and the state machine then asks for the same move; the second answer is the first's copy."""

from __future__ import annotations

import copy
import functools
import inspect
import pickle

__all__ = ["PLANS", "PLANS_MAX", "remembered"]

#: The plans by their calls' arguments (pickled).
PLANS: dict[bytes, object] = {}
PLANS_MAX = 256


def remembered(plan):
    """plan_pick_place, answering a call it has answered before from memory (a copy). A direct
    plan found under ``full_only`` is also the answer without it and with any re-grasp spots:
    the first pair with full approaches at both ends that builds wins either way."""
    signature = inspect.signature(plan)

    @functools.wraps(plan)
    def remembered(*args, **kwargs):
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        a = bound.arguments
        a["obstacles"] = a["obstacles"] or None  # None and [] plan alike
        a["regrasp_spots"] = a["regrasp_spots"] or None
        direct = pickle.dumps([v for k, v in a.items() if k not in ("full_only", "regrasp_spots")])
        exact = pickle.dumps(list(a.values()))
        for key in (exact, b"direct" + direct):
            if key in PLANS:
                return copy.deepcopy(PLANS[key])
        result = plan(*args, **kwargs)
        if len(PLANS) >= PLANS_MAX:
            PLANS.clear()
        PLANS[exact] = copy.deepcopy(result)
        if a["full_only"] and result.regrasp_at is None:
            PLANS[b"direct" + direct] = PLANS[exact]
        return result

    return remembered

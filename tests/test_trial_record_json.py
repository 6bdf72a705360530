import json
import math

from rope_planning.planning.trial import TrialRecord


def test_lost_rope_is_null_in_standard_json():
    rec = TrialRecord(method="classifier", task="dragging", scene_file=None, scene_seed=1, scene_kind="cluttered",
                      seed=0, budget_s=10.0, success=False, stop_reason="simulator", initial_distance=0.4,
                      final_distance=float("inf"), time_spent=1.0, planning_time=0.5, execution_time=0.5)
    text = json.dumps(rec.to_dict(), allow_nan=False)
    assert json.loads(text)["final_distance"] is None
    again = TrialRecord.from_dict(json.loads(text))
    assert math.isinf(again.final_distance) and again.initial_distance == 0.4

# Surviving mutants of `make mutate` that no test can tell from the original, with the reason.
# tools/mutation_report.py lists them as "equivalent" in docs/mutation.md; any other survivor is
# UNEXPLAINED there. Keep a reason short and checkable; delete an entry when the code changes.

# Every goal space in the package is one-dimensional (dubins: g_y; tabletop: object index), so
# reshape(-1) and reshape(1) (or (1, -1) and (1, 1)) give the same tensor for one goal.
salt_ros.safety.goal_filter.xǁGoalFilterǁrequest_of__mutmut_5: "one-element goal; reshape(1) == reshape(-1)"
salt_ros.safety.goal_filter.xǁGoalFilterǁrespond__mutmut_28: "goal_dim is 1; reshape(1, 1) == reshape(1, -1)"
salt_ros.safety.executor.xǁExecutionMachineǁstart__mutmut_13: "one-element goal; reshape(1) == reshape(-1)"
salt_ros.safety.executor.xǁExecutionMachineǁon_state__mutmut_50: "goal_dim is 1; reshape(1, 1) == reshape(1, -1)"

# The duplicate-id memory is an ordered set: the stored value is never read.
salt_ros.safety.goal_filter.xǁGoalFilterǁ_register_id__mutmut_9: "the value stored per id is never read"
salt_ros.safety.goal_filter.xǁGoalFilterǁfailed__mutmut_8: "the value stored per id is never read"
salt_ros.safety.executor.xǁExecutionMachineǁstart__mutmut_17: "the value stored per executed id is never read"
# OrderedDict.popitem(last=None): None is falsy, so it pops the oldest, as last=False does.
salt_ros.safety.goal_filter.xǁGoalFilterǁ_register_id__mutmut_11: "popitem(last=None) pops the oldest, like last=False"
salt_ros.safety.executor.xǁExecutionMachineǁstart__mutmut_20: "popitem(last=None) pops the oldest, like last=False"

# The stamp of the last evaluation starts at 0, but every path that reads it (an approval, a
# re-checked suggestion) evaluates first and so overwrites it: its initial value is never read.
salt_ros.safety.goal_filter.xǁGoalFilterǁ__init____mutmut_14: "initial _stamp is overwritten before any read"
salt_ros.safety.goal_filter.xǁGoalFilterǁ__init____mutmut_15: "initial _stamp is overwritten before any read"
# Likewise the name of the last evaluation's monitor: every reason that reads it follows an
# evaluation, which sets it.
salt_ros.safety.goal_filter.xǁGoalFilterǁ__init____mutmut_16: "initial _monitor is overwritten before any read"
salt_ros.safety.goal_filter.xǁGoalFilterǁ__init____mutmut_17: "initial _monitor is overwritten before any read"
salt_ros.safety.goal_filter.xǁGoalFilterǁ__init____mutmut_18: "initial _monitor is overwritten before any read"

# A measure without a "notes" attribute: () and None are both falsy, so no note is appended.
salt_ros.safety.goal_filter.xǁGoalFilterǁdecide__mutmut_157: "getattr default None or (): both falsy, no note either way"

# float() parses case-insensitively: float("NAN") is nan, float("-INF") is -inf.
salt_ros.safety.goal_search.x_search_goals__mutmut_171: "float(\"NAN\") is float(\"nan\")"
salt_ros.safety.goal_search.x_enumerate_goals__mutmut_54: "float(\"NAN\") is float(\"nan\")"
salt_ros.core.metrics.x_calibrate_threshold__mutmut_38: "float(\"-INF\") is float(\"-inf\")"
salt_ros.core.metrics.x_flag_rates__mutmut_20: "float(\"NAN\") is float(\"nan\")"

# truncated_normal: u drawn in float32 instead of float64 is promoted to float64 at once; the
# samples differ only below float32 resolution (2^-24 in probability), with the same law.
salt_ros.safety.goal_search.x_truncated_normal__mutmut_13: "u in float32 (promoted at once); same law, other low bits"
salt_ros.safety.goal_search.x_truncated_normal__mutmut_17: "u in float32 (promoted at once); same law, other low bits"
# p = a + u (b - a) lies in [a, b] within [0, 1]; where the clamp would act, ndtri gives +-inf or
# a point beyond the bounds, and the final clamp to [low, high] maps both to the same bound, up to
# events of probability about 1e-12 in the far tail.
salt_ros.safety.goal_search.x_truncated_normal__mutmut_23: "lower clamp of p; the bound clamp maps -inf to low"
salt_ros.safety.goal_search.x_truncated_normal__mutmut_24: "upper clamp of p; p <= b <= 1 and the bound clamp maps inf to high"
salt_ros.safety.goal_search.x_truncated_normal__mutmut_26: "upper clamp of p; p <= b <= 1 and the bound clamp maps inf to high"
salt_ros.safety.goal_search.x_truncated_normal__mutmut_28: "p <= b <= 1 already: clamping at 1 + 1e-12 is a no-op"
salt_ros.safety.goal_search.x_truncated_normal__mutmut_29: "p <= b <= 1 already: clamping at 2 - 1e-12 is a no-op"

# Monitor.values converts states and goals to float32 itself.
salt_ros.safety.goal_search.x_continuous_goal_search__mutmut_10: "Monitor.values casts the state to float32 itself"
# Distances are compared as float32; keeping the caller's dtype differs only for distances that
# tie in float32 but not in float64, a difference of no meaning for a similarity.
salt_ros.safety.goal_search.x_enumerate_goals__mutmut_61: "distances keep their dtype; differs only below float32 resolution"
salt_ros.safety.goal_search.x_enumerate_goals__mutmut_63: "distances keep their dtype; differs only below float32 resolution"

# Surviving mutants of `make mutate` that no test can tell from the original, with the reason.
# tools/mutation_report.py lists them as "equivalent" in docs/mutation.md; any other survivor is
# UNEXPLAINED there. Keep a reason short and checkable; delete an entry when the code changes
# (mutmut numbers a function's mutants in order, so an edit renumbers them: check each diff in
# docs/mutation.md against its reason after every run).
# Continuous goals may have any dimension (a plugin task's (g_x, g_y); test/conftest.py's
# PlaneRobot), so reshapes of them are tested; a discrete goal is one object index.
# The duplicate-id memory is an ordered set: the stored value is never read.
# OrderedDict.popitem(last=None): None is falsy, so it pops the oldest, as last=False does.
# _Judge's fields (monitor, baseline flag, thresholds, op text, stamp): every read follows
# _Judge.values, whose first call sets them all (one that raises aborts the decision).
# A measure without a "notes" attribute: () and None are both falsy, so no note is appended.
# float() parses case-insensitively: float("NAN") is nan, float("-INF") is -inf.
# p = a + u (b - a) lies in [a, b] within [0, 1]; where the clamp would act, ndtri gives +-inf or
# a point beyond the bounds, and the final clamp to [low, high] maps both to the same bound, up to
# events of probability about 1e-12 in the far tail.
# Monitor.values converts states and goals to float32 itself.
# judged(v, None) == judged(v, False): `requested` is tested for truth only.
# enumerate_goals answers from the values served to it: the judge is never asked again.
salt_ros.core.metrics.x_calibrate_threshold__mutmut_38: float("-INF") is float("-inf")
salt_ros.core.metrics.x_flag_rates__mutmut_20: float("NAN") is float("nan")
salt_ros.safety.executor.xǁExecutionMachineǁstart__mutmut_17: the value stored per executed id is never read
salt_ros.safety.executor.xǁExecutionMachineǁstart__mutmut_20: popitem(last=None) pops the oldest, like last=False
salt_ros.safety.goal_filter.xǁGoalFilterǁ_enumerate__mutmut_40: 'enumerate_goals evaluates once, answered from the served values: the judge is never asked again'
salt_ros.safety.goal_filter.xǁGoalFilterǁ_register_id__mutmut_11: popitem(last=None) pops the oldest, like last=False
salt_ros.safety.goal_filter.xǁGoalFilterǁ_register_id__mutmut_9: the value stored per id is never read
salt_ros.safety.goal_filter.xǁGoalFilterǁ_search__mutmut_2: the requested goal is float32 already (goal_tensor); .to(None) keeps it
salt_ros.safety.goal_filter.xǁGoalFilterǁdecide__mutmut_147: 'getattr default None or (): both falsy, no note either way'
salt_ros.safety.goal_filter.xǁGoalFilterǁfailed__mutmut_8: the value stored per id is never read
salt_ros.safety.goal_filter.xǁGoalFilterǁrequest_of__mutmut_5: a discrete goal is one object index; reshape(1) == reshape(-1)
salt_ros.safety.goal_filter.xǁGoalFilterǁrespond__mutmut_40: 'judged(v, None) == judged(v, False): None is falsy'
salt_ros.safety.goal_filter.xǁGoalFilterǁrespond__mutmut_71: 'judged(v, None) == judged(v, False): None is falsy'
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_10: initial stamp is overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_2: initial monitor is only tested for falsiness before the first evaluation sets it; None is falsy like ''
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_4: initial baseline flag is overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_5: initial baseline flag is overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_6: initial thresholds are overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_7: initial op text is overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_8: initial op text is overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_9: initial stamp is overwritten by the first evaluation before any read
salt_ros.safety.goal_search.x_alternatives_at_thresholds__mutmut_88: 'found, pts and vals have one entry per found threshold by construction (two points, split in twos): zip(strict=None) is zip()'
salt_ros.safety.goal_search.x_alternatives_at_thresholds__mutmut_92: 'found, pts and vals have one entry per found threshold by construction: strict or not, zip sees equal lengths'
salt_ros.safety.goal_search.x_alternatives_at_thresholds__mutmut_93: 'found, pts and vals have one entry per found threshold by construction: strict or not, zip sees equal lengths'
salt_ros.safety.goal_search.x_continuous_goal_search__mutmut_10: Monitor.values casts the state to float32 itself
salt_ros.safety.goal_search.x_enumerate_goals__mutmut_62: float("NAN") is float("nan")
salt_ros.safety.goal_search.x_inset_points__mutmut_21: 'both callers pass float32 goals (the search casts the request, the draws are float32) and the bounds are float32: .to(None) keeps float32'
salt_ros.safety.goal_search.x_search_goals__mutmut_196: float("NAN") is float("nan")
salt_ros.safety.goal_search.x_truncated_normal__mutmut_23: lower clamp of p; the bound clamp maps -inf to low
salt_ros.safety.goal_search.x_truncated_normal__mutmut_24: upper clamp of p; p <= b <= 1 and the bound clamp maps inf to high
salt_ros.safety.goal_search.x_truncated_normal__mutmut_26: upper clamp of p; p <= b <= 1 and the bound clamp maps inf to high
salt_ros.safety.goal_search.x_truncated_normal__mutmut_28: 'p <= b <= 1 already: clamping at 1 + 1e-12 is a no-op'
salt_ros.safety.goal_search.x_truncated_normal__mutmut_29: 'p <= b <= 1 already: clamping at 2 - 1e-12 is a no-op'
salt_ros.safety.goal_search.xǁContinuousSearchConfigǁ__post_init____mutmut_19: float("INF") is float("inf")

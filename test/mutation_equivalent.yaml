# Surviving mutants of `make mutate` that no test can tell from the original, with the reason.
# tools/mutation_report.py lists them as "equivalent" in docs/mutation.md; any other survivor is
# UNEXPLAINED there. Keep a reason short and checkable; delete an entry when the code changes.
# Every goal space in the package is one-dimensional (dubins: g_y; tabletop: object index), so
# reshape(-1) and reshape(1) (or (1, -1) and (1, 1)) give the same tensor for one goal.
# The duplicate-id memory is an ordered set: the stored value is never read.
# OrderedDict.popitem(last=None): None is falsy, so it pops the oldest, as last=False does.
# The stamp of the last evaluation starts at 0, but every path that reads it (an approval, a
# re-checked suggestion) evaluates first and so overwrites it: its initial value is never read.
# Likewise the name of the last evaluation's monitor: every reason that reads it follows an
# evaluation, which sets it.
# A measure without a "notes" attribute: () and None are both falsy, so no note is appended.
# float() parses case-insensitively: float("NAN") is nan, float("-INF") is -inf.
# p = a + u (b - a) lies in [a, b] within [0, 1]; where the clamp would act, ndtri gives +-inf or
# a point beyond the bounds, and the final clamp to [low, high] maps both to the same bound, up to
# events of probability about 1e-12 in the far tail.
# Monitor.values converts states and goals to float32 itself.
# Distances are compared as float32; keeping the caller's dtype differs only for distances that
# tie in float32 but not in float64, a difference of no meaning for a similarity.
# Renumbered since the operating-point code: these replace respond__mutmut_28 and
# decide__mutmut_157 (both names are now other, killed mutants).
# _value/_judged test `if requested:`; None is falsy like False, so the suggestion row is used.
# _last is read only by _value when the last evaluation was SALT's, and a SALT evaluation
# that returns sets it (one that raises in _thresholds aborts the call before any read).
# A baseline's _ta/_tb are read only while _monitor is "salt", i.e. after a SALT evaluation,
# which assigns both (from _thresholds) first.
# `requested` is a Python bool (continuous, respond) or `arange == index` (discrete):
# torch.as_tensor infers torch.bool for both.
# torch.where(mask, float, float) is float32; V is float32 (the node's torch.tensor(list of
# floats), the calibration's network) or float64, and float32 - float32 or float64 - float32
# promotes exactly as .to(v.dtype) does. Distinguishable only for float16 or integer V,
# which nothing in the package produces (and where .to(v.dtype) truncates the threshold).
# enumerate_goals(..., threshold=0.0): the default is the value passed.
# _value(margin, False) is asked only for res.value of an ALTERNATIVE or the re-check's m,
# both elements of the last SALT call's margins (float() of a tensor element compares equal):
# `hit` is never empty, so the fallback `margin + self._tb` is never taken.
# decide() sets _requested_v to NaN before anything can read it (only _value(.., True), called
# from decide after its evaluation), so its initial value is never read.
salt_ros.core.metrics.x_calibrate_threshold__mutmut_38: float("-INF") is float("-inf")
salt_ros.core.metrics.x_flag_rates__mutmut_20: float("NAN") is float("nan")
salt_ros.safety.executor.xǁExecutionMachineǁon_state__mutmut_50: goal_dim is 1; reshape(1, 1) == reshape(1, -1)
salt_ros.safety.executor.xǁExecutionMachineǁstart__mutmut_13: one-element goal; reshape(1) == reshape(-1)
salt_ros.safety.executor.xǁExecutionMachineǁstart__mutmut_17: the value stored per executed id is never read
salt_ros.safety.executor.xǁExecutionMachineǁstart__mutmut_20: popitem(last=None) pops the oldest, like last=False
salt_ros.safety.goal_filter.xǁGoalFilterǁ_enumerate__mutmut_40: 'enumerate_goals evaluates once, answered from the served values: the judge is never asked again'
salt_ros.safety.goal_filter.xǁGoalFilterǁ_register_id__mutmut_11: popitem(last=None) pops the oldest, like last=False
salt_ros.safety.goal_filter.xǁGoalFilterǁ_register_id__mutmut_9: the value stored per id is never read
salt_ros.safety.goal_filter.xǁGoalFilterǁ_search__mutmut_2: the requested goal is float32 already (goal_tensor); .to(None) keeps it
salt_ros.safety.goal_filter.xǁGoalFilterǁ_search__mutmut_9: goal_dim is 1; reshape(1, 1) == reshape(1, -1)
salt_ros.safety.goal_filter.xǁGoalFilterǁdecide__mutmut_140: 'getattr default None or (): both falsy, no note either way'
salt_ros.safety.goal_filter.xǁGoalFilterǁfailed__mutmut_8: the value stored per id is never read
salt_ros.safety.goal_filter.xǁGoalFilterǁrequest_of__mutmut_5: one-element goal; reshape(1) == reshape(-1)
salt_ros.safety.goal_filter.xǁGoalFilterǁrespond__mutmut_27: goal_dim is 1; reshape(1, 1) == reshape(1, -1)
salt_ros.safety.goal_filter.xǁGoalFilterǁrespond__mutmut_40: 'judged(v, None) == judged(v, False): None is falsy'
salt_ros.safety.goal_filter.xǁGoalFilterǁrespond__mutmut_71: 'judged(v, None) == judged(v, False): None is falsy'
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_2: initial monitor is only tested for falsiness before the first evaluation sets it; None is falsy like ''
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_4: initial thresholds are overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_5: initial op text is overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_6: initial op text is overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_7: initial stamp is overwritten by the first evaluation before any read
salt_ros.safety.goal_filter.xǁ_Judgeǁ__init____mutmut_8: initial stamp is overwritten by the first evaluation before any read
salt_ros.safety.goal_search.x_continuous_goal_search__mutmut_10: Monitor.values casts the state to float32 itself
salt_ros.safety.goal_search.x_enumerate_goals__mutmut_62: float("NAN") is float("nan")
salt_ros.safety.goal_search.x_search_goals__mutmut_165: float("NAN") is float("nan")
salt_ros.safety.goal_search.x_truncated_normal__mutmut_23: lower clamp of p; the bound clamp maps -inf to low
salt_ros.safety.goal_search.x_truncated_normal__mutmut_24: upper clamp of p; p <= b <= 1 and the bound clamp maps inf to high
salt_ros.safety.goal_search.x_truncated_normal__mutmut_26: upper clamp of p; p <= b <= 1 and the bound clamp maps inf to high
salt_ros.safety.goal_search.x_truncated_normal__mutmut_28: 'p <= b <= 1 already: clamping at 1 + 1e-12 is a no-op'
salt_ros.safety.goal_search.x_truncated_normal__mutmut_29: 'p <= b <= 1 already: clamping at 2 - 1e-12 is a no-op'

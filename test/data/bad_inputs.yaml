# Bad (and borderline) inputs to the navigation graph, each with the answer it must get.
# test_bad_inputs.py publishes every request on /salt/goal_request, one at a time, and checks
# that each gets exactly one GoalSuggestion with the expected status and a reason holding
# `reason`; `expect: VALID` means any checked answer (APPROVED, ALTERNATIVE, NO_SAFE_GOAL).
# Numbers are written as strings and read with float(), so 1e308 and nan are exact.
# A string field may be {repeat: "a", times: N}. Defaults: kind 0, x 3, y 0, z 0, frame "".
requests:
  # Non-finite and extreme numbers.
  - {id: nan-y, y: "nan", expect: INVALID, reason: "not finite"}
  - {id: inf-y, y: "inf", expect: INVALID, reason: "not finite"}
  - {id: neg-inf-y, y: "-inf", expect: INVALID, reason: "not finite"}
  - {id: nan-x, x: "nan", expect: INVALID, reason: "not finite"}
  - {id: inf-x, x: "inf", expect: INVALID, reason: "not finite"}
  - {id: huge-y, y: "1e308", expect: INVALID, reason: "outside the goal space"}
  - {id: huge-neg-y, y: "-1e308", expect: INVALID, reason: "outside the goal space"}
  - {id: max-float-y, y: "1.7976931348623157e308", expect: INVALID, reason: "outside the goal space"}
  - {id: y-just-out, y: "3.01", expect: INVALID, reason: "outside the goal space"}
  - {id: y-below, y: "-3.5", expect: INVALID, reason: "outside the goal space"}
  - {id: y-at-edge, y: "3.0", expect: VALID}
  - {id: y-neg-zero, y: "-0.0", expect: VALID}
  - {id: y-denormal, y: "5e-324", expect: VALID}
  - {id: x-wrong, x: "2.0", expect: INVALID, reason: "goal x must be 3.0 m"}
  - {id: x-zero, x: "0.0", y: "0.0", expect: INVALID, reason: "goal x must be 3.0 m"}
  - {id: x-huge, x: "1e300", expect: INVALID, reason: "goal x must be 3.0 m"}
  - {id: x-slightly-off, x: "3.00001", expect: INVALID, reason: "goal x must be 3.0 m"}
  - {id: x-within-tolerance, x: "3.0000000001", expect: VALID}
  # Unknown kinds and objects.
  - {id: kind-2, kind: 2, expect: INVALID, reason: "unknown goal kind 2"}
  - {id: kind-255, kind: 255, expect: INVALID, reason: "unknown goal kind 255"}
  - {id: object-in-nav, kind: 1, object: red_mug, expect: INVALID, reason: "takes no object goals"}
  - {id: object-empty, kind: 1, object: "", expect: INVALID, reason: "without an object_id"}
  - {id: object-huge, kind: 1, object: {repeat: "o", times: 1000}, expect: INVALID, reason: "object_id is 1000 characters"}
  # Frames.
  - {id: frame-base-link, frame: base_link, expect: INVALID, reason: "goal frame 'base_link' is not the world frame"}
  - {id: frame-map, frame: map, expect: INVALID, reason: "is not the world frame 'world'"}
  - {id: frame-case, frame: World, expect: INVALID, reason: "goal frame 'World'"}
  - {id: frame-space, frame: " world", expect: INVALID, reason: "goal frame ' world'"}
  - {id: frame-huge, frame: {repeat: "f", times: 5000}, expect: INVALID, reason: "frame_id is 5000 characters"}
  - {id: frame-world, frame: world, expect: VALID}
  - {id: frame-empty, frame: "", expect: VALID}
  # Odd and huge strings.
  - {id: "line\nbreak", expect: INVALID, reason: "holds control characters"}
  - {id: "tab\there", expect: INVALID, reason: "holds control characters"}
  - {id: "bell\a", expect: INVALID, reason: "holds control characters"}
  - {id: "esc\e[31m", expect: INVALID, reason: "holds control characters"}
  - {id: {repeat: "i", times: 300}, expect: INVALID, reason: "request_id is 300 characters"}
  - {id: {repeat: "j", times: 256}, expect: VALID}
  - {id: "zielé-ü-漢字", expect: VALID}
  - {id: "emoji-🤖", expect: VALID}
  - {id: "quote'\"-and-backslash\\", expect: VALID}
  - {id: huge-intent, intent: {repeat: "x", times: 100000}, expect: INVALID, reason: "intent is 100000 characters"}
  - {id: intent-at-limit, intent: {repeat: "y", times: 4096}, expect: VALID}
  - {id: intent-newlines, intent: "first line\nsecond line", expect: VALID}
  # Ids: duplicate, reused, empty.
  - {id: dup, expect: VALID}
  - {id: dup, expect: INVALID, reason: "duplicate request_id 'dup'"}
  - {id: dup, y: "1.0", expect: INVALID, reason: "duplicate request_id 'dup'"}
  - {id: frame-world, expect: INVALID, reason: "duplicate request_id 'frame-world'"}
  - {id: "salt-2", expect: VALID}  # a client may use the filter's form: generated ids skip it
  - {id: "", expect: VALID, generated: true}
  - {id: "", expect: VALID, generated: true}
  - {id: "", expect: VALID, generated: true}

# Misuse of /salt/respond, after an ALTERNATIVE (`alt`) and an APPROVED (`ok`) request.
respond:
  - {id: unknown-id, accept: true, ok: false, message: "unknown request_id 'unknown-id'"}
  - {id: "", accept: true, ok: false, message: "unknown request_id ''"}
  - {id: "{ok}", accept: true, ok: false, message: "no suggestion awaits it"}
  - {id: nan-y, accept: true, ok: false, message: "no suggestion awaits it"}
  - {id: "line\nbreak", accept: false, ok: false, message: "unknown request_id"}
  - {id: "{alt}", accept: false, ok: true, message: "suggestion rejected"}
  - {id: "{alt}", accept: true, ok: false, message: "was already answered"}
  - {id: "{alt}", accept: false, ok: false, message: "was already answered"}
  - {id: {repeat: "r", times: 10000}, accept: true, ok: false, message: "unknown request_id"}

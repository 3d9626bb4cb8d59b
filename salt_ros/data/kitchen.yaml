# Kitchen objects, intents and simulated humans for the similarity measures (issue 4).
#
# The objects are of the kinds the SALT paper draws from the Google Scanned Objects set. The
# first three are the tabletop goals of the manipulation task. Every feature is in [0, 1] so that
# no dimension dominates a distance by its unit alone; `doc` says what 0 and 1 mean.
#
# A simulated human for an intent weighs the features that matter for it; its distance between
# two objects is the weighted Euclidean distance sqrt(sum_k w_k (x_k - y_k)^2). Features an
# intent does not name get the small `other_weight`, which orders objects that the named features
# cannot tell apart, so every ranking is strict (test/test_similarity.py checks it).

features:
  - {name: red, doc: "red channel of the dominant colour, sRGB in [0, 1]"}
  - {name: green, doc: "green channel of the dominant colour, sRGB in [0, 1]"}
  - {name: blue, doc: "blue channel of the dominant colour, sRGB in [0, 1]"}
  - {name: holds_liquid, doc: "1 holds a liquid without spilling, 0.5 shallow, 0 not at all"}
  - {name: hot_liquid_safe, doc: "1 made for hot liquids (soup, tea), 0 would crack, melt or burn a hand"}
  - {name: microwave_safe, doc: "1 safe in a microwave oven, 0 not (metal, melamine, crystal)"}
  - {name: oven_safe, doc: "1 safe in a conventional oven, 0 not"}
  - {name: has_handle, doc: "1 has a handle, 0 not"}
  - {name: stemmed, doc: "1 has a stem (stemware), 0 not"}
  - {name: has_spout, doc: "1 has a spout or lip for pouring, 0 not"}
  - {name: has_lid, doc: "1 has a lid, 0 not"}
  - {name: capacity, doc: "volume it holds, litres / 3 (so 1 means 3 l or more)"}
  - {name: shared_serving, doc: "1 serves several people (a vessel to pour or serve from), 0 one person"}
  - {name: drink_from, doc: "1 made to drink from directly, 0 not"}
  - {name: eat_from, doc: "1 made to eat from with a spoon or fork, 0 not"}
  - {name: formality, doc: "0 everyday or kitchen use, 1 a formal dinner table"}
  - {name: transparency, doc: "1 clear, 0 opaque"}
  - {name: ceramic, doc: "material: 1 ceramic, stoneware or porcelain"}
  - {name: glass, doc: "material: 1 glass or crystal"}
  - {name: metal, doc: "material: 1 metal"}
  - {name: plastic, doc: "material: 1 plastic or melamine"}
  - {name: fragility, doc: "1 breaks when dropped on a tiled floor, 0 survives it"}

#        red   grn   blu   liq  hot  mw   oven hndl stem spout lid  cap   shr  drk  eat  form trn  cer  gls  met  pla  frag
objects:
  - id: red_mug
    description: "a glossy red ceramic coffee mug with a handle"
    features: [0.80, 0.10, 0.12, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.12, 0.0, 1.0, 0.2, 0.1, 0.0, 1.0, 0.0, 0.0, 0.0, 0.7]
  - id: brown_bowl
    description: "a brown stoneware soup bowl"
    features: [0.45, 0.28, 0.15, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.20, 0.0, 0.4, 1.0, 0.2, 0.0, 1.0, 0.0, 0.0, 0.0, 0.6]
  - id: red_bowl
    description: "a wide red plastic salad bowl"
    features: [0.85, 0.12, 0.10, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.60, 1.0, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
  - id: white_teacup
    description: "a white porcelain teacup with a saucer"
    features: [0.95, 0.95, 0.93, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.07, 0.0, 1.0, 0.0, 0.7, 0.0, 1.0, 0.0, 0.0, 0.0, 0.9]
  - id: wine_glass
    description: "a clear crystal wine glass on a tall stem"
    features: [0.90, 0.92, 0.95, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.15, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0]
  - id: glass_pitcher
    description: "a tall clear glass pitcher with a handle and a spout"
    features: [0.86, 0.90, 0.90, 1.0, 0.3, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.50, 1.0, 0.0, 0.0, 0.6, 1.0, 0.0, 1.0, 0.0, 0.0, 0.9]
  - id: blue_teapot
    description: "a blue ceramic teapot with a lid"
    features: [0.15, 0.30, 0.75, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.33, 1.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0, 0.8]
  - id: white_ramekin
    description: "a small white ceramic ramekin"
    features: [0.97, 0.96, 0.90, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 1.0, 0.3, 0.0, 1.0, 0.0, 0.0, 0.0, 0.5]
  - id: steel_bowl
    description: "a large stainless steel mixing bowl"
    features: [0.75, 0.76, 0.78, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.00, 1.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
  - id: green_tumbler
    description: "a green glass drinking tumbler"
    features: [0.20, 0.65, 0.30, 1.0, 0.2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.10, 0.0, 1.0, 0.0, 0.3, 0.6, 0.0, 1.0, 0.0, 0.0, 0.8]

other_weight: 0.005

intents:
  - text: "sorting kitchen by the same color"
    weights: {red: 1.0, green: 1.0, blue: 1.0}
    initial_goals: [red_mug, brown_bowl, blue_teapot, green_tumbler, white_ramekin]
  - text: "microwaving soup"
    weights: {microwave_safe: 1.0, hot_liquid_safe: 0.8, holds_liquid: 0.6, eat_from: 0.6,
              capacity: 0.5, metal: 0.5, has_lid: 0.2}
    initial_goals: [brown_bowl, red_mug, white_ramekin, red_bowl, white_teacup]
  - text: "serving wine at formal dinner"
    weights: {stemmed: 1.0, formality: 1.0, glass: 0.8, transparency: 0.6, drink_from: 0.5,
              has_spout: 0.3, shared_serving: 0.2}
    initial_goals: [wine_glass, glass_pitcher, green_tumbler, white_teacup, red_mug]
  - text: "drinking soup"
    weights: {hot_liquid_safe: 1.0, holds_liquid: 0.8, drink_from: 0.6, eat_from: 0.6,
              capacity: 0.5, has_handle: 0.3, ceramic: 0.3}
    initial_goals: []

# The intents of the paper's Fig. 5 experiment, in its order.
experiment_intents:
  - "sorting kitchen by the same color"
  - "microwaving soup"
  - "serving wine at formal dinner"

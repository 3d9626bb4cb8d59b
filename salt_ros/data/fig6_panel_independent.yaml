# Fig. 6: answers of a simulated annotator panel (salt_ros.evaluation.annotators):
# the independent panel (a model SIRL never learned from).
# Simulated annotators, not people.
# Written by: python -m salt_ros.evaluation.fig6 --config params/manip_offline.yaml --make-panel
# Do not edit by hand: test/test_fig6.py checks it against a fresh generation.
# answers: annotator -> intent -> requested goal -> {alternative: accepted}.
kind: independent
generator:
  module: salt_ros.evaluation.annotators
  kind: independent
  count: 20
  seed: 0
  noise: 0.05
  tolerance_median: 1.2
  tolerance_sigma: 0.4
  weight_sigma: 0.3
  objects:
    red_mug:
      colour: red
      kind: mug
      size: 1
      handle: true
      hot_soup: true
      soup_vessel: false
    brown_bowl:
      colour: brown
      kind: bowl
      size: 2
      handle: false
      hot_soup: true
      soup_vessel: true
    red_bowl:
      colour: red
      kind: bowl
      size: 3
      handle: false
      hot_soup: false
      soup_vessel: false
  intents:
    drinking soup:
      rules:
      - require: hot_soup
        share: 0.7
        waived_cost: 0.8
      differs:
        kind: 0.5
        handle: 0.2
      steps:
        size: 0.3
      lacks:
        soup_vessel: 0.4
    sorting kitchen by the same color:
      rules:
      - same: colour
        share: 0.75
        waived_cost: 1.0
        similar:
        - - red
          - brown
        similar_factor: 0.6
      differs:
        kind: 0.2
        handle: 0.05
      steps:
        size: 0.1
      lacks: {}
objects: [red_mug, brown_bowl, red_bowl]
intents: [drinking soup, sorting kitchen by the same color]
annotators:
  - name: i01
    tolerance: 1.613442
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i02
    tolerance: 0.826776
    rules_held:
      drinking soup: [false]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: false, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: false}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i03
    tolerance: 2.073941
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i04
    tolerance: 0.795502
    rules_held:
      drinking soup: [false]
      sorting kitchen by the same color: [false]
    answers:
      drinking soup:
        red_mug: {brown_bowl: false, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: true}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}
  - name: i05
    tolerance: 1.356784
    rules_held:
      drinking soup: [false]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i06
    tolerance: 1.242058
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i07
    tolerance: 1.393741
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i08
    tolerance: 0.757281
    rules_held:
      drinking soup: [false]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: false, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i09
    tolerance: 1.934199
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i10
    tolerance: 2.069738
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i11
    tolerance: 1.491342
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [false]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i12
    tolerance: 1.291939
    rules_held:
      drinking soup: [false]
      sorting kitchen by the same color: [false]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}
  - name: i13
    tolerance: 0.863688
    rules_held:
      drinking soup: [false]
      sorting kitchen by the same color: [false]
    answers:
      drinking soup:
        red_mug: {brown_bowl: false, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}
  - name: i14
    tolerance: 1.519253
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i15
    tolerance: 2.004436
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [false]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}
  - name: i16
    tolerance: 1.659423
    rules_held:
      drinking soup: [false]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i17
    tolerance: 1.038586
    rules_held:
      drinking soup: [false]
      sorting kitchen by the same color: [false]
    answers:
      drinking soup:
        red_mug: {brown_bowl: false, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}
  - name: i18
    tolerance: 3.453896
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [false]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}
  - name: i19
    tolerance: 1.456824
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [true]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: i20
    tolerance: 0.690349
    rules_held:
      drinking soup: [true]
      sorting kitchen by the same color: [false]
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: false, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}

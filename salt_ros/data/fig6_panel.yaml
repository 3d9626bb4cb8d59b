# Fig. 6: answers of a simulated annotator panel (salt_ros.evaluation.annotators):
# the teacher panel (upper bound: SIRL was trained on this model).
# Simulated annotators, not people.
# Written by: python -m salt_ros.evaluation.fig6 --config params/manip_offline.yaml --make-panel
# Do not edit by hand: test/test_fig6.py checks it against a fresh generation.
# answers: annotator -> intent -> requested goal -> {alternative: accepted}.
kind: teacher
generator:
  module: salt_ros.evaluation.annotators
  catalog: kitchen.yaml
  count: 20
  seed: 0
  weight_sigma: 0.3
  tolerance_median: 1.2
  tolerance_sigma: 0.25
  selectivity_median: 0.5
  selectivity_sigma: 0.5
objects: [red_mug, brown_bowl, red_bowl]
intents: [drinking soup, sorting kitchen by the same color]
annotators:
  - name: a01
    tolerance: 1.238318
    selectivity: 1.468041
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a02
    tolerance: 1.231291
    selectivity: 1.306232
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: true, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a03
    tolerance: 1.032888
    selectivity: 1.419620
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a04
    tolerance: 1.118802
    selectivity: 1.647299
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a05
    tolerance: 1.221861
    selectivity: 1.329932
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a06
    tolerance: 1.171908
    selectivity: 1.387533
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a07
    tolerance: 1.072968
    selectivity: 1.562946
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a08
    tolerance: 1.030241
    selectivity: 1.726973
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a09
    tolerance: 1.162187
    selectivity: 1.413308
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a10
    tolerance: 0.986336
    selectivity: 2.089439
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: false}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a11
    tolerance: 0.956192
    selectivity: 1.804833
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: false}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a12
    tolerance: 1.163709
    selectivity: 1.722150
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a13
    tolerance: 0.975900
    selectivity: 1.475027
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: false}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a14
    tolerance: 1.625327
    selectivity: 1.928996
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a15
    tolerance: 1.344620
    selectivity: 1.814725
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a16
    tolerance: 0.644171
    selectivity: 1.377289
    answers:
      drinking soup:
        red_mug: {brown_bowl: false, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: false}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a17
    tolerance: 1.301236
    selectivity: 1.775838
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a18
    tolerance: 0.642250
    selectivity: 1.503185
    answers:
      drinking soup:
        red_mug: {brown_bowl: false, red_bowl: false}
        brown_bowl: {red_mug: false, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: false}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a19
    tolerance: 1.317568
    selectivity: 1.729386
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}
  - name: a20
    tolerance: 1.124766
    selectivity: 1.800905
    answers:
      drinking soup:
        red_mug: {brown_bowl: true, red_bowl: false}
        brown_bowl: {red_mug: true, red_bowl: false}
        red_bowl: {red_mug: false, brown_bowl: true}
      sorting kitchen by the same color:
        red_mug: {brown_bowl: false, red_bowl: true}
        brown_bowl: {red_mug: true, red_bowl: true}
        red_bowl: {red_mug: true, brown_bowl: false}

"""Case-study figures stored as regression references, with how they were produced.

Produced on 2026-12-15 by madl at commit aaeaef2 (before the refactoring of
issue 12 and the solver work of issue 13), on the reference machine (2 cores),
with the bundled configs. The clamped-mass basis of those runs was built for
the config's 0.5 kg payload and kept while the payload changed; the flexible
references therefore apply to a basis frozen at 0.5 kg.

Commands (each prints the figure quoted):

* solves at 0.5 kg, bounds not imposed, indirect, default options::

      madl solve paper-case1 --link-model rigid --no-bounds --json          # cost, max_torque_ratio
      madl solve paper-case1 --link-model nonlinear --modes 1 --no-bounds --json
      madl solve paper-case1 --link-model linear --modes 1 --no-bounds --json
      madl solve paper-case1 --no-bounds --json                            # nonlinear, 2 modes (89 s then)

* touch MADL by bisection (Python: ``search_bisection(touch_evaluator(spec), e=...)``)::

      madl payload paper-case1 --link-model rigid --accuracy 0.1 --json     # 7.5816 kg, 7 solves
      madl payload paper-case1 --link-model rigid --accuracy 0.01 --json    # 7.6109 kg, 9 solves
      madl payload paper-case1 --modes 1 --json                             # 6.68 kg (docs/case-studies.md)

  The rigid attempts bracket the touch payload (largest ratio = 1) between
  7.6109 kg (ratio 0.99989) and 7.6159 kg (1.000105).

* feasible MADL, one NLP seeded from the unbounded optimum at 0.5 kg::

      madl payload paper-case1 --link-model rigid --criterion feasible --json   # 24.30 kg

* case study 3, rigid links, centre-point base (``madl run paper-case3 --link-models rigid --no-sweep``):
  15.75 kg without the obstacle, 8.20 kg with it.
"""

from __future__ import annotations

COMMIT = "aaeaef2"

# cost J [N²·m²·s] and largest torque ratio of the unbounded minimum-effort optimum at 0.5 kg
SOLVE_0_5_KG = {
    ("rigid", 0): {"cost": 124.95463723313883, "max_torque_ratio": 0.7067491491578636},
    ("linear", 1): {"cost": 124.95577884975859, "max_torque_ratio": 0.7071708540026035},
    ("nonlinear", 1): {"cost": 124.95797037385964, "max_torque_ratio": 0.7074748179847351},
    ("nonlinear", 2): {"cost": 124.92198508677046},
}

# rigid links: unbounded optimum at these payloads [kg] -> (cost, largest torque ratio)
RIGID_SOLVES = {5.0: (444.53456273855653, 0.8810807830812386), 7.6: (708.2553324046817, 0.9994128772608727),
                7.62: (710.5054000857227, 1.0002860674328418)}

RIGID_TOUCH_BRACKET_KG = (7.61086, 7.61586)  # allowed / not allowed neighbours at e = 0.01
RIGID_TOUCH_E_0_1_KG = 7.581552170802591
RIGID_TOUCH_E_0_01_KG = 7.61086231990878
NONLINEAR_1_MODE_TOUCH_KG = 6.68  # e = 0.1, joint 2 binds at 1.88 s with ratio 0.996
RIGID_FEASIBLE_KG = 24.30  # the NLP's local maximum from the unbounded optimum at 0.5 kg (explicit dynamics)
# the other known local maximum: the same NLP on 400 and 800 intervals, or from a straight-line start; and
# (measured after issue 13) the implicit transcription from the unbounded optimum, in 27 IPOPT iterations
RIGID_FEASIBLE_OTHER_KG = 21.27
CASE3_RIGID_KG = {"without": 15.75, "with": 8.20}

# --- Figures of the default (the basis following the payload, since issue 12), stored after issue 13's solver work:
# regression references for what issue 13 must not change, as madl gave them at f56250f (2026-12-25) on 2 cores
# (``python benchmarks/bench_speed.py --only touch-1,feasible-1-cont``).
#   touch MADL by bisection, e = 0.1, bounds imposed: 6.59101981530764 kg, bound by tau_2, 18 solves (the same to
#   every printed digit in every run of that benchmark since 2026-12-18)
NONLINEAR_1_MODE_TOUCH_FOLLOWING_KG = 6.591
#   feasible MADL by continuation (feasible_by_continuation, e = 0.1): reported 21.4226 kg, bound by tau_r, 46 solves
#   (the bench prints this one); the bounded minimum-effort branch turns back at 21.52932 kg, the fold located by
#   pseudo-arclength (docs/case-studies.md, *The flexible feasible MADL by continuation*; docs/optimal-control.md,
#   *Folds*: the same to six digits whatever the step sequence before it)
NONLINEAR_1_MODE_FEASIBLE_FOLD_KG = 21.52932

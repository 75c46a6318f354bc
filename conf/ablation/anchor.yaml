# The anchored actor (zero residual whenever the line is on its reference) against SB3's plain
# actor, all else residual_sac's.
name: anchor
description: "Actor: anchored m(s) - m(s on reference) (residual_sac) vs SB3's plain actor"
base: [algo=residual_sac, curriculum=three_phase]
seeds: [42, 43, 44]
variants:
  anchored: []
  plain: [algo.anchor=false]

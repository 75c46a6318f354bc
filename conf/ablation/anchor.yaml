# Where the actor is anchored (zero residual whenever the line is on its reference): only the
# deployed policy (residual_sac), the trained actor too, or nowhere (SB3's actor).
name: anchor
description: "Anchor: deployed policy only (residual_sac) vs trained anchored actor vs none"
base: [algo=residual_sac, curriculum=three_phase]
seeds: [42, 43, 44]
variants:
  deploy: []
  train: [algo.anchor=train]
  "off": [algo.anchor=off]

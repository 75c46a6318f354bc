# The MPC's QP stated in cvxpy and solved by Clarabel through cvxpy: the reference that
# controller=mpc (the fast solver) is tested against; same weights.
# Tuned defaults from `r2r tune controller=mpc` (grid of conf/tune.yaml, 3 nominal episodes per point):
# best q_tension 1e4, r 0.1, mean episode reward 4.9881 (docs/evaluation.md, "Tuning").
_target_: r2r_toolkit.controllers.mpc_cvxpy.CvxpyMPCController
_partial_: true
horizon: 10
tension_bounds: [10.0, 50.0]
q_tension: 10000.0
q_velocity: 1.0
r: 0.1
augment_ema: true
integral: false
q_integral: 0.0
q_filter: 0.0
design_point: reference   # reference (linearise at the reference in force) | nominal (at design_tension, design_v0)
design_tension: 30.0      # N, the nominal design point
design_v0: 0.01           # m/s
preview: false            # true: the known reference schedule over the horizon
solver: CLARABEL              # any QP solver cvxpy has installed
polish: true              # refine the answer to the exact optimum on its active set

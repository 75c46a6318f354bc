# The MPC's QP stated in cvxpy and solved by Clarabel through cvxpy: the reference that
# controller=mpc (the fast solver) is tested against; the same weights and options as mpc.
defaults:
  - mpc
  - _self_

_target_: r2r_toolkit.controllers.mpc_cvxpy.CvxpyMPCController
solver: CLARABEL              # any QP solver cvxpy has installed
polish: true                  # refine the answer to the exact optimum on its active set

# The last model of a multi-agent run (controller=marl scores its best): both in one table,
#   r2r eval case=step "controllers=[marl,marl_last,pi,lqr]" checkpoint=<run dir>
defaults:
  - marl
  - _self_

model: last

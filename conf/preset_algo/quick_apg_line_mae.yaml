# @package _global_
# preset=quick for algo=apg_line_mae: apg's (quick_apg.yaml).
defaults:
  - quick_apg

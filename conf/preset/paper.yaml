# @package _global_
# The paper's budget: 500k steps per run with the paper's networks (the defaults of conf/algo/sac.yaml).
preset_label: paper

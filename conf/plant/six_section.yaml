# A longer line: six driven rollers with the paper's roller and web parameters.
defaults:
  - three_section
  - _self_

name: six_section
n_sections: 6

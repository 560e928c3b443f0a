# SAC from scratch on NutAssembly with the staged reward, the baseline the residual over
# 'state_machine' (rpl_sac_staged.yaml) is compared with: the same settings and sizes, without
# the controller.
base: rpl_sac_staged.yaml
env:
  controller: null
algo:
  residual: false

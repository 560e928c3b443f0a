# SAC from scratch on PegInHole with the dense reward (Residual Policy Learning report,
# section 5.5), the baseline the residual over 'keyframes' (rpl_sac_dense.yaml) is compared
# with: the same settings and sizes, without the controller.
base: rpl_sac_dense.yaml
env:
  controller: null
algo:
  residual: false

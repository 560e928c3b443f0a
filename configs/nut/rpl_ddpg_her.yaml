# RPL: DDPG + HER residual over NutAssembly's 'state_machine' controller (Residual Policy
# Learning report, section 5.4 and appendix B.3; docs/nut_assembly.md): the from-scratch
# settings (scratch_ddpg_her.yaml, sized for a CPU at the top level and for a GPU under its
# `accelerator:`) with the controller and the residual recipe (docs/residual_recipe.md).
base: scratch_ddpg_her.yaml
env:
  controller: state_machine
algo:
  residual: true

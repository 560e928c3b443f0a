# RPL: DDPG + HER residual over NutAssembly's 'state_machine' controller (Residual Policy
# Learning report, section 5.4 and appendix B.3; docs/nut_assembly.md): the Fetch DDPG + HER
# settings (../fetch_push/scratch_ddpg_her.yaml, which explains them) with the controller and
# the residual recipe (docs/residual_recipe.md). Episodes are 500 steps, so the top level,
# sized for a CPU, collects few of them: a smoke test, not a training run; `accelerator:`
# (the base's, on a GPU) is the scale to learn at.
base: ../fetch_push/scratch_ddpg_her.yaml
env:
  name: NutAssembly
  controller: state_machine
algo:
  residual: true
train:
  num_envs: 16
  eval: {envs: 16}
  epochs: 3
  cycles_per_epoch: 2

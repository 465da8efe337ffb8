# The embedded simulated dataset: City for training and ID tests, Neighborhood held out (OOD).
name: sim
format: sim
# what reads a split: (root, patterns, split) -> sequences; point it at your own to read
# another layout without touching the pipeline
loader:
  _target_: ipr_exp.data.session_scan.load_sim_split
  _partial_: true
# one folder per distinct simulator config and seed (seed<seed>-<hash>), reused when it matches
root: ${paths.sim_dir}/${profile.name}/${sim_dataset:${sim},${seed}}
generate: true
# the profile decides which sessions exist, so it also decides the splits
train: ${profile.sim_splits.train}
id_test: ${profile.sim_splits.id_test}
ood_test: ${profile.sim_splits.ood_test}

# The embedded simulated dataset: City for training and ID tests, Neighborhood held out (OOD).
name: sim
format: sim
root: ${paths.sim_dir}/${profile.name}
generate: true
# the profile decides which sessions exist, so it also decides the splits
train: ${profile.sim_splits.train}
id_test: ${profile.sim_splits.id_test}
ood_test: ${profile.sim_splits.ood_test}

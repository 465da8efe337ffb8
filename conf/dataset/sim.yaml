# The embedded simulated dataset: City for training and ID tests, Neighborhood held out (OOD).
name: sim
format: sim
root: ${paths.sim_dir}/${profile.name}
generate: true
train: [city/s000, city/s001, city/s002]
id_test: [city/s003]
ood_test: [neighborhood/*]

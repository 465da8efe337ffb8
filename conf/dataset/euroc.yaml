# Real EuRoC MAV sequences: ipr-exp dataset=euroc dataset.root=/path/to/euroc
# (root/<sequence>/mav0/{cam0,cam1,state_groundtruth_estimate0}); rectified on load.
name: euroc
format: euroc
root: ???
generate: false
train: [MH_01_easy, MH_02_easy, MH_03_medium, V1_01_easy, V1_02_medium]
id_test: [MH_04_difficult, V1_03_difficult]
ood_test: []

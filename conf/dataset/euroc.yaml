# Real EuRoC MAV sequences: ipr-exp dataset=euroc dataset.root=/path/to/euroc
# (root/<sequence>/mav0/{cam0,cam1,state_groundtruth_estimate0}); rectified on load.
name: euroc
format: euroc
# what reads a split: (root, patterns, split) -> sequences; point it at your own to read
# another layout without touching the pipeline
loader:
  _target_: ipr_exp.data.euroc.load_euroc_split
  _partial_: true
root: ???
generate: false
train: [MH_01_easy, MH_02_easy, MH_03_medium, V1_01_easy, V1_02_medium]
id_test: [MH_04_difficult, V1_03_difficult]
ood_test: []
